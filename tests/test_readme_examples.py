"""Every ```python block of README.md and docs/*.md, run as written in the fresh venv built from
the wheel (tests/conftest.py's ``venv``), each in its own empty folder outside the checkout: what
a user who copies it gets.

A block that defines ``test_*`` functions is a test file: it runs under pytest there (the
fixtures it names are the installed plugin's). A block may opt out only with a reason the
reader sees: the paragraph just before it ends with "(not run by the tests: REASON)". The
opt-outs are counted and listed here, so a new one shows in review.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.conftest import ROOT, run_in

PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```python\n(.*?)^```$", re.S | re.M)
OPT_OUT = re.compile(r"\(not run by the tests: ([^)]+)\)\s*$")
#: (page, line) -> reason of every block that opts out; none today.
OPTED_OUT: dict[tuple[str, int], str] = {}


def _blocks() -> tuple[list[tuple[str, int, str]], dict[tuple[str, int], str]]:
    run, skipped = [], {}
    for page in PAGES:
        text = page.read_text()
        for m in FENCE.finditer(text):
            name, line = page.relative_to(ROOT).as_posix(), text.count("\n", 0, m.start()) + 1
            before = text[:m.start()].rstrip().rsplit("\n\n", 1)[-1]
            reason = OPT_OUT.search(before)
            if reason:
                skipped[(name, line)] = reason.group(1)
            else:
                run.append((name, line, m.group(1)))
    return run, skipped


BLOCKS, SKIPPED = _blocks()


def test_the_blocks_are_found_and_every_opt_out_is_listed():
    assert {name for name, _, _ in BLOCKS} >= {"README.md", "docs/verifier.md"}
    assert SKIPPED == OPTED_OUT  # each with the reason its page gives


@pytest.mark.parametrize("page, line, code", BLOCKS, ids=[f"{n}:{ln}" for n, ln, _ in BLOCKS])
def test_the_block_runs_as_written_from_the_installed_wheel(venv, tmp_path, page, line, code):
    if re.search(r"^def test_\w+\(", code, re.M):
        (tmp_path / "test_example.py").write_text(code)
        done = run_in(venv, ["-m", "pytest", "-q", "-p", "no:cacheprovider", "test_example.py"], cwd=tmp_path)
        ran = re.search(r"(\d+) passed", done.stdout)
        assert done.returncode == 0 and ran, f"{page}:{line}\n" + done.stdout[-3000:] + done.stderr[-3000:]
    else:
        (tmp_path / "example.py").write_text(code)
        done = run_in(venv, ["example.py"], cwd=tmp_path)
        assert done.returncode == 0, f"{page}:{line}\n" + done.stdout[-3000:] + done.stderr[-3000:]
    assert not Path(tmp_path).is_relative_to(ROOT)
