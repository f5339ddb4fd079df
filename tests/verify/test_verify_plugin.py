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
    # 60 disjoint gaps along a 1-D row of boxes: robots cover every other 8 m stretch (r_dc
    # 6 m holds a whole 8 m x 8 m section over 6.8 m of x, so the gaps stay apart; 1 m voxels
    # are fine enough, a quarter of it).
    n = 60
    sc = vcases.scene(hi=(16 * n, 8, 8), ships=((4, 4, 0),))
    dep = vcases.deployment([(16 * k + 4, 4, 4) for k in range(n)], [6.0] * n)
    with pytest.raises(AssertionError) as err:
        verify.assert_no_holes(dep, sc, resolution=1.0)
    lines = str(err.value).splitlines()
    count = int(lines[0].split()[0])
    assert count > 50 and len(lines) == 1 + 50 + 1
    assert lines[-1] == f"  and {count - 50} more ({count} in all, each kind largest first)"


SHADOW = """
from uwcover.deployment import Deployment, RobotRecord
from uwcover.scene import parse_scene

# A 40 m cube, a 10 m box in it: the one robot's 80 m sphere holds the whole cube, but the
# water behind the box (from the robot) is in its shadow.
SCENE = parse_scene({"name": "shadow", "workspace": {"min": [0, 0, 0], "max": [40, 40, 40]},
                     "ships": [{"position": [5, 5, 0], "robots": 1,
                                "manifest": [{"r_dc": 80.0, "speed": 1.0}]}],
                     "obstacles": [{"type": "box", "min": [15, 15, 15], "max": [25, 25, 25]}]})
DEP = Deployment(robots=[RobotRecord(id=0, r_dc=80.0, position=[5, 5, 5])])

def test_default_sees_the_shadow(assert_no_holes):
    assert_no_holes(DEP, SCENE, resolution=2.0)

def test_geometric_only(assert_no_holes):
    assert_no_holes(DEP, SCENE, resolution=2.0, los=False)

def test_coarse(assert_no_holes):
    assert_no_holes(DEP, SCENE, resolution=40.0)
"""


def test_the_fixture_enforces_line_of_sight_as_run_does_and_hides_its_frames(pytester):
    pytester.makepyfile(test_shadow=SHADOW)
    result = pytester.runpytest("-p", "no:cacheprovider")
    result.assert_outcomes(passed=1, failed=2)      # los=False alone passes the shadow
    result.stdout.fnmatch_lines(["*test_default_sees_the_shadow*",
                                 "*AssertionError: 1 holes at resolution 2 m:*",
                                 "*line-of-sight hole: * m^3 (* voxels) at (*"])
    # The failure points at the test's call: the helper's own frame is hidden.
    text = result.stdout.str()
    default = text[text.index("test_default_sees_the_shadow _"):text.index("test_coarse _")]
    assert "assertions.py" not in default and "assert_no_holes(DEP, SCENE, resolution=2.0)" in default
    result.stdout.fnmatch_lines(["*CoarseResolution: resolution: 40 m voxels are coarser than a quarter "
                                 "of the smallest r_dc (80 m)*"])


def test_helper_defaults_to_line_of_sight():
    import inspect

    assert inspect.signature(verify.assert_no_holes).parameters["los"].default is True
