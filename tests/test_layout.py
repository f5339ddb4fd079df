"""README.md's Layout section against the tree and the layers contract in pyproject.toml."""
from __future__ import annotations

import re
import tomllib

from tests.conftest import ROOT


def _layout() -> dict[str, str]:
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## Layout\n.*?```\n(.*?)```", text, re.S).group(1)
    return dict(re.match(r"(\S+)\s+(.*)", line).groups() for line in block.splitlines() if line.strip())


def test_every_listed_path_exists():
    missing = [p for p in _layout() if not (ROOT / p).exists()]
    assert not missing


def test_every_uwcover_package_and_top_module_is_listed():
    listed = set(_layout())
    tree = {f"uwcover/{p.name}/" for p in (ROOT / "uwcover").iterdir() if p.is_dir() and p.name != "__pycache__"}
    tree |= {f"uwcover/{p.name}" for p in (ROOT / "uwcover").glob("*.py") if p.name != "__init__.py"}
    assert tree - listed == set() and {p for p in listed if p.startswith("uwcover/")} - tree == set()


def test_layer_numbers_match_the_contract():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    (contract,) = [c for c in cfg["tool"]["importlinter"]["contracts"] if c["type"] == "layers"]
    for depth, layer in enumerate(contract["layers"][1:], start=1):  # [0] is __main__
        for module in (m.strip() for m in layer.split("|")):
            path = module.replace(".", "/")
            (key,) = [k for k in _layout() if k.rstrip("/").removesuffix(".py") == path]
            assert _layout()[key].startswith(f"{depth}. "), (module, depth)
