"""The scene file format (TOML): its model and its loader (tomllib and numpy only).

The obstacle geometry a scene names lives in :mod:`uwcover.geometry`. ``verify`` may import
this package: it is a file format, not engine logic.
"""
from uwcover.errors import InputError
from uwcover.scene.load import load_scene, parse_scene
from uwcover.scene.model import (
    ABSORPTION_MODELS,
    POLICIES,
    RANGE_MODES,
    Acoustics,
    Box,
    Current,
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
    "ABSORPTION_MODELS", "POLICIES", "RANGE_MODES", "Acoustics", "Box", "Current", "Cylinder", "Delays", "Faults", "Heightfield", "InputError", "MeshFile", "Noise",
    "Obstacle", "Policy", "RobotSpec", "Scene", "Sensing", "Ship", "Sphere", "Workspace",
    "load_scene", "paper_robot", "parse_scene",
]
