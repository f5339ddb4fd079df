"""uwcover/algorithm/motion.py: trajectories of eqs. 10-13, steps of at most U dt."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uwcover.algorithm.motion import path_length, trajectory


def test_straight_path_steps_u_dt_then_lands_exactly():
    traj = trajectory(np.array([[0.0, 0, 0], [10.0, 0, 0]]), speed=3.0, dt=1.0)
    np.testing.assert_allclose(traj[:, 0], [3.0, 6.0, 9.0, 10.0], atol=1e-12)
    assert np.array_equal(traj[-1], [10.0, 0.0, 0.0])  # eq. 13, exactly


def test_steps_turn_at_waypoints_without_cutting_corners():
    wp = np.array([[0.0, 0, 0], [5.0, 0, 0], [5.0, 5, 0]])
    traj = trajectory(wp, speed=2.0, dt=1.0)
    assert len(traj) == 5  # 10 m at 2 m/s
    np.testing.assert_allclose(traj[2], [5.0, 1.0, 0.0], atol=1e-12)  # 1 m past the corner
    on_first = np.isclose(traj[:, 1], 0.0) & (traj[:, 0] <= 5.0)
    on_second = np.isclose(traj[:, 0], 5.0)
    assert np.all(on_first | on_second)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(*[st.floats(-50, 50)] * 3), min_size=2, max_size=6),
       st.floats(0.5, 6.0), st.sampled_from([0.5, 1.0, 2.0]))
def test_every_step_is_at_most_u_dt(points, speed, dt):
    wp = np.array(points)
    traj = trajectory(wp, speed, dt)
    if path_length(wp) == 0:
        assert len(traj) == 0
        return
    steps = np.linalg.norm(np.diff(np.vstack([wp[:1], traj]), axis=0), axis=1)
    assert np.all(steps <= speed * dt + 1e-9)
    assert len(traj) == max(1, int(np.ceil(path_length(wp) / (speed * dt) - 1e-12)))
    assert np.array_equal(traj[-1], wp[-1])
