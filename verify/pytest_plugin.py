"""pytest plugin (entry point ``uwcover_verify``): a hole check for your own test suite.

    def test_my_deployment(assert_no_holes):
        assert_no_holes(deployment, scene, resolution=2.0)

The fixture is :func:`verify.assert_no_holes`: it raises ``AssertionError`` listing each hole
(volume, centroid) when the deployment leaves a reachable hole.
"""
from __future__ import annotations

import pytest


@pytest.fixture
def assert_no_holes():
    """The :func:`verify.assert_no_holes` helper."""
    from verify.assertions import assert_no_holes as helper

    return helper
