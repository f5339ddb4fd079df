"""The architecture in pyproject.toml's import-linter contracts must name every module: the
layers of uwcover, and what the independent verifier may read."""
from __future__ import annotations

import pkgutil
import tomllib

import uwcover
from tests.conftest import ROOT

#: What verify may import from uwcover: the file formats and the shapes they name.
ALLOWED = {"uwcover", "uwcover._version", "uwcover.deployment", "uwcover.errors", "uwcover.files",
           "uwcover.geometry", "uwcover.geometry._open3d", "uwcover.geometry.shapes",
           "uwcover.geometry.heightfield", "uwcover.bundled", "uwcover.limits",
           # the grid readers a seabed's file is read with (uwcover.sites but its writer)
           "uwcover.sites", "uwcover.sites.grid", "uwcover.sites.read", "uwcover.sites.arrays",
           "uwcover.sites.geotiff", "uwcover.sites.netcdf", "uwcover.sites.xyz",
           "uwcover.sites.crop", "uwcover.sites.project"}


def _contracts() -> list[dict]:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]


def _modules() -> set[str]:
    return {m.name for m in pkgutil.walk_packages(uwcover.__path__, "uwcover.")}


def _covers(names: set[str], module: str) -> bool:
    return any(module == n or module.startswith(n + ".") for n in names)


def _forbidden() -> set[str]:
    (contract,) = [c for c in _contracts() if c.get("source_modules") == ["uwcover_verify"]]
    return set(contract["forbidden_modules"])


def _layers() -> list[set[str]]:
    (contract,) = [c for c in _contracts() if c["type"] == "layers"]
    return [{name.strip() for name in layer.split("|")} for layer in contract["layers"]]


def test_every_engine_module_is_forbidden_to_verify():
    engine = {m for m in _modules() if m not in ALLOWED and not m.startswith("uwcover.scene")}
    missing = {m for m in engine if not _covers(_forbidden(), m)}
    assert not missing, f"add to the verify contract in pyproject.toml: {sorted(missing)}"


def test_the_contract_forbids_nothing_verify_needs():
    assert not {m for m in ALLOWED | {"uwcover.scene"} if _covers(_forbidden(), m)}


def test_every_module_is_in_a_layer():
    named = set().union(*_layers())
    missing = {m for m in _modules() if not _covers(named, m)}
    assert not missing, f"add to the layers contract in pyproject.toml: {sorted(missing)}"


def test_layers_list_each_module_once():
    names = [n for layer in _layers() for n in layer]
    assert len(names) == len(set(names))
    assert _layers()[1] == {"uwcover.cli"} and "uwcover.errors" in _layers()[-1]
