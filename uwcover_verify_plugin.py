"""pytest plugin of uwcover (entry point ``pytest11``: ``uwcover_verify``): a hole check for your
own test suite.

    def test_my_deployment(assert_no_holes):
        assert_no_holes(deployment, scene, resolution=2.0)

pytest imports every ``pytest11`` plugin of the environment in every run, so this module has a
name no project's own module takes and imports nothing at import time: the verifier (the
package ``verify``) is imported when a test asks for the fixture. A project with a local
``verify.py`` or ``verify/`` runs its tests as if uwcover were not installed; only a test that
uses ``assert_no_holes`` there fails, with a message naming the module that shadows the
verifier. The fixture is :func:`verify.assert_no_holes`: it raises ``AssertionError`` listing
each hole (volume, centroid) when the deployment leaves a reachable hole.
"""
from __future__ import annotations

import importlib
import sys
from pathlib import Path

import pytest


def load_helper():
    """:func:`verify.assertions.assert_no_holes`, from the ``verify`` package installed with
    this plugin; ``RuntimeError`` naming the module when another ``verify`` shadows it."""
    expected = Path(__file__).resolve().parent / "verify"
    loaded = sys.modules.get("verify")
    try:
        module = importlib.import_module("verify.assertions")
    except ImportError as err:
        shadow = getattr(sys.modules.get("verify"), "__file__", None) or getattr(loaded, "__file__", None)
        raise RuntimeError(f"assert_no_holes needs uwcover's verifier (the package 'verify' in {expected}), "
                           f"but 'import verify' finds {shadow or 'another module'} ({err}); rename that "
                           f"module") from err
    got = Path(module.__file__).resolve().parent
    if got != expected:
        raise RuntimeError(f"assert_no_holes needs uwcover's verifier (the package 'verify' in {expected}), "
                           f"but 'import verify' finds {got}; rename that package")
    return module.assert_no_holes


@pytest.fixture
def assert_no_holes():
    """The :func:`verify.assert_no_holes` helper: ``assert_no_holes(deployment, scene,
    resolution=1.0, los=False, hole_tolerance=0.0)``."""
    return load_helper()
