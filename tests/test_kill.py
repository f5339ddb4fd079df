"""Runs killed at random points (SIGKILL, and SIGINT as Ctrl-C) leave the previous complete
run untouched in the output folder, or the new one whole: never half a file, never two runs
mixed. Six runs of a tiny scene here; ``python bench/hostile.py --kill 20`` runs twenty."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from tests.processes import ended_children

ROOT = Path(__file__).resolve().parents[1]


def _bench():
    spec = importlib.util.spec_from_file_location("hostile_bench", ROOT / "bench" / "hostile.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def test_killed_runs_never_damage_the_previous_run(tmp_path):
    bench = _bench()
    scene = tmp_path / "tiny.toml"
    scene.write_text(bench.TINY)
    lines: list[str] = []
    # The trials leave a run behind when one fails (a timeout, an error between Popen and
    # communicate): it is killed here, not at the end of the session.
    with ended_children():
        problems = bench.kill_trials(6, tmp_path, scene, seed=3, log=lines.append)
    assert problems == [], "\n".join(lines + problems)
