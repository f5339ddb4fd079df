"""The CPU- and BLAS-independent kernels and minimiser (uwcover.algorithm.portable)."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uwcover.algorithm import portable

ROOT = Path(__file__).resolve().parents[1]


def ulps(got: np.ndarray, want: np.ndarray) -> np.ndarray:
    return np.abs(got - want) / np.spacing(np.abs(want))


@settings(max_examples=300)
@given(st.lists(st.floats(-745.0, 709.0), min_size=1, max_size=50))
def test_exp_is_within_one_ulp_of_libm(xs):
    want = np.array([math.exp(x) for x in xs])
    normal = want > 2.3e-308  # below that libm and ldexp round subnormals their own ways
    assert np.all(ulps(portable.exp(np.array(xs))[normal], want[normal]) <= 1.0)


def test_exp_exact_points_and_range_ends():
    got = portable.exp(np.array([0.0, 1.0, -1000.0, 800.0]))
    assert got[0] == 1.0
    assert abs(got[1] - math.e) <= np.spacing(math.e)
    assert got[2] == 0.0
    assert got[3] == portable.exp(np.array([709.0]))[0]  # clipped, not inf


@settings(max_examples=300)
@given(st.lists(st.floats(1e-300, 1e300), min_size=1, max_size=50))
def test_log_is_within_three_ulp_of_libm(xs):
    want = np.array([math.log(x) for x in xs])
    got = portable.log(np.array(xs))
    nonzero = want != 0.0
    assert np.all(ulps(got[nonzero], want[nonzero]) <= 3.0)
    assert np.all(got[~nonzero] == 0.0)


def test_log_of_one_and_of_powers_of_two():
    assert portable.log(np.array([1.0]))[0] == 0.0
    got = portable.log(np.array([2.0, 0.5, 1024.0]))
    assert np.all(ulps(got, np.array([math.log(2), -math.log(2), 10 * math.log(2)])) <= 1.0)


@given(st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=200))
def test_dot_is_the_sum_of_products(xs):
    a = np.array(xs)
    want = math.fsum(x * x for x in xs)
    assert abs(portable.dot(a, a) - want) <= 1e-12 * max(1.0, want)


def rosenbrock(x: np.ndarray) -> tuple[float, np.ndarray]:
    a, b = x
    value = (1 - a) ** 2 + 100 * (b - a * a) ** 2
    grad = np.array([-2 * (1 - a) - 400 * a * (b - a * a), 200 * (b - a * a)])
    return float(value), grad


def test_lbfgs_finds_the_rosenbrock_minimum():
    x, value = portable.lbfgs(rosenbrock, np.array([-1.2, 1.0]), max_iterations=200)
    assert np.allclose(x, [1.0, 1.0], atol=1e-4)
    assert value < 1e-8


def test_lbfgs_solves_a_quadratic_to_its_exact_minimiser():
    h = np.diag([1.0, 10.0, 100.0])
    c = np.array([3.0, -2.0, 0.5])

    def quad(x):
        return float(0.5 * (x - c) @ h @ (x - c)), h @ (x - c)

    x, value = portable.lbfgs(quad, np.zeros(3), max_iterations=100)
    assert np.allclose(x, c, atol=1e-6)
    assert value < 1e-10


def test_lbfgs_stays_at_a_stationary_start_and_respects_the_iteration_cap():
    calls = []

    def flat(x):
        calls.append(1)
        return 0.0, np.zeros_like(x)

    x, value = portable.lbfgs(flat, np.array([5.0, 6.0]), max_iterations=10)
    assert x.tolist() == [5.0, 6.0] and value == 0.0 and len(calls) == 1
    x, _ = portable.lbfgs(rosenbrock, np.array([-1.2, 1.0]), max_iterations=3)
    assert np.linalg.norm(x - 1.0) > 0.1  # three steps do not reach the valley's end


FIT = """
import json, sys
import numpy as np
from uwcover.algorithm import blueprint as B
lo, hi = np.zeros(3), np.array([160.0, 160.0, 100.0])
samples = B.grid(lo, hi, 6.0, 20000)
start = np.array([[60.0, 40, 40], [100, 90, 50], [40, 120, 60], [130, 140, 70]])
out = B.fit(np.array([[10.0, 10, 0]]), start, np.array([50.0, 75, 100, 50, 75]),
            np.zeros(5, dtype=np.int64), 3.0, samples, lo, hi)
print(json.dumps([repr(v) for v in out.ravel()]))
"""


def test_the_fit_gives_the_same_bytes_for_any_blas_kernel_and_thread_count():
    """Same machine, same bytes: the planner's fit under OpenBLAS's Prescott kernel with one
    thread and under the machine's own kernel with two. (scipy's L-BFGS-B, which the fit
    used before, differs here in the 14th digit between one and two threads, and on the
    paper's box by 0.09 m under Prescott.) 14,112 samples: past OpenBLAS's threading size."""
    outs = []
    for env in ({"OPENBLAS_CORETYPE": "Prescott", "OPENBLAS_NUM_THREADS": "1"},
                {"OPENBLAS_NUM_THREADS": "2"}):
        full = {k: v for k, v in os.environ.items() if not k.startswith("OPENBLAS")} | env
        done = subprocess.run([sys.executable, "-c", FIT], env=full, cwd=ROOT, capture_output=True,
                              text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        outs.append(json.loads(done.stdout))
    assert len(outs[0]) == 15
    assert outs[0] == outs[1]
