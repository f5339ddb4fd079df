"""The error every reader of a user's file raises: one line naming the file, the key, the problem."""
from __future__ import annotations

from pathlib import Path


class InputError(ValueError):
    """A user's file is wrong. The CLI prints ``str(err)`` and exits with status 2.

    Parameters
    ----------
    path : the file at fault.
    key : dotted key path inside it (``ships[1].position``), or ``""`` for the whole file.
    problem : what is wrong, in words.
    """

    def __init__(self, path: str | Path, key: str, problem: str):
        self.path = str(path)
        self.key = key
        self.problem = problem
        where = f"{self.path}: {key}: " if key else f"{self.path}: "
        super().__init__(where + problem)
