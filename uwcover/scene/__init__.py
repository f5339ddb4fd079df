"""The scene file format (TOML): its model, its loader and the obstacle geometry it defines.

``verify`` may import this package: it is a file format, not engine logic.
"""
from uwcover.scene.errors import InputError
from uwcover.scene.load import load_scene, parse_scene
from uwcover.scene.model import (
    Box,
    Cylinder,
    Delays,
    Faults,
    Heightfield,
    MeshFile,
    Noise,
    Obstacle,
    Policy,
    RobotSpec,
    Scene,
    Sensing,
    Ship,
    Sphere,
    Workspace,
    paper_robot,
)

__all__ = [
    "Box", "Cylinder", "Delays", "Faults", "Heightfield", "InputError", "MeshFile", "Noise",
    "Obstacle", "Policy", "RobotSpec", "Scene", "Sensing", "Ship", "Sphere", "Workspace",
    "load_scene", "paper_robot", "parse_scene",
]
