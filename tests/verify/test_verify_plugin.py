"""The pytest plugin: other people's suites get an ``assert_no_holes`` fixture."""
from __future__ import annotations

import pytest

import uwcover_verify as verify
import vcases

CASE = """
from uwcover.deployment import Deployment, RobotRecord
from uwcover.scene import parse_scene

SCENE = parse_scene({"name": "box", "workspace": {"min": [0, 0, 0], "max": [20, 20, 20]},
                     "ships": [{"position": [10, 10, 0], "robots": 1,
                                "manifest": [{"r_dc": 5.0, "speed": 1.0}]}]})

def test_covered(assert_no_holes):
    assert_no_holes(Deployment(robots=[RobotRecord(id=0, r_dc=18.0, position=[10, 10, 10])]), SCENE,
                    resolution=2.0)

def test_holed(assert_no_holes):
    assert_no_holes(Deployment(robots=[RobotRecord(id=0, r_dc=8.0, position=[10, 10, 10])]), SCENE,
                    resolution=2.0)
"""


def test_fixture_passes_a_covered_box_and_fails_a_holed_one(pytester):
    pytester.makepyfile(test_case=CASE)
    result = pytester.runpytest("-p", "no:cacheprovider")
    result.assert_outcomes(passed=1, failed=1)
    # The box minus the 8 m ball is one hole, its centroid the box centre.
    result.stdout.fnmatch_lines(["*AssertionError: 1 holes at resolution 2 m:*",
                                 "*hole: * m^3 (* voxels) at (10.00, 10.00, 10.00)*"])


def test_helper_lists_the_holes():
    sc = vcases.scene(hi=(60, 10, 10), ships=((30, 5, 0),))
    dep = vcases.deployment([(10, 5, 5), (50, 5, 5)], [16.0, 16.0])
    with pytest.raises(AssertionError, match=r"hole: \d+\.\d+ m\^3 \(\d+ voxels\) at \(30\.00, 5\.00, 5\.00\)"):
        verify.assert_no_holes(dep, sc, resolution=1.0)
    verify.assert_no_holes(dep, sc, resolution=1.0, hole_tolerance=1e4)   # small enough: passes


def test_a_project_with_its_own_verify_module_still_runs(pytester):
    """pytest loads the installed plugin in every run; a local verify.py (first on sys.path
    under ``python -m pytest``) hides the ``verify`` alias but neither breaks collection nor the
    fixture, which takes the verifier by its own name ``uwcover_verify``."""
    pytester.makepyfile(verify="def check(x):\n    return x == 1\n",
                        test_mine="import verify\n\ndef test_mine():\n    assert verify.check(1)\n",
                        test_case=CASE)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider")
    result.assert_outcomes(passed=2, failed=1)   # test_mine, test_covered pass; test_holed fails
    result.stdout.fnmatch_lines(["*AssertionError: 1 holes at resolution 2 m:*"])


def test_verify_is_an_alias_of_uwcover_verify():
    """``verify`` and ``uwcover_verify`` are the same modules, not copies: a class imported
    through one is the class of the other, and submodules resolve to the same objects."""
    import importlib

    import verify as alias
    import uwcover_verify

    assert alias.check is uwcover_verify.check and alias.Verdict is uwcover_verify.Verdict
    for name in ("holes", "verdict", "cli", "geometry"):
        assert importlib.import_module(f"verify.{name}") is importlib.import_module(f"uwcover_verify.{name}")
    from verify.holes import HoleSet
    from uwcover_verify.holes import HoleSet as real

    assert HoleSet is real


def test_the_plugin_imports_no_verifier_until_asked():
    import subprocess
    import sys

    code = ("import sys, uwcover_verify_plugin; "
            "print('uwcover_verify' in sys.modules, 'verify' in sys.modules, 'uwcover' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False", "False"]


def test_more_than_fifty_holes_are_counted_not_cut():
    # 60 disjoint gaps along a 1-D row of boxes: robots cover every other 2 m cell.
    n = 60
    sc = vcases.scene(hi=(4 * n, 2, 2), ships=((1, 1, 0),))
    dep = vcases.deployment([(4 * k + 1, 1, 1) for k in range(n)], [1.2] * n)
    with pytest.raises(AssertionError) as err:
        verify.assert_no_holes(dep, sc, resolution=1.0)
    lines = str(err.value).splitlines()
    count = int(lines[0].split()[0])
    assert count > 50 and len(lines) == 1 + 50 + 1
    assert lines[-1] == f"  and {count - 50} more ({count} in all, each kind largest first)"
