"""The error every motion-file reader raises: one line naming the file and the problem."""

from __future__ import annotations

import os

from quadgen.errors import QuadgenError


class MotionFormatError(QuadgenError, ValueError):
    """A motion file cannot be read. The message names the file and the problem."""

    def __init__(self, path: str | os.PathLike[str] | None, problem: str) -> None:
        self.path = None if path is None else str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}" if self.path else problem)
