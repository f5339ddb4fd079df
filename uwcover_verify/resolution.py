"""One rule for every verdict: voxels coarser than a quarter of the smallest r_dc are refused.

A voxel larger than :data:`COARSE_FRACTION` of the smallest r_dc cannot tell a covered
deployment from one with holes: a hole smaller than a voxel goes unseen, so a coarse grid
gives a PASS that means nothing. ``verify``, ``uwcover run``, sweeps, ``uwcover estimate``,
the pytest plugin and the Python API all ask :func:`check_resolution` (or
:func:`refuse_coarse`), so each refuses the same input with the same words; only ``--coarse``
(or ``--certify``, which decides without voxels) lets a coarse grid through, and the verdict
then says it is inconclusive.
"""
from __future__ import annotations

import math
from collections.abc import Iterable

from uwcover.errors import InputError

#: A voxel edge above this fraction of the smallest r_dc is coarse.
COARSE_FRACTION = 0.25


class CoarseResolution(InputError):
    """Voxels too coarse to judge the deployment (an :class:`InputError`, so a ``ValueError``)."""


def coarse_limit(radii: Iterable[float]) -> float | None:
    """The largest voxel edge [m] that still judges robots of these r_dc, ``None`` without any."""
    radii = [float(r) for r in radii]
    return COARSE_FRACTION * min(radii) if radii else None


def coarse_problem(resolution: float, radii: Iterable[float], *, flag: str = "--resolution",
                   escape: str | None = "--coarse") -> str | None:
    """The refusal in words when ``resolution`` [m] is coarse for ``radii`` [m], else ``None``.
    ``flag``: how the caller names the setting; ``escape``: how the caller accepts an
    inconclusive verdict anyway (``None``: it cannot)."""
    radii = [float(r) for r in radii]
    limit = coarse_limit(radii)
    if limit is None or not resolution > limit:
        return None
    text = (f"{resolution:g} m voxels are coarser than a quarter of the smallest r_dc "
            f"({min(radii):g} m): holes smaller than a voxel would go unseen. Use {flag} "
            f"{limit:g} or less")
    if escape:
        text += f", or {escape} to accept an inconclusive verdict"
    return text


def refuse_coarse(where: str, key: str, resolution: float, radii: Iterable[float], *,
                  flag: str = "--resolution", escape: str | None = "--coarse") -> None:
    """Raise :class:`CoarseResolution` (naming ``where`` and ``key``) when ``resolution`` is
    coarse for ``radii``."""
    problem = coarse_problem(resolution, radii, flag=flag, escape=escape)
    if problem is not None:
        raise CoarseResolution(where, key, problem)


def check_resolution(scene, radii, resolution: float, *, coarse: bool, certify: bool,
                     flag: str = "--resolution", escape: str | None = "--coarse") -> bool:
    """Refuse a grid too large to judge, or voxels too coarse to judge (above
    :data:`COARSE_FRACTION` of the smallest r_dc) unless ``coarse`` or ``certify``. Returns
    whether the grid is coarse. Raises :class:`InputError` (:class:`CoarseResolution` for
    coarse voxels). The same rule and words as ``verify``'s command line."""
    from uwcover_verify.grid import make_grid

    ws = scene.workspace
    if not (isinstance(resolution, (int, float)) and math.isfinite(resolution) and resolution > 0):
        raise InputError(flag, "", f"must be a finite number > 0, got {resolution!r}")
    try:
        make_grid(ws.min, ws.max, resolution)
    except (ValueError, OverflowError, ZeroDivisionError) as err:
        raise InputError(flag, "", f"{err}; raise {flag}") from None
    problem = coarse_problem(resolution, radii, flag=flag, escape=escape)
    if problem is None:
        return False
    if not (coarse or certify):
        raise CoarseResolution(flag, "", problem)
    return True


def fleet_radii(scene) -> list[float]:
    """The r_dc [m] of every robot the scene's ships carry: what a run of it places."""
    return [float(spec.r_dc) for ship in scene.ships for spec in ship.robots]


def placed_radii(deployment) -> list[float]:
    """The r_dc [m] of the deployment's placed robots: what a verdict on it judges."""
    return [float(r.r_dc) for r in deployment.placed()]
