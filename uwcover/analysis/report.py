"""``uwcover report``: markdown tables and PNG figures from a sweep's results file alone.

Four questions, each a table in ``report.md`` and a figure, each over the rows that answer
it (rows with an error are counted, never used):

- robots needed against the frontier policy, with the spread (``robots_by_policy.png``);
- hole volume against the placement noise sigma (``holes_by_noise.png``);
- share of seeds verified hole-free and connected against the robots that break, K
  (``verified_by_failures.png``);
- localization error against hops from a ship's first robot (``loc_by_hops.png``).

A figure whose x axis has one value in the rows (one policy, one placement sigma, one K, one
hop count) would be one point: it is not drawn, and ``report.md`` (and ``say``) names the
axis skipped; its table stays. Results files of earlier versions read as this version's
(:func:`uwcover.sweep.store.read_results`, which ``uwcover report`` reads them with).
"""
from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np


def _group(rows, *names):
    groups = defaultdict(list)
    for r in rows:
        groups[tuple(r.get(n) for n in names)].append(r)
    return dict(sorted(groups.items(), key=lambda kv: tuple((v is None, v) for v in kv[0])))


def _spread(values) -> dict:
    v = np.asarray([x for x in values if x is not None], dtype=float)
    if v.size == 0:
        return {"n": 0}
    q25, q50, q75 = np.percentile(v, [25, 50, 75])
    return {"n": int(v.size), "median": q50, "q25": q25, "q75": q75, "min": v.min(), "max": v.max(),
            "mean": v.mean()}


def _table(header: list[str], body: list[list]) -> str:
    def cell(x):
        if isinstance(x, float):
            return f"{x:.3g}" if abs(x) < 100 else f"{x:,.0f}"
        return "" if x is None else str(x)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(x) for x in row) + " |" for row in body]
    return "\n".join(lines)


def _scene_label(key) -> str:
    scene, mode = key
    return f"{scene} (estimate)" if mode == "estimate" else str(scene)


def _one_value(rows, name: str) -> list:
    """The one value of ``name`` over ``rows``, as a list (empty when there are more)."""
    values = {r.get(name) for r in rows}
    return list(values) if len(values) == 1 else []


def write_report(rows: list[dict], out: str | Path, *, name: str = "results",
                 meta: dict[str, str] | None = None, say=None) -> list[Path]:
    """Write ``out/report.md`` and its figures from a results file's ``rows`` and ``meta``
    (:func:`uwcover.sweep.store.read_results`; ``name``: the file's, for the title); the paths
    written. ``say``: told of each figure skipped because its axis has one value."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    meta = meta or {}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ok = [r for r in rows if r.get("error") is None]
    failed = len(rows) - len(ok)
    written: list[Path] = []
    md = [f"# Sweep report: {name}", "",
          f"{len(rows)} tasks, {len(ok)} ran, {failed} failed (see the `error` column)."]
    versions = sorted({r.get("engine_version") for r in rows if r.get("engine_version")})
    if versions:
        md.append(f"Engine version {', '.join(versions)}.")
    if "uwcover_version" in meta:
        md.append(f"Written by uwcover {meta['uwcover_version']}.")
    if "sweep_toml" in meta:
        md += ["", "The sweep file:", "", "```toml", meta["sweep_toml"].rstrip(), "```"]
    md.append("")

    def skip(what: str, axis: str, value) -> list[str]:
        """The note for a figure not drawn: its x axis has one value."""
        text = f"Figure of {what} skipped: {axis} has one value ({value}) in these rows."
        if say is not None:
            say(text)
        return ["", text]

    def save(fig, name: str) -> str:
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        written.append(out / name)
        return name

    # -- 1. robots against policy ----------------------------------------------------------
    by_scene = _group(ok, "scene", "mode")
    md += ["## Robots dropped against the frontier policy", ""]
    body = []
    for skey, srows in by_scene.items():
        for (policy,), prow in _group(srows, "policy").items():
            s, t = _spread(r["robots_dropped"] for r in prow), _spread(r["mission_time_s"] for r in prow)
            body.append([_scene_label(skey), policy, s["n"], s.get("median"), s.get("q25"), s.get("q75"),
                         s.get("min"), s.get("max"), t.get("median"),
                         sum(bool(r.get("exhausted")) for r in prow)])
    if body:
        md.append(_table(["scene", "policy", "runs", "median", "q25", "q75", "min", "max",
                          "mission_s median", "ran out"], body))
        one = _one_value(ok, "policy")
        if one:
            md += skip("robots against policy", "policy", one[0])
        else:
            fig, axes = plt.subplots(1, len(by_scene), figsize=(5 * len(by_scene), 4), squeeze=False)
            for ax, (skey, srows) in zip(axes[0], by_scene.items()):
                groups = _group(srows, "policy")
                ax.boxplot([[r["robots_dropped"] for r in g] for g in groups.values()])
                ax.set_xticks(range(1, len(groups) + 1), [str(k[0]) for k in groups], rotation=20)
                ax.set_title(_scene_label(skey))
                ax.set_ylabel("robots dropped")
            md += ["", f"![robots against policy]({save(fig, 'robots_by_policy.png')})"]
    else:
        md.append("No rows.")
    md.append("")

    # -- 2. holes against placement noise --------------------------------------------------
    verified = [r for r in ok if r.get("hole_volume_m3") is not None]
    md += ["## Hole volume against placement noise", ""]
    if verified:
        body, lines = [], []
        for skey, srows in _group(verified, "scene", "mode").items():
            xs, med, lo, hi = [], [], [], []
            for (sigma,), g in _group(srows, "placement_sigma").items():
                h, los = _spread(r["hole_volume_m3"] for r in g), _spread(r["los_hole_volume_m3"] for r in g)
                share = np.mean([(r["hole_count"] or 0) > 0 for r in g])
                body.append([_scene_label(skey), sigma, h["n"], h["median"], h["mean"], h["max"],
                             los.get("median"), los.get("max"), share])
                xs.append(sigma), med.append(h["median"]), lo.append(h["q25"]), hi.append(h["q75"])
            lines.append((_scene_label(skey), xs, med, lo, hi))
        md.append(_table(["scene", "placement sigma [m]", "runs", "holes m^3 median", "mean", "max",
                          "line-of-sight holes m^3 median", "max", "share with holes"], body))
        one = _one_value(verified, "placement_sigma")
        if one:
            md += skip("hole volume against placement noise", "placement_sigma", f"{one[0]} m")
        else:
            fig = _line_figure(lines, "placement noise sigma [m]", "hole volume [m^3] (median, quartiles)")
            md += ["", f"![holes against noise]({save(fig, 'holes_by_noise.png')})"]
    else:
        md.append("No verified rows.")
    md.append("")

    # -- 3. verified share against failures K ----------------------------------------------
    md += ["## Seeds verified hole-free and connected against failures K", ""]
    if verified:
        body, lines = [], []
        for (scene, mode, repair), srows in _group(verified, "scene", "mode", "repair").items():
            xs, ys = [], []
            for (k,), g in _group(srows, "breaks").items():
                good = [(r["hole_count"] or 0) == 0 and bool(r["downlink_ok"]) for r in g]
                passed = [bool(r["passed"]) for r in g]
                body.append([_scene_label((scene, mode)), "on" if repair else "off", k, len(g),
                             float(np.mean(good)), float(np.mean(passed))])
                xs.append(k), ys.append(float(np.mean(good)))
            lines.append((f"{_scene_label((scene, mode))}, repair {'on' if repair else 'off'}", xs, ys))
        md.append(_table(["scene", "repair", "K broken", "runs", "hole-free and connected",
                          "every enforced check passed"], body))
        one = _one_value(verified, "breaks")
        if one:
            md += skip("the verified share against failures", "breaks (K)", one[0])
        else:
            fig = _line_figure(lines, "robots broken after the build, K", "share hole-free and connected",
                               ylim=(-0.05, 1.05))
            md += ["", f"![verified share against failures]({save(fig, 'verified_by_failures.png')})"]
    else:
        md.append("No verified rows.")
    md.append("")

    # -- 4. localization error against hops ------------------------------------------------
    md += ["## Localization error against hops", ""]
    hopped = [r for r in verified if r.get("loc_by_hops")]
    if hopped:
        body, lines, every = [], [], set()
        for skey, srows in _group(hopped, "scene", "mode").items():
            n, total, worst = defaultdict(int), defaultdict(float), defaultdict(float)
            for r in srows:
                for f in r["loc_by_hops"]:
                    h = int(f["hops"])
                    n[h] += f["robots"]
                    total[h] += f["mean_m"] * f["robots"]
                    worst[h] = max(worst[h], f["max_m"])
            hs = sorted(n)
            every.update(hs)
            for h in hs:
                body.append([_scene_label(skey), h, n[h], total[h] / max(n[h], 1), worst[h]])
            lines.append((_scene_label(skey), hs, [total[h] / max(n[h], 1) for h in hs]))
        md.append(_table(["scene", "hops", "robots", "mean error [m]", "max error [m]"], body))
        if len(every) == 1:
            md += skip("localization error against hops", "hops", next(iter(every)))
        else:
            fig = _line_figure(lines, "hops from a ship's first robot", "mean localization error [m]")
            md += ["", f"![localization error against hops]({save(fig, 'loc_by_hops.png')})"]
    else:
        md.append("No verified rows with localization figures.")
    md.append("")

    if failed:
        md += ["## Failed tasks", "", _table(["scene", "seed", "error"],
               [[r.get("scene") or r.get("scene_file"), r.get("seed"), r.get("error")]
                for r in rows if r.get("error") is not None][:50]), ""]
    (out / "report.md").write_text("\n".join(md))
    return [out / "report.md", *written]


def _line_figure(lines: list[tuple], xlabel: str, ylabel: str,
                 ylim: tuple[float, float] | None = None):
    """One line a scene: ``lines`` of ``(label, xs, ys)``, or ``(label, xs, median, low,
    high)`` drawn with the band between low and high."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for label, xs, ys, *band in lines:
        ax.plot(xs, ys, "o-", label=label)
        if band:
            ax.fill_between(xs, band[0], band[1], alpha=0.2)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if ylim is not None:
        ax.set_ylim(*ylim)
    ax.legend()
    return fig
