"""The progress callback every long analysis takes. On the command line the callbacks are
drawn as progress bars by :func:`uwcover.errors.progress_bar` (the one place for both
command lines, which the verifier may import)."""
from __future__ import annotations

from typing import Callable

Progress = Callable[[int, int], None]  # (runs done, runs in all)
