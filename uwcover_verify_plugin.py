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
reachable hole.
"""
from __future__ import annotations

import pytest


@pytest.fixture
def assert_no_holes():
    """The :func:`uwcover_verify.assert_no_holes` helper: ``assert_no_holes(deployment, scene,
    resolution=1.0, los=False, hole_tolerance=0.0)``."""
    from uwcover_verify.assertions import assert_no_holes as helper

    return helper
