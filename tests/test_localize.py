"""uwcover/algorithm/localize.py: relative positions from USBL (eqs. 8-9) chained to the ship
(Theorem 2), and the cooperative least-squares estimate over every fix."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uwcover.algorithm.localize import anchored, chain, cooperative, fix_readings, relative_position
from uwcover.scene import Noise
from uwcover.sim.sensors import Sensors

NOISE = Noise()
SIGMAS = {"bearing_sigma": float(np.radians(NOISE.bearing_sigma_deg)), "range_sigma": NOISE.range_sigma,
          "depth_sigma": NOISE.depth_sigma}


@settings(max_examples=100, deadline=None)
@given(st.tuples(*[st.floats(-100, 100)] * 3), st.tuples(*[st.floats(-100, 100)] * 3))
def test_noise_free_relative_position_is_exact(n, m):
    n, m = np.array(n), np.array(m)
    nm = n - m
    rel = relative_position(np.arctan2(nm[1], nm[0]), float(np.linalg.norm(nm)), n[2], m[2])
    # eq. 8 recovers the horizontal range from rng^2 - dz^2: nearly vertical pairs cancel, so
    # the error bound is sqrt(eps) * |nm| (about 1.5e-8 |nm|), not eps.
    tol = 1e-9 + 1e-7 * float(np.linalg.norm(nm))
    np.testing.assert_allclose(rel, nm, rtol=0, atol=tol)
    np.testing.assert_allclose(chain(m, rel), n, rtol=0, atol=tol + 1e-12 * float(np.abs(m).max()))


def _exact_fix(n, m):
    """What Sensors.usbl returns with zero noise: m measures n."""
    nm = np.asarray(n, float) - np.asarray(m, float)
    return relative_position(np.arctan2(nm[1], nm[0]), float(np.linalg.norm(nm)), n[2], m[2]), \
        float(np.linalg.norm(nm))


def _network(seed: int, robots: int = 12):
    """A random network: robot 0 the anchor at the surface, every other robot 20 to 40 m from
    an earlier one (its host), fixes host -> robot and both ways between robots within 45 m."""
    gen = np.random.default_rng(seed)
    pos = [np.array([100.0, 100.0, 0.0])]
    hosts = [-1]
    for i in range(1, robots):
        h = int(gen.integers(i))
        d = gen.normal(size=3)
        d[2] = abs(d[2])
        pos.append(pos[h] + d / np.linalg.norm(d) * gen.uniform(20, 40))
        hosts.append(h)
    pos = np.array(pos)
    pairs = [(hosts[i], i) for i in range(1, robots)]
    pairs += [(i, j) for i in range(robots) for j in range(robots)
              if i != j and np.linalg.norm(pos[i] - pos[j]) < 45.0]
    return pos, hosts, pairs


@pytest.mark.parametrize("seed", range(5))
def test_noise_free_fixes_give_the_true_positions(seed):
    pos, hosts, pairs = _network(seed)
    fixes = [_exact_fix(pos[n], pos[m]) for m, n in pairs]
    rel = np.array([f[0] for f in fixes])
    slant = np.array([f[1] for f in fixes])
    # Start from a chain that is a few metres off, as a noisy run's would be.
    init = pos + np.random.default_rng(99).normal(0, 2.0, size=pos.shape)
    est = cooperative(init, np.array([0]), pos[:1], np.array([m for m, _ in pairs]),
                      np.array([n for _, n in pairs]), rel, slant, **SIGMAS)
    np.testing.assert_allclose(est, pos, rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_stopping_on_a_settled_cost_stays_by_the_fully_converged_fit(seed, monkeypatch):
    # Noisy fixes: the fit that stops once a step lowers the settled cost by under
    # CHI2_TOLERANCE against the one run until the steps vanish (CHI2_TOLERANCE 0). The bound
    # is sqrt(E) sigma for E a few times the tolerance (0.2 sigma, 2 cm here); measured on these
    # seeds: at most 3e-6 m, as these small fits converge quadratically. Asserted: 1e-3 sigma.
    from uwcover.algorithm import localize

    pos, hosts, pairs = _network(seed, robots=40)
    sensors = Sensors(None, NOISE, np.random.default_rng(seed))
    fixes = [sensors.usbl(pos[n], pos[m]) for m, n in pairs]
    args = (pos + np.random.default_rng(1).normal(0, 1.0, pos.shape), np.array([0]), pos[:1],
            np.array([m for m, _ in pairs]), np.array([n for _, n in pairs]),
            np.array([f[0] for f in fixes]), np.array([f[1] for f in fixes]))
    settled = cooperative(*args, **SIGMAS)
    monkeypatch.setattr(localize, "CHI2_TOLERANCE", 0.0)
    converged = cooperative(*args, **SIGMAS)
    assert np.abs(settled - converged).max() < 1e-3 * NOISE.range_sigma


def test_noise_free_is_exact_even_with_zero_sigmas():
    # A noise-free scene has sigmas 0: the weights fall back to the floors, the answer stays exact.
    pos, hosts, pairs = _network(7, robots=6)
    fixes = [_exact_fix(pos[n], pos[m]) for m, n in pairs]
    est = cooperative(pos + 1.0, np.array([0]), pos[:1], np.array([m for m, _ in pairs]),
                      np.array([n for _, n in pairs]), np.array([f[0] for f in fixes]),
                      np.array([f[1] for f in fixes]), bearing_sigma=0.0, range_sigma=0.0, depth_sigma=0.0)
    np.testing.assert_allclose(est, pos, rtol=0, atol=1e-9)


def test_robots_no_fix_ties_to_an_anchor_are_nan():
    pos = np.array([[0.0, 0, 0], [10, 0, 5], [50, 50, 50], [60, 50, 50]])
    observer, target = np.array([0, 2]), np.array([1, 3])
    assert anchored(4, np.array([0]), observer, target).tolist() == [True, True, False, False]
    fixes = [_exact_fix(pos[1], pos[0]), _exact_fix(pos[3], pos[2])]
    est = cooperative(pos, np.array([0]), pos[:1], observer, target, np.array([f[0] for f in fixes]),
                      np.array([f[1] for f in fixes]), **SIGMAS)
    np.testing.assert_allclose(est[:2], pos[:2], rtol=0, atol=1e-9)
    assert np.isnan(est[2:]).all()


def test_fix_readings_recover_bearing_and_depth_difference():
    rel = relative_position(2.5, 30.0, 17.0, 5.0)
    bearing, dz, has = fix_readings(rel[None], np.array([30.0]))
    assert bearing[0] == pytest.approx(2.5, abs=1e-12) and dz[0] == pytest.approx(12.0, abs=1e-12)
    assert has.tolist() == [True]
    # eq. 8 with rng == |dz| gives no horizontal part, hence no bearing.
    assert fix_readings(np.array([[0.0, 0.0, 30.0]]), np.array([30.0]))[2].tolist() == [False]


def _vertical_trial(seed: int, offset: np.ndarray) -> tuple[float, float]:
    """A robot straight below its host (anchored at the surface), with the fixes the engine
    draws for such a pair: the host's fix on arrival, then the robot's range and neighbour fix
    of the host. Noise from the real sensor model. -> (chain error, cooperative error) [m]."""
    sensors = Sensors(None, NOISE, np.random.default_rng(seed))  # usbl touches no world
    host = np.array([50.0, 50.0, 0.0])
    robot = host + offset
    fixes = [(0, 1, *sensors.usbl(robot, host)), (1, 0, *sensors.usbl(host, robot)),
             (1, 0, *sensors.usbl(host, robot))]
    chained = chain(host, fixes[0][2])
    est = cooperative(np.array([host, chained]), np.array([0]), host[None], np.array([f[0] for f in fixes]),
                      np.array([f[1] for f in fixes]), np.array([f[2] for f in fixes]),
                      np.array([f[3] for f in fixes]), **SIGMAS)
    return float(np.linalg.norm(chained - robot)), float(np.linalg.norm(est[1] - robot))


@pytest.mark.parametrize("offset", [(0.3, -0.2, 100.0), (0.5, 0.5, 40.0)], ids=["100m-below", "40m-below"])
def test_cooperative_beats_the_chain_straight_below_the_host(offset):
    # Eq. 8 folds rng^2 - dz^2 < 0 into a positive distance and multiplies the range noise by
    # d / h; the fit keeps the horizontal distance where the range and the depths put it.
    # Measured on these 30 seeds: ratio 0.52 at 100 m (chain RMS 4.3 m), 0.56 at 40 m. Asserted:
    # below 0.75, a margin of 0.15 against seed-to-seed spread.
    errors = np.array([_vertical_trial(seed, np.array(offset)) for seed in range(30)])
    rms = np.sqrt(np.mean(errors ** 2, axis=0))
    assert rms[1] < 0.75 * rms[0], f"chain RMS {rms[0]:.3f} m, cooperative RMS {rms[1]:.3f} m"


def test_cooperative_uses_a_side_neighbour_to_fix_a_vertical_pair():
    # The same pair plus one anchored robot 30 m to the side that also measures the robot:
    # its bearing and range pin the horizontal position the vertical fix cannot.
    # Measured: cooperative RMS 0.07 m against the chain's 4.3 m; asserted below 0.5 m and
    # below a fifth of the chain's.
    chain_err, coop_err = [], []
    for seed in range(20):
        sensors = Sensors(None, NOISE, np.random.default_rng(seed))
        anchors = np.array([[50.0, 50.0, 0.0], [80.0, 50.0, 0.0]])
        robot = anchors[0] + np.array([0.3, -0.2, 100.0])
        fixes = [(0, 2, *sensors.usbl(robot, anchors[0])), (1, 2, *sensors.usbl(robot, anchors[1])),
                 (2, 0, *sensors.usbl(anchors[0], robot)), (2, 1, *sensors.usbl(anchors[1], robot))]
        chained = chain(anchors[0], fixes[0][2])
        est = cooperative(np.vstack([anchors, chained]), np.array([0, 1]), anchors,
                          np.array([f[0] for f in fixes]), np.array([f[1] for f in fixes]),
                          np.array([f[2] for f in fixes]), np.array([f[3] for f in fixes]), **SIGMAS)
        chain_err.append(np.linalg.norm(chained - robot))
        coop_err.append(np.linalg.norm(est[2] - robot))
    rms_chain, rms_coop = np.sqrt(np.mean(np.square(chain_err))), np.sqrt(np.mean(np.square(coop_err)))
    assert rms_coop < 0.5 and rms_coop < 0.2 * rms_chain, (rms_chain, rms_coop)


ELEVATION = Noise(elevation_sigma_deg=0.1)


def _vertical_with_elevation(seed: int, offset: np.ndarray, noise: Noise) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_vertical_trial`'s pair measured by a USBL that reports the elevation angle too.
    -> (true robot position, cooperative estimate), ``(3,)`` [m]."""
    sensors = Sensors(None, noise, np.random.default_rng(seed))
    host = np.array([50.0, 50.0, 0.0])
    robot = host + offset
    fixes = [(0, 1, *sensors.usbl_fix(robot, host)), (1, 0, *sensors.usbl_fix(host, robot)),
             (1, 0, *sensors.usbl_fix(host, robot))]
    est = cooperative(np.array([host, chain(host, fixes[0][2])]), np.array([0]), host[None],
                      np.array([f[0] for f in fixes]), np.array([f[1] for f in fixes]),
                      np.array([f[2] for f in fixes]), np.array([f[3] for f in fixes]), **SIGMAS,
                      elevation=np.array([f[4] for f in fixes]),
                      elevation_sigma=float(np.radians(noise.elevation_sigma_deg or 0.0)))
    return robot, est[1]


def test_an_elevation_reading_pins_a_robot_straight_below_its_only_neighbour():
    # 100 m below, 1.8 m off vertical (the paper scene's worst robot): the fixes alone leave
    # the horizontal distance to metres; the elevation angle gives it to d sigma_e = 0.17 m.
    # Measured over these 30 seeds: RMS 0.10 m, against 2.04 m without the reading. Asserted:
    # below 0.3 m, and below a quarter of the RMS without.
    offset = np.array([1.0, -1.5, 100.0])
    errors = [np.linalg.norm(np.subtract(*_vertical_with_elevation(s, offset, ELEVATION))) for s in range(30)]
    without = [np.linalg.norm(np.subtract(*_vertical_with_elevation(s, offset, NOISE))) for s in range(30)]
    rms, rms_without = np.sqrt(np.mean(np.square(errors))), np.sqrt(np.mean(np.square(without)))
    assert rms < 0.3, f"with elevation RMS {rms:.3f} m"
    assert rms < 0.25 * rms_without, f"{rms:.3f} m against {rms_without:.3f} m without"


def test_noise_free_elevation_readings_keep_the_fit_exact():
    pos, hosts, pairs = _network(3)
    exact = Noise(placement_sigma=0, bearing_sigma_deg=0, range_sigma=0, depth_sigma=0, elevation_sigma_deg=0)
    sensors = Sensors(None, exact, np.random.default_rng(0))
    fixes = [sensors.usbl_fix(pos[n], pos[m]) for m, n in pairs]
    est = cooperative(pos + 2.0, np.array([0]), pos[:1], np.array([m for m, _ in pairs]),
                      np.array([n for _, n in pairs]), np.array([f[0] for f in fixes]),
                      np.array([f[1] for f in fixes]), bearing_sigma=0.0, range_sigma=0.0, depth_sigma=0.0,
                      elevation=np.array([f[2] for f in fixes]), elevation_sigma=0.0)
    np.testing.assert_allclose(est, pos, rtol=0, atol=1e-9)


def test_the_paper_usbl_draws_what_it_always_drew():
    # No elevation reading: usbl_fix draws the same numbers as usbl (the runs of every scene
    # that does not ask for the reading stay byte for byte), and reports NaN.
    n, m = np.array([30.0, 40, 90]), np.array([10.0, 15, 20])
    a, b = Sensors(None, NOISE, np.random.default_rng(5)), Sensors(None, NOISE, np.random.default_rng(5))
    for _ in range(3):
        rel, slant = a.usbl(n, m)
        rel_f, slant_f, elevation = b.usbl_fix(n, m)
        assert np.array_equal(rel, rel_f) and slant == slant_f and np.isnan(elevation)
    exact = Sensors(None, Noise(elevation_sigma_deg=0.0), np.random.default_rng(5))
    assert exact.usbl_fix(n, m)[2] == pytest.approx(np.arctan2(70.0, np.hypot(20.0, 25.0)), abs=1e-15)


def test_solve_normal_solves_a_sparse_positive_definite_system():
    # J^T J + lambda diag of a random sparse J, as Levenberg-Marquardt builds it: the solve
    # agrees with a dense one to rounding, and the residual is tiny
    from scipy.sparse import diags, random as sparse_random

    from uwcover.algorithm.localize import solve_normal

    rng = np.random.default_rng(5)
    for p in (3, 30, 300):
        jac = sparse_random(3 * p, p, density=min(1.0, 6.0 / p), random_state=rng, format="csr")
        jac = jac + diags(np.full(p, 1e-3), shape=(3 * p, p))  # every column touched
        normal = (jac.T @ jac).tocsc()
        a = (normal + diags(1e-3 * normal.diagonal())).tocsc()
        b = rng.normal(size=p)
        x = solve_normal(a, b)
        want = np.linalg.solve(a.toarray(), b)
        assert np.allclose(x, want, rtol=1e-8, atol=1e-10 * np.abs(want).max())
        assert np.linalg.norm(a @ x - b) <= 1e-9 * np.linalg.norm(b)
