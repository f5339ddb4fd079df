"""mypy --strict on the public face: the files pyproject.toml's ``[tool.mypy]`` names (the
package root, the pipeline, the scene format, the deployment format, the verifier's entry
point and verdict), checked with that configuration, as a user's type checker reads them.

mypy runs through ``mypy.api.run`` in a child process: mypy changes the garbage collector's
thresholds for the whole process and keeps about a million objects alive after a cold run,
whose freeing alone takes longer than the check; the child leaves without freeing them. The
cache is mypy's own in the checkout (``.mypy_cache``, which mypy keeps out of git): a warm run
takes about a second, a cold one under ten.
"""
from __future__ import annotations

import re
import subprocess
import sys
import tomllib

from tests.conftest import ROOT

CONFIG = ROOT / "pyproject.toml"
#: What mypy checks: ``[tool.mypy] files``.
PUBLIC_FACE: list[str] = tomllib.loads(CONFIG.read_text())["tool"]["mypy"]["files"]
#: Checked with the others (their types feed them) but their errors not failed yet: still being
#: annotated. Empty it (``PENDING = ()``) to hold the whole public face to zero errors.
PENDING: tuple[str, ...] = ()
#: Files and folders whose errors fail the test.
CLEAN = [f for f in PUBLIC_FACE if f not in PENDING]

_CHILD = """\
import os, sys
from mypy import api
out, err, status = api.run(sys.argv[1:])
sys.stdout.write(out)
sys.stderr.write(err)
sys.stdout.flush()
sys.stderr.flush()
os._exit(status)
"""
_REPORT = re.compile(r"^(?P<path>[^:\s]+):\d+(?::\d+)?: (?:error|note): ")


def _in(path: str, targets: list[str]) -> bool:
    return any(path == t or (t.endswith("/") and path.startswith(t)) for t in targets)


def test_public_face_is_mypy_strict_clean():
    # [tool.mypy] files and the cache are relative to the checkout.
    run = subprocess.run([sys.executable, "-c", _CHILD, "--config-file", str(CONFIG),
                          "--no-color-output", "--no-error-summary"],
                         cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert run.returncode in (0, 1), f"mypy did not run (exit {run.returncode}):\n{run.stderr}{run.stdout}"
    reports = [line for line in run.stdout.splitlines()
               if (m := _REPORT.match(line)) and _in(m["path"], CLEAN)]
    assert not reports, f"{len(reports)} mypy --strict reports on the public face:\n" + "\n".join(reports)
