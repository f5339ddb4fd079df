"""A robot's body against the world: where it fits clear of rock, and where a target is pulled
back to so that it does (``sensing.body_radius``)."""
from __future__ import annotations

import numpy as np

from uwcover.scene import Scene


class Body:
    """The robot's body against the world, in the engine's own geometry (not the verifier's):
    a ball of ``sensing.body_radius`` [m] that keeps that clearance from rock. A place it does
    not fit is no place to send a robot: in water thinner than the body (rock within the
    radius) the verifier finds no robot position. The sea surface is left out of the test
    (``surface=False``, the default): in open water a target near the surface lies in a robot
    position all the same (the verifier's positions have samples below it), so the paper's
    run is left as it was where no rock is near."""

    #: Steps [m] along a segment when a target is pulled back to where the body fits.
    STEP = 0.25
    #: Samples [m] along a leg where the body must fit: between two of them the clearance
    #: dips by at most half of this below theirs.
    LEG_STEP = 0.05
    #: Samples [m] along a leg for the quick test of many legs at once (:meth:`legs_fit`):
    #: a slit narrower than ``2 * radius - LEGS_STEP`` across a leg is always met.
    LEGS_STEP = 0.5
    #: [m] what :meth:`legs_fit` takes off a sample's clearance before it vouches for the
    #: samples after it: far more than the float32 error of two distance queries, so a
    #: sample it vouches for would have passed its own query.
    VOUCH_SLACK = 0.01

    def __init__(self, scene: Scene):
        self.radius = float(getattr(scene.sensing, "body_radius", 0.0))
        self._origin = np.array(scene.workspace.min, dtype=float)
        self._rs = None
        if self.radius > 0 and scene.obstacles:
            from uwcover.geometry.shapes import combined_mesh
            from uwcover.geometry.world import raycasting_scene

            mesh = combined_mesh(scene)
            if len(mesh.faces):
                self._rs = raycasting_scene(mesh.vertices, mesh.faces, self._origin)

    def clearance(self, points: np.ndarray, surface: bool = False) -> np.ndarray:
        """Distance to rock and (with ``surface``) depth below the surface, the smaller:
        ``(n, 3)`` [m] -> ``(n,)`` [m] (float32 distances; ``inf`` with no rock and no
        surface)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        out = points[:, 2].copy() if surface else np.full(len(points), np.inf)
        if self._rs is not None and len(points):
            from uwcover.geometry._open3d import o3d

            q = o3d.core.Tensor(np.ascontiguousarray((points - self._origin).astype(np.float32)))
            out = np.minimum(out, self._rs.compute_distance(q).numpy().astype(float))
        return out

    def fits(self, points: np.ndarray, surface: bool = False) -> np.ndarray:
        """Whether the body fits at each point: ``(n, 3)`` [m] -> ``(n,) bool``."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        if self.radius <= 0 or (not surface and self._rs is None):
            return np.ones(len(points), dtype=bool)
        return self.clearance(points, surface) >= self.radius

    def pull_back(self, start: np.ndarray, target: np.ndarray, surface: bool = False) -> np.ndarray:
        """``target`` when the body fits there, else the point nearest it on the segment back
        to ``start`` where it does, in steps of :attr:`STEP` (``start`` itself when none)."""
        if self.radius <= 0 or self.fits(target[None], surface)[0]:
            return target
        gap = np.asarray(target, dtype=float) - start
        n = int(np.ceil(np.linalg.norm(gap) / self.STEP))
        if n < 1:
            return target
        pts = target - gap * (np.arange(1, n + 1) / n)[:, None]
        ok = np.flatnonzero(self.fits(pts, surface))
        return pts[ok[0]] if len(ok) else np.asarray(start, dtype=float).copy()

    def legs_fit(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """Whether the body fits at every :attr:`LEGS_STEP` along each leg (ends included):
        ``(n, 3)``, ``(n, 3)`` [m] -> ``(n,) bool``. Coarser than :meth:`stop`, so a leg it
        passes may still stop a little short; one it fails does stop short."""
        starts = np.asarray(starts, dtype=float).reshape(-1, 3)
        ends = np.asarray(ends, dtype=float).reshape(-1, 3)
        out = np.ones(len(starts), dtype=bool)
        if self.radius <= 0 or self._rs is None or not len(starts):
            return out
        length = np.linalg.norm(ends - starts, axis=1)
        steps = np.maximum(1, np.ceil(length / self.LEGS_STEP)).astype(np.int64)
        # Sample k (1..steps) of a leg lies at k / steps of it. Clearance is 1-Lipschitz, so a
        # sample of clearance c vouches for every later sample within c - radius - slack of
        # it: each leg asks its first sample not yet vouched for, and in open water one or
        # two queries answer a leg of a hundred samples. The answer is the one every sample's
        # own query gives (VOUCH_SLACK).
        k = np.ones(len(starts), dtype=np.int64)
        live = np.arange(len(starts))
        spacing = length / steps
        while len(live):
            frac = (k[live] / steps[live])[:, None]
            c = self.clearance(starts[live] + (ends[live] - starts[live]) * frac)
            fail = c < self.radius
            out[live[fail]] = False
            reach = np.floor((c - self.radius - self.VOUCH_SLACK) / np.maximum(spacing[live], 1e-12))
            k[live] += 1 + np.clip(reach, 0, steps[live]).astype(np.int64)
            live = live[~fail & (k[live] <= steps[live])]
        return out

    def stop(self, start: np.ndarray, target: np.ndarray, surface: bool = False) -> np.ndarray:
        """Where a robot going straight from ``start`` toward ``target`` stops: ``target``
        when its body fits all the way (at every :attr:`LEG_STEP` along the segment), else
        the last point before the first where it does not (``start`` itself when that is
        the first step). A slit narrower than the body stops the robot: the verifier floods
        only through water the body passes, so a robot sent through one would stand where
        no ship's robot can be."""
        target = np.asarray(target, dtype=float)
        if self.radius <= 0 or (not surface and self._rs is None):
            return target
        gap = target - np.asarray(start, dtype=float)
        n = int(np.ceil(np.linalg.norm(gap) / self.LEG_STEP))
        if n < 1:
            return target if self.fits(target[None], surface)[0] else np.asarray(start, dtype=float).copy()
        pts = start + gap * (np.arange(1, n + 1) / n)[:, None]
        ok = self.fits(pts, surface)
        if ok.all():
            return target
        first = int(np.argmin(ok))
        return pts[first - 1] if first > 0 else np.asarray(start, dtype=float).copy()
