"""The ``assert_no_holes`` fixture for ``pytest -p uwcover_verify.pytest_plugin`` (or, through
the alias, ``-p verify.pytest_plugin``).

The plugin that installs with uwcover is :mod:`uwcover_verify_plugin` (entry point
``pytest11``: ``uwcover_verify``): pytest loads it in every run of the environment, so it is a
single module that imports nothing heavy until a test asks for the fixture. This one stays for
suites that load the plugin by this name.
"""
from __future__ import annotations

import pytest


@pytest.fixture
def assert_no_holes():
    """The :func:`verify.assert_no_holes` helper: ``assert_no_holes(deployment, scene,
    resolution=1.0, los=True, hole_tolerance=0.0)``, line of sight on by default as
    ``uwcover run`` enforces it; coarse voxels refused (``ValueError``) as ``verify`` refuses them."""
    from uwcover_verify.assertions import assert_no_holes as helper

    return helper
