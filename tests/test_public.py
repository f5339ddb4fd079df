"""The public face, uwcover/__init__.py: lazy imports, the notebook example of the README, short reprs."""
from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest

from tests.conftest import ROOT

README = ROOT / "README.md"


def _python_api_example() -> str:
    text = README.read_text()
    section = text[text.index("## Python API"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_readme_notebook_example_runs(tmp_path, monkeypatch):
    (tmp_path / "scenes").symlink_to(ROOT / "scenes")
    monkeypatch.chdir(tmp_path)
    env: dict = {}
    exec(compile(_python_api_example(), "README.md (Python API)", "exec"), env)
    result = env["result"]
    assert result.passed is True
    assert env["positions"].shape == (len(result.deployment.placed()), 3)
    assert (tmp_path / "runs" / "notebook" / "recording.rrd").stat().st_size > 0
    assert (tmp_path / "runs" / "notebook" / "figure.png").read_bytes()[:4] == b"\x89PNG"


def _loaded_after(statement: str, prefixes: tuple[str, ...]) -> list[str]:
    code = (f"import sys; {statement}; print(sorted(m for m in sys.modules "
            f"if m.split('.')[0] in {prefixes!r} or m.startswith({prefixes!r})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return eval(out.stdout)


def test_import_uwcover_is_lazy():
    """``import uwcover`` loads no engine, no Open3D, no Rerun, no plotting."""
    assert _loaded_after("import uwcover", ("open3d", "rerun", "trimesh", "matplotlib", "uwcover.")) \
        == ["uwcover._version"]


def test_import_verify_loads_no_engine():
    assert _loaded_after("import verify", ("uwcover.sim", "uwcover.algorithm", "uwcover.pipeline",
                                           "uwcover.sinks", "uwcover.cli", "rerun", "matplotlib")) == []


def test_with_validates_like_the_file():
    import uwcover

    scene = uwcover.load_scene(ROOT / "scenes" / "paper.toml")
    changed = scene.with_(seed=7, policy="random", margin=2.5, breaks=3)
    assert (changed.seed, changed.policy.frontier, changed.policy.margin, changed.faults.break_count) \
        == (7, "random", 2.5, 3)
    assert scene.seed == 1 and scene.policy.frontier == "first"  # the original is untouched
    assert changed.with_(**{"noise.placement_sigma": 0.5}).noise.placement_sigma == 0.5
    with pytest.raises(uwcover.InputError, match=r"paper\.toml: policy\.frontier: .*nearest_ship"):
        scene.with_(policy="nearest")
    with pytest.raises(uwcover.InputError, match=r"paper\.toml: seed: must be >= 0"):
        scene.with_(seed=-1)
    with pytest.raises(uwcover.InputError, match="unknown scene key"):
        scene.with_(sed=3)


def test_reprs_are_short(paper_run, paper_scene):
    dep, _ = paper_run
    assert len(repr(paper_scene)) < 200 and paper_scene.name in repr(paper_scene)
    assert len(repr(dep)) < 200 and f"placed={len(dep.placed())}," in repr(dep)


def test_table_has_a_row_per_robot(paper_run):
    dep, _ = paper_run
    table = dep.table()
    assert {len(v) for v in table.values()} == {len(dep.robots)}
    placed = table["status"] == "placed"
    np.testing.assert_array_equal(np.column_stack([table["x"], table["y"], table["z"]])[placed],
                                  dep.positions())
    assert np.isnan(table["x"][table["status"] == "in_ship"]).all()
