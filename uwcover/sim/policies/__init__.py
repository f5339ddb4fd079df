"""Placement policies (``policy.frontier`` in a scene): one module each, behind one interface
(:class:`~uwcover.sim.policies.base.Policy`). A policy reads the network through a
:class:`~uwcover.sim.policies.view.NetworkView` and answers a
:class:`~uwcover.sim.policies.base.Choice` or ``None``; the engine calls it at every drop.

``first``, ``random``, ``nearest_ship`` and ``max_new_volume`` pick among the frontierPoints of
the nearest host the directed search finds (Algorithm 1, lines 8-10); ``volume_greedy``,
``blueprint`` and ``shadow_greedy`` go beyond the paper (docs/placement.md, docs/fidelity.md,
docs/shadows.md).
"""
from __future__ import annotations

from typing import Callable

from uwcover.scene import Scene
from uwcover.sim.policies.base import Choice, HostFrontier, Policy
from uwcover.sim.policies.blueprint import Blueprint, blueprint_of
from uwcover.sim.policies.first import First
from uwcover.sim.policies.max_new_volume import MaxNewVolume
from uwcover.sim.policies.nearest_ship import NearestShip
from uwcover.sim.policies.random import Random
from uwcover.sim.policies.shadow_greedy import ShadowGreedy
from uwcover.sim.policies.view import NetworkView
from uwcover.sim.policies.volume_greedy import VolumeGreedy

#: Every policy by its name in a scene, in the scene format's order (a test checks it against
#: :data:`uwcover.scene.POLICIES`, the names the loader accepts).
REGISTRY: dict[str, type] = {
    "first": First,
    "random": Random,
    "nearest_ship": NearestShip,
    "max_new_volume": MaxNewVolume,
    "volume_greedy": VolumeGreedy,
    "blueprint": Blueprint,
    "shadow_greedy": ShadowGreedy,
}


def make_policy(scene: Scene, plan_of: Callable[[Scene], object] = blueprint_of) -> Policy:
    """The policy ``scene.policy.frontier`` names, made for ``scene``; a planned one gets
    ``plan_of(scene)``."""
    cls = REGISTRY[scene.policy.frontier]
    return cls(scene, plan_of(scene)) if cls.planned else cls(scene)


__all__ = ["REGISTRY", "Blueprint", "Choice", "First", "HostFrontier", "MaxNewVolume", "NearestShip",
           "NetworkView", "Policy", "Random", "ShadowGreedy", "VolumeGreedy", "blueprint_of", "make_policy"]
