"""The verdict: one result per check, the figures behind it, and where it failed.

``passed`` is true when no *enforced* check failed. A check that is reported but not enforced
(uplink by default, two-way links) still says ``fail`` when it fails: the status is the
truth, ``enforced`` is the policy. The JSON holds no timings, so the same inputs give the
same bytes.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from uwcover_verify.grid import Grid
from uwcover_verify.holes import HoleSet
from uwcover_verify.links import Links

if TYPE_CHECKING:  # for the annotations only
    from uwcover_verify.paths import PathFailure
    from uwcover_verify.reach import ReachMap

SCHEMA = "uwcover.verdict/1"
STATUSES = ("pass", "fail", "not_applicable")
# Locations listed per check in the JSON; the figures always count them all.
MAX_WHERE = 200


@dataclass
class CheckResult:
    """One check. ``figures``: JSON-ready numbers; ``where``: JSON-ready locations of the
    failures (holes, robots, segments), most important first; ``note``: one readable line."""

    name: str
    status: str
    figures: dict[str, Any] = field(default_factory=dict)
    where: list[Any] = field(default_factory=list)
    enforced: bool = True
    note: str = ""
    #: Further readable lines the summary prints under ``note`` (the figures hold the numbers;
    #: not in the JSON).
    lines: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")

    @property
    def failed(self) -> bool:
        """Failed and enforced: this check fails the verdict."""
        return self.status == "fail" and self.enforced

    def to_json(self) -> dict[str, Any]:
        return {"status": self.status, "enforced": self.enforced, "note": self.note,
                "figures": self.figures, "where": self.where[:MAX_WHERE],
                "where_total": len(self.where)}


@dataclass
class Verdict:
    """Everything the verifier found.

    The arrays are there for plots and recordings: ``holes`` / ``los_holes`` (voxels and
    components), ``unobservable`` (the water set apart from them), ``links`` (indices into
    ``robot_ids`` / ``positions`` of placed robots).
    """

    checks: dict[str, CheckResult]
    inputs: dict[str, Any]
    grid: Grid
    holes: HoleSet
    los_holes: HoleSet | None
    links: Links
    robot_ids: np.ndarray
    positions: np.ndarray
    path_failures: list[PathFailure] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    # Slabs the voxel checks ran in (verify.blocks); not in the JSON: any count gives the same verdict.
    blocks: int = 1
    # Unobservable water (reachable water no reachable robot position sees within range,
    # verify.sight): its components, and the search's figures. Reported, never failed.
    unobservable: HoleSet | None = None
    observability: dict[str, Any] = field(default_factory=dict)
    # The reachable robot positions, one bit a voxel (verify.reach.ReachMap); not in the JSON.
    reach: ReachMap | None = None
    # Line-of-sight hole voxels found by refinement (verify.refine): ``(cells (m, 3) int64,
    # witness (m, 3) [m])``, a sub-centre of each that no robot sees; not in the JSON.
    los_witness: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def passed(self) -> bool:
        return not any(c.failed for c in self.checks.values())

    def __repr__(self) -> str:
        state = "PASS" if self.passed else f"FAIL {self.failed_checks}"
        return (f"Verdict({state}, scene={self.inputs.get('scene')!r}, "
                f"robots_placed={self.inputs.get('robots_placed')}, "
                f"resolution_m={self.inputs.get('resolution_m')})")

    @property
    def failed_checks(self) -> list[str]:
        return [name for name, c in self.checks.items() if c.failed]

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"schema": SCHEMA, "passed": self.passed, "failed": self.failed_checks,
                                 "inputs": self.inputs,
                                 "checks": {name: c.to_json() for name, c in self.checks.items()}}
        if self.unobservable is not None:
            where = [h.to_json() for h in self.unobservable.holes]
            out["unobservable"] = dict(self.observability, where=where[:MAX_WHERE], where_total=len(where))
        return out

    def _repr_html_(self) -> str:
        """A notebook's view: a compact table of the inputs, every check (pass or fail, its
        note) and the largest holes (:func:`html`)."""
        return html(self)

    def summary(self) -> str:
        """A readable multi-line summary: the verdict, then one line per check, then the
        largest holes."""
        i = self.inputs
        shape = " x ".join(str(s) for s in i["grid_shape"])
        lines = [f"verify: {'PASS' if self.passed else 'FAIL'}  scene {i['scene']}, "
                 f"{i['robots_placed']} robots placed, {shape} voxels of "
                 f"{' x '.join(f'{s:g}' for s in i['voxel_size_m'])} m"]
        width = max(len(n) for n in self.checks)
        for name, c in self.checks.items():
            status = {"pass": "pass", "fail": "FAIL", "not_applicable": "n/a"}[c.status]
            if c.status == "fail" and not c.enforced:
                status = "fail (reported, not enforced)"
            lines.append(f"  {name:<{width}}  {status:<4}  {c.note}")
            lines.extend(f"  {'':<{width}}        {line}" for line in c.lines)
        un = self.observability
        if un.get("volume_m3"):
            lines.append(f"  unobservable: {un['volume_m3']:,.1f} m^3 in {un['components']} components that no "
                         f"reachable position sees within {un['range_m']:g} m (not failed)")
        if un.get("not_shown_voxels"):
            lines.append(f"  unobservable: {un['not_shown_voxels']} voxels not shown (the search's ray budget "
                         f"ended); they count as observable")
        for title, hs in (("holes", self.holes), ("line-of-sight holes", self.los_holes),
                          ("unobservable water", self.unobservable)):
            if hs is None or not hs.holes:
                continue
            lines.append(f"  largest {title}:")
            for h in hs.holes[:5]:
                # Not c: that names the CheckResult of the loop above, and a name keeps one type.
                centre = ", ".join(f"{v:.1f}" for v in h.centroid)
                lo = ", ".join(f"{v:.0f}" for v in h.bbox_min)
                hi = ", ".join(f"{v:.0f}" for v in h.bbox_max)
                tag = "" if h.reachable else "  (unreachable)"
                lines.append(f"    {h.volume_m3:12.1f} m^3 at ({centre}), box ({lo}) to ({hi}){tag}")
            if len(hs.holes) > 5:
                lines.append(f"    ... and {len(hs.holes) - 5} more")
        return "\n".join(lines)


#: Holes a notebook table lists per kind (the rest are counted).
HTML_HOLES = 5
_STATUS_HTML = {"pass": ("pass", "#1a7f37"), "fail": ("FAIL", "#cf222e"), "not_applicable": ("n/a", "#6e7781")}


def html(verdict: Verdict, *, title: bool = True) -> str:
    """``verdict`` as an HTML fragment for a notebook: the verdict and its inputs (scene,
    robots placed, voxels), one row a check (status, enforced or only reported, note), then
    the largest holes of each kind (volume [m^3], centroid [m], reachable). ``title=False``
    leaves out the first line, for a table that embeds it (a run's)."""
    from html import escape

    i = verdict.inputs
    rows = []
    if title:
        shape = " x ".join(str(s) for s in i.get("grid_shape", ()))
        size = " x ".join(f"{s:g}" for s in i.get("voxel_size_m", ()))
        rows.append(f"<caption style='text-align:left'><b>verify: {'PASS' if verdict.passed else 'FAIL'}</b> "
                    f"scene {escape(str(i.get('scene')))}, {i.get('robots_placed')} robots placed, "
                    f"{shape} voxels of {size} m</caption>")
    rows.append("<tr><th style='text-align:left'>check</th><th style='text-align:left'>status</th>"
                "<th style='text-align:left'>figures</th></tr>")
    for name, c in verdict.checks.items():
        word, colour = _STATUS_HTML[c.status]
        if c.status == "fail" and not c.enforced:
            word, colour = "fail (reported, not enforced)", "#9a6700"
        rows.append(f"<tr><td>{escape(name)}</td><td style='color:{colour}'><b>{escape(word)}</b></td>"
                    f"<td style='text-align:left'>{escape(c.note)}</td></tr>")
    for kind, hs in (("hole", verdict.holes), ("line-of-sight hole", verdict.los_holes),
                     ("unobservable water", verdict.unobservable)):
        if hs is None or not hs.holes:
            continue
        for h in hs.holes[:HTML_HOLES]:
            centre = ", ".join(f"{v:.1f}" for v in h.centroid)
            tag = "" if h.reachable else " (unreachable)"
            rows.append(f"<tr><td>largest {escape(kind)}</td><td>{h.volume_m3:,.1f} m<sup>3</sup></td>"
                        f"<td style='text-align:left'>at ({centre}) m{tag}</td></tr>")
        if len(hs.holes) > HTML_HOLES:
            rows.append(f"<tr><td></td><td></td><td style='text-align:left'>... and "
                        f"{len(hs.holes) - HTML_HOLES} more {escape(kind)}s</td></tr>")
    return "<table class='uwcover-verdict'>" + "".join(rows) + "</table>"
