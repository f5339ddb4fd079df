"""A run as HTML, for a notebook: :meth:`RunResult._repr_html_` returns :func:`run_html`.

One compact table: the scene, the seed, the engine's status, robots placed of those carried,
the repair rounds and why the run stopped, then the verdict's own table (every check, pass
or fail, and the largest holes: :func:`uwcover_verify.verdict.html`). Standard library only.
"""
from __future__ import annotations

from html import escape
from pathlib import Path


def run_html(result) -> str:
    """``result`` (a :class:`~uwcover.pipeline.RunResult`) as an HTML fragment."""
    dep, scene = result.deployment, result.scene
    placed = sum(r.status == "placed" for r in dep.robots)
    if result.verdict is None:
        verdict = "not verified"
    else:
        verdict = "PASS" if result.verdict.passed else "FAIL (" + ", ".join(result.verdict.failed_checks) + ")"
    rows = [("scene", f"{scene.name}" + (f" ({Path(scene.path).name})" if scene.path else "")),
            ("seed", dep.seed if dep.seed is not None else scene.seed),
            ("status", dep.status),
            ("robots placed", f"{placed} of {len(dep.robots)}"),
            ("repair rounds", f"{len(result.rounds)}" + (f": {result.stopped}" if result.stopped else "")),
            ("verdict", verdict),
            ("wall time", f"engine {result.engine_s:.2f} s, verifier {result.verify_s:.2f} s")]
    head = "".join(f"<tr><th style='text-align:left'>{escape(k)}</th><td style='text-align:left'>"
                   f"{escape(str(v))}</td></tr>" for k, v in rows)
    out = (f"<div class='uwcover-run'><table><caption style='text-align:left'><b>uwcover run</b>"
           f"{' (literal Algorithm 1)' if result.literal else ''}</caption>{head}</table>")
    if result.verdict is not None:
        from uwcover_verify.verdict import html

        out += html(result.verdict)
    return out + "</div>"
