"""The progress callback every long analysis takes."""
from __future__ import annotations

from typing import Callable

Progress = Callable[[int, int], None]  # (runs done, runs in all)
