"""Energy: what each robot with a battery used and has left, against its scene's manifest.

A robot record holds ``energy_used_j`` and ``energy_left_j`` [J] when its manifest entry gives
``energy_j`` (the battery). The check reports the lowest remaining energy and fails when a
robot's used and left do not add up to its battery (the record contradicts the scene), or a
robot with a battery in the scene has no energy in the record.
"""
from __future__ import annotations

from typing import Any

#: used + left must equal the battery to this relative tolerance [1] (sums of many legs).
ENERGY_RTOL = 1e-6


def battery_of(record: Any, scene: Any) -> float | None:
    """The manifest's ``energy_j`` [J] of the robot ``record`` (by its ship and drop index);
    ``None`` when the scene gives none or the record names no ship slot."""
    if record.ship is None or record.index is None or not 0 <= record.ship < len(scene.ships):
        return None
    robots = scene.ships[record.ship].robots
    if not 1 <= record.index <= len(robots):
        return None
    return robots[record.index - 1].energy_j  # type: ignore[no-any-return]


def energy_check(robots: list, scene: Any) -> Any:
    """The ``energy`` check over every robot record ``robots`` (``Deployment.robots``) in
    ``scene``: ``not_applicable`` when neither the scene nor the record holds energy. Figures:
    ``robots`` with energy, ``lowest_left_j`` and its ``lowest_robot``, ``used_j`` in all;
    ``where``: robots whose record contradicts the battery."""
    from uwcover_verify.verdict import CheckResult  # verdict imports the links module

    rows, where = [], []
    for r in robots:
        battery = battery_of(r, scene)
        has = r.energy_used_j is not None or r.energy_left_j is not None
        if battery is None and not has:
            continue
        if battery is not None and (r.energy_used_j is None or r.energy_left_j is None):
            if r.status != "in_ship" or has:
                where.append({"robot": int(r.id), "problem": f"battery {battery:g} J in the scene, "
                              "no energy_used_j and energy_left_j in the record"})
            continue
        if battery is None:
            where.append({"robot": int(r.id), "problem": "energy in the record, no energy_j in "
                          "the scene's manifest"})
            continue
        total = r.energy_used_j + r.energy_left_j
        if abs(total - battery) > ENERGY_RTOL * battery:
            where.append({"robot": int(r.id), "problem": f"used {r.energy_used_j:g} J + left "
                          f"{r.energy_left_j:g} J = {total:g} J, not the battery {battery:g} J"})
        rows.append((float(r.energy_left_j), int(r.id), float(r.energy_used_j)))
    if not rows and not where:
        return CheckResult("energy", "not_applicable", note="no robot has an energy limit")
    low = min(rows) if rows else None
    figures = {"robots": len(rows), "lowest_left_j": None if low is None else low[0],
               "lowest_robot": None if low is None else low[1],
               "used_j": float(sum(u for _, _, u in rows)), "contradictions": len(where)}
    note = (f"{len(rows)} robots with a battery" + ("" if low is None else
            f"; lowest left {low[0]:,.1f} J (robot {low[1]}); {figures['used_j']:,.1f} J used in all"))
    if where:
        note += f"; {len(where)} records contradict the battery ({where[0]['problem']})"
    return CheckResult("energy", "fail" if where else "pass", figures, where, note=note)
