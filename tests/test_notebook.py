"""docs/quickstart.ipynb runs headless in a fresh Jupyter kernel (nbclient + ipykernel): the
figure comes out as an image/png, the verdict and the deployment as HTML tables, the recording
as Rerun's viewer widget, and Open3D's import prints no "WebVisualizer" banner."""
from __future__ import annotations

import base64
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
def executed(tmp_path_factory):
    nb = nbformat.read(NOTEBOOK, as_version=4)
    # What the user's first cell meets when a scene has obstacles: Open3D's import.
    nb.cells.append(nbformat.v4.new_code_cell("from uwcover.geometry._open3d import load\nload().__version__"))
    env = dict(os.environ, PYTHONPATH=str(ROOT),
               # The widget's code is never fetched in a headless run: a URL keeps its 67 MB
               # WebAssembly file from being loaded into an asset server for nobody.
               RERUN_NOTEBOOK_ASSET="http://127.0.0.1:9/widget.js")
    env.pop("OPEN3D_DISABLE_WEB_VISUALIZER", None)
    env.pop("MPLBACKEND", None)  # a fresh kernel's own (ipykernel's inline backend)
    folder = tmp_path_factory.mktemp("notebook")
    client = NotebookClient(nb, timeout=180, kernel_name="python3", resources={"metadata": {"path": str(folder)}})
    client.execute(env=env)
    return nb, folder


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
