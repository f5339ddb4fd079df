"""A robot's leg stops where its body stops fitting (:meth:`uwcover.sim.body.Body.stop`): a
wall with a hole narrower than the body stops the robot before the wall; through a hole it
fits through, it reaches its target. Known answers on one wall and two holes, and on the
seabed's knife-edge slit the verifier seals (``tests/verify/test_verify_passage.py``)."""
from __future__ import annotations

import numpy as np
import pytest

from uwcover.scene import parse_scene
from uwcover.sim.body import Body


def _wall_with_hole(width: float) -> Body:
    """A wall 0.2 m thick across x = 10..10.2 with a square hole ``width`` [m] wide about
    (y, z) = (5, 5); a 0.5 m body."""
    lo, hi = 5.0 - width / 2, 5.0 + width / 2
    boxes = [((10.0, -1.0, -1.0), (10.2, lo, 11.0)), ((10.0, hi, -1.0), (10.2, 11.0, 11.0)),
             ((10.0, lo, -1.0), (10.2, hi, lo)), ((10.0, lo, hi), (10.2, hi, 11.0))]
    data = {"name": "hole", "seed": 1,
            "workspace": {"min": [0.0, 0.0, 0.0], "max": [20.0, 10.0, 10.0]},
            "ships": [{"name": "s", "position": [2.0, 5.0, 0.0], "robots": 1,
                       "manifest": [{"r_dc": 10.0, "speed": 1.0}]}],
            "obstacles": [{"type": "box", "min": list(a), "max": list(b)} for a, b in boxes],
            "sensing": {"body_radius": 0.5}}
    return Body(parse_scene(data=data))


START, TARGET = np.array([4.0, 5.0, 5.0]), np.array([16.0, 5.0, 5.0])


@pytest.mark.parametrize("width", [0.1, 0.6, 0.95])
def test_a_hole_narrower_than_the_body_stops_the_leg_before_the_wall(width):
    body = _wall_with_hole(width)
    got = body.stop(START, TARGET)
    # The last step where the body still fits: where the hole's rim comes within 0.5 m,
    # x = 10 - sqrt(0.5^2 - (w / 2)^2), within a step short of it.
    edge = 10.0 - np.sqrt(0.25 - (width / 2) ** 2)
    assert edge - body.LEG_STEP - 1e-6 <= got[0] <= edge + 1e-6
    assert np.allclose(got[1:], START[1:])
    # The old rule looked at the target alone, which fits: the robot went through.
    assert np.array_equal(body.pull_back(START, TARGET), TARGET)


def test_a_hole_the_body_fits_through_lets_the_leg_reach_its_target():
    body = _wall_with_hole(1.2)          # 0.6 m from the hole's edges at its centre line
    assert np.array_equal(body.stop(START, TARGET), TARGET)


def test_a_leg_whose_first_step_is_blocked_stays_where_it_starts():
    body = _wall_with_hole(0.1)
    start = np.array([9.6, 5.0, 5.0])    # 0.4 m from the wall: the next step is closer still
    assert np.array_equal(body.stop(start, TARGET), start)


def test_the_quick_leg_test_fails_the_legs_through_a_narrow_hole_and_passes_the_others():
    """Many legs at once (every 0.5 m): through the 0.1 m hole, through the 1.2 m hole, and
    one that stays on the near side."""
    narrow, wide = _wall_with_hole(0.1), _wall_with_hole(1.2)
    starts = np.array([START, START, START])
    ends = np.array([TARGET, TARGET, [8.0, 5.0, 5.0]])
    assert narrow.legs_fit(starts, ends).tolist() == [False, False, True]
    assert wide.legs_fit(starts, ends).tolist() == [True, True, True]


@pytest.mark.parametrize("width", [0.9, 1.2, 3.0])
def test_the_quick_leg_test_answers_as_every_sample_asked(width):
    """legs_fit skips the samples a nearer one vouches for (clearance is 1-Lipschitz): on
    2,000 random legs through the wall's hole, the answer of asking every sample
    (``fits`` at every LEGS_STEP, ends included), leg for leg."""
    body = _wall_with_hole(width)
    rng = np.random.default_rng(7)
    a = rng.uniform((0, 0, 0), (20, 10, 10), (2000, 3))
    b = rng.uniform((0, 0, 0), (20, 10, 10), (2000, 3))
    steps = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / body.LEGS_STEP)).astype(int)
    want = np.array([body.fits(p + (q - p) * (np.arange(1, n + 1) / n)[:, None]).all()
                     for p, q, n in zip(a, b, steps)])
    got = body.legs_fit(a, b)
    assert np.array_equal(got, want) and 0.05 < want.mean() < 0.95
