"""Imports are paid where used: the command line's help and a scene without obstacles load
neither trimesh nor Open3D; ``import uwcover.sim.engine`` loads neither. A finished run loads
scipy (the cooperative localization's sparse solve), and only then."""
from __future__ import annotations

import subprocess
import sys

from tests.conftest import ROOT

HEAVY = ("trimesh", "open3d", "scipy", "matplotlib", "rerun")


def _loaded(code: str) -> set[str]:
    probe = code + f"\nimport sys\nprint(' '.join(m for m in {HEAVY!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout.split("\n")
    return set(out[-2].split()) if len(out) > 1 else set()


def test_engine_import_and_help_load_nothing_heavy():
    assert _loaded("import uwcover.sim.engine") == set()
    assert _loaded("import contextlib, io\nfrom uwcover.cli import main\n"
                   "with contextlib.redirect_stdout(io.StringIO()):\n"
                   "    try:\n        main(['--help'])\n    except SystemExit:\n        pass") == set()


def test_run_without_obstacles_loads_no_mesh_library(tmp_path):
    code = ("import contextlib, io\nfrom uwcover.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            f"    main(['run', 'scenes/paper-open.toml', '--no-verify', '--no-record', '--no-plot', "
            f"'--out', {str(tmp_path)!r}])")
    assert _loaded(code) == {"scipy"}  # the cooperative estimate, at the end of the run
    assert (tmp_path / "deployment.json").exists()
