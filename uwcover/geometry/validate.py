"""Checks of a scene that need its geometry: every obstacle builds into a closed solid (mesh and
grid files are read and checked here, not by the format layer) and no ship sits inside one.

Raises :class:`~uwcover.errors.InputError` naming the scene file and the key, like the format's
own checks, so a user sees one kind of message whichever layer found the problem.
"""
from __future__ import annotations

import numpy as np

from uwcover.errors import InputError
from uwcover.geometry.heightfield import load_depth_grid, surface_depth
from uwcover.geometry.shapes import obstacle_meshes
from uwcover.scene import Heightfield, Scene


def check_scene(scene: Scene, world=None) -> None:
    """Build the obstacle geometry of ``scene`` (which checks the mesh files) and reject ships
    inside it. ``world``: a :class:`~uwcover.geometry.world.World` to reuse, if one is built."""
    if not scene.obstacles:
        return
    where = scene.path or "<scene>"
    obstacle_meshes(scene)
    ships = np.array([s.position for s in scene.ships], dtype=float)
    # A ship exactly on a seabed is on the solid's boundary, where ray parity may go either
    # way: compare with the surface itself.
    for o_k, o in enumerate(scene.obstacles):
        if isinstance(o, Heightfield):
            grid = load_depth_grid(o, str(where), f"obstacles[{o_k}]")
            floor = surface_depth(grid, o.cell, o.origin, ships[:, :2])
            for k, z in enumerate(floor):
                if not np.isnan(z) and ships[k, 2] >= z:
                    raise InputError(where, f"ships[{k}].position", f"ship {scene.ships[k].name} "
                                     f"is on or under the seabed obstacles[{o_k}] (seabed z = "
                                     f"{z:g} m there, ship z = {ships[k, 2]:g} m)")
    if world is None:
        from uwcover.geometry.world import World

        world = World(scene)
    occupied = world.occupancy(ships)  # (obstacles, ships)
    for k in range(len(ships)):
        hits = np.flatnonzero(occupied[:, k])
        if len(hits):
            raise InputError(where, f"ships[{k}].position", f"ship {scene.ships[k].name} is inside "
                             f"obstacles[{hits[0]}] ({scene.obstacles[hits[0]].kind})")
