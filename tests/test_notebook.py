"""docs/quickstart.ipynb runs headless in a fresh Jupyter kernel (nbclient + ipykernel) of the
venv the wheel is installed in, in a folder outside the checkout: the figure comes out as an
image/png, the verdict and the deployment as HTML tables, the recording as Rerun's viewer
widget, and Open3D's import prints no "WebVisualizer" banner."""
from __future__ import annotations

import base64
import json
import os

import nbformat
import pytest
from nbclient import NotebookClient

from tests.conftest import ROOT

NOTEBOOK = ROOT / "docs" / "quickstart.ipynb"
WIDGET = "application/vnd.jupyter.widget-view+json"


def _outputs(cell) -> dict[str, object]:
    found: dict[str, object] = {}
    for out in cell.get("outputs", []):
        if out["output_type"] == "stream":
            found.setdefault("stream", "")
            found["stream"] += out["text"]
        for mime, value in out.get("data", {}).items():
            found.setdefault(mime, value)
    return found


@pytest.fixture(scope="module")
def executed(tmp_path_factory, venv):
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nb.cells.append(nbformat.v4.new_code_cell("import uwcover\nuwcover.__file__"))
    # What the user's first cell meets when a scene has obstacles: Open3D's import (last).
    nb.cells.append(nbformat.v4.new_code_cell("from uwcover.geometry._open3d import load\nload().__version__"))
    # A kernel of the venv the wheel is installed in (ipykernel from this environment's
    # packages behind it), found through its own kernel spec.
    specs = tmp_path_factory.mktemp("kernels")
    (specs / "kernels" / "uwcover-wheel").mkdir(parents=True)
    (specs / "kernels" / "uwcover-wheel" / "kernel.json").write_text(json.dumps({
        "argv": [str(venv / "bin" / "python"), "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "uwcover (wheel)", "language": "python"}))
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
    # The widget's code is never fetched in a headless run: a URL keeps its 67 MB
    # WebAssembly file from being loaded into an asset server for nobody.
    env["RERUN_NOTEBOOK_ASSET"] = "http://127.0.0.1:9/widget.js"
    env.pop("OPEN3D_DISABLE_WEB_VISUALIZER", None)
    env.pop("MPLBACKEND", None)  # a fresh kernel's own (ipykernel's inline backend)
    folder = tmp_path_factory.mktemp("notebook")
    saved = os.environ.get("JUPYTER_PATH")
    os.environ["JUPYTER_PATH"] = str(specs)
    try:
        client = NotebookClient(nb, timeout=180, kernel_name="uwcover-wheel",
                                resources={"metadata": {"path": str(folder)}})
        client.execute(env=env)
    finally:
        if saved is None:
            os.environ.pop("JUPYTER_PATH", None)
        else:
            os.environ["JUPYTER_PATH"] = saved
    return nb, folder


def test_the_kernel_runs_the_installed_wheel_outside_the_checkout(executed):
    nb, folder = executed
    where = _outputs(nb.cells[-2])["text/plain"].strip("'")
    assert "site-packages" in where and not where.startswith(str(ROOT)), where
    assert not str(folder).startswith(str(ROOT))


def _cell(nb, source_start: str):
    return next(c for c in nb.cells if c.cell_type == "code" and c.source.startswith(source_start))


def test_the_figure_is_an_inline_png(executed):
    nb, _ = executed
    out = _outputs(_cell(nb, "uwcover.figure("))
    png = base64.b64decode(out["image/png"])
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
    assert (width, height) == (1080, 930)  # 18 x 15.5 in at the notebook's 60 dpi, exactly


def test_the_verdict_and_the_deployment_are_html_tables(executed):
    nb, _ = executed
    verdict = _outputs(_cell(nb, "result.verdict"))["text/html"]
    assert verdict.startswith("<table class='uwcover-verdict'>") and "<b>verify: PASS</b>" in verdict
    for check in ("coverage", "reachability", "downlink", "localization", "safe_paths"):
        assert f"<td>{check}</td>" in verdict, check
    assert "fail (reported, not enforced)" in verdict  # uplink: reported, not enforced
    dep = _outputs(_cell(nb, "result.deployment"))["text/html"]
    assert "<th style='text-align:left'>scene</th><td style='text-align:left'>paper-open</td>" in dep
    assert "robots placed" in dep and " of 50" in dep


def test_the_recording_is_rerun_s_viewer_widget(executed):
    nb, folder = executed
    out = _outputs(_cell(nb, "uwcover.show("))
    assert WIDGET in out and out[WIDGET]["model_id"]
    assert (folder / "quickstart.rrd").stat().st_size > 10_000


def test_no_open3d_banner_and_no_error(executed):
    nb, _ = executed
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            assert out["output_type"] != "error", out.get("evalue")
            text = out.get("text", "") + str(out.get("data", {}).get("text/plain", ""))
            assert "WebVisualizer" not in text and "WebRTC" not in text, text
    assert _outputs(nb.cells[-1])["text/plain"] == "'0.20.0'"  # Open3D was imported in that cell
