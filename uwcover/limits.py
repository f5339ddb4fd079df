"""Limits the file formats share: a scene and a deployment record hold at most as many robots
(the scene loader refuses a fleet past it, the deployment and CSV readers stop parsing at it)."""
from __future__ import annotations

#: Robots of all ships together, in a scene and in a deployment record.
MAX_ROBOTS = 100_000
