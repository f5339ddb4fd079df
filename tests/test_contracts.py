"""The verifier's independence: the import-linter contract must name every engine module."""
from __future__ import annotations

import pkgutil
import tomllib

import uwcover
from tests.conftest import ROOT

ALLOWED = {"uwcover", "uwcover._open3d", "uwcover.deployment"}


def _forbidden() -> set[str]:
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    contracts = cfg["tool"]["importlinter"]["contracts"]
    (contract,) = [c for c in contracts if c["source_modules"] == ["verify"]]
    return set(contract["forbidden_modules"])


def test_every_engine_module_is_forbidden_to_verify():
    modules = {m.name for m in pkgutil.walk_packages(uwcover.__path__, "uwcover.")} | {"uwcover"}
    engine = {m for m in modules if m not in ALLOWED and not m.startswith("uwcover.scene")}
    missing = engine - _forbidden()
    assert not missing, f"add to the verify contract in pyproject.toml: {sorted(missing)}"


def test_the_contract_forbids_nothing_verify_needs():
    assert not {m for m in _forbidden() if m in ALLOWED or m.startswith("uwcover.scene")}
