"""pytest plugin of uwcover (entry point ``pytest11``: ``uwcover_verify``): a hole check for your
own test suite.

    def test_my_deployment(assert_no_holes):
        assert_no_holes(deployment, scene, resolution=2.0)

pytest imports every ``pytest11`` plugin of the environment in every run, so this module has a
name no project's own module takes and imports nothing heavy at import time: the verifier is
imported when a test asks for the fixture, and under its own package name ``uwcover_verify``,
so a project with a local ``verify.py`` or ``verify/`` (which hides the ``verify`` alias) still
gets uwcover's verifier from the fixture. The fixture is :func:`uwcover_verify.assert_no_holes`:
it raises ``AssertionError`` listing each hole (volume, centroid) when the deployment leaves a
reachable hole, line-of-sight holes included by default as ``uwcover run`` enforces them, and
refuses voxels coarser than a quarter of the smallest r_dc (``ValueError``) as ``verify`` does.
Its own frames are hidden from the report, so a failure points at the test's line.
"""
from __future__ import annotations

import pytest


@pytest.fixture
def assert_no_holes():
    """The :func:`uwcover_verify.assert_no_holes` helper: ``assert_no_holes(deployment, scene,
    resolution=1.0, los=True, hole_tolerance=0.0)``: geometric and line-of-sight holes (as
    ``uwcover run`` judges them; ``los=False`` for the geometric cover alone); voxels coarser
    than a quarter of the smallest r_dc are refused (``ValueError``)."""
    from uwcover_verify.assertions import assert_no_holes as helper

    return helper
