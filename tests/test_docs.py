"""The documentation site: `mkdocs build --strict` (any warning fails it: a broken link or
anchor, a missing snippet, an object mkdocstrings cannot find) and an API reference whose
signatures are the code's own, as ``inspect`` reads them."""
from __future__ import annotations

import html
import inspect
import os
import re
import subprocess
import sys

import pytest

from tests.conftest import ROOT

README_LINES = 300


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
                          cwd=ROOT, capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "WARNING" not in done.stderr, done.stderr[-3000:]
    return out


def _text(page) -> str:
    """A built page as a reader sees it: no tags, entities decoded, white space as one space."""
    return re.sub(r"\s+", " ", html.unescape(re.sub(r"<[^>]+>", "", page.read_text())))


def _signature(name: str, func) -> str:
    """``name(params) -> return`` as inspect gives it, annotations unquoted (the modules use
    ``from __future__ import annotations``, so each annotation is its source text)."""
    sig = inspect.signature(func)
    parts, keyword_only = [], False
    for p in sig.parameters.values():
        if p.kind is inspect.Parameter.KEYWORD_ONLY and not keyword_only:
            parts.append("*")
            keyword_only = True
        text = p.name if p.annotation is inspect.Parameter.empty else f"{p.name}: {p.annotation}"
        if p.default is not inspect.Parameter.empty:
            text += ("=" if p.annotation is inspect.Parameter.empty else " = ") + repr(p.default)
        parts.append(text)
    return f"{name}({', '.join(parts)}) -> {sig.return_annotation}"


def test_the_api_reference_has_deploys_real_signature(site):
    import uwcover

    expected = _signature("deploy", uwcover.deploy)
    assert "repair_rounds: int = 10" in expected  # what the code says today; a change updates this line
    assert expected in _text(site / "reference" / "index.html")


def test_the_api_reference_has_the_public_face(site):
    text = _text(site / "reference" / "index.html")
    for name in ("uwcover.load_scene", "uwcover.deploy", "uwcover.verify", "uwcover.figure",
                 "uwcover.RunResult", "uwcover.Scene", "uwcover.Deployment", "uwcover.read_deployment",
                 "uwcover.write_deployment", "uwcover.pipeline", "uwcover.scene", "uwcover.deployment",
                 "uwcover_verify.check", "uwcover_verify.Verdict"):
        assert name in text, name
    from uwcover_verify import check

    assert _signature("check", check) in text


def test_every_page_is_built_and_the_readme_is_a_front_page(site):
    pages = {p.stem for p in (ROOT / "docs").glob("*.md")}
    built = {p.parent.name for p in site.glob("*/index.html")} | {"index"}
    assert pages <= built, pages - built
    # The front page's sections come from README.md itself (snippets), not from a copy.
    assert "Surface ships drop heterogeneous robots" in _text(site / "index.html")
    assert len((ROOT / "README.md").read_text().splitlines()) <= README_LINES
