"""Error types shared by every loader in the stack."""

from __future__ import annotations

import os


class InvalidFileError(ValueError):
    """A file the stack was asked to load is missing, corrupt or of the wrong kind.

    The message always names the file and the problem, e.g.
    ``model.json: checksum mismatch (file is corrupt or was edited)``.
    """

    def __init__(self, path: str | os.PathLike, problem: str):
        self.path = os.fspath(path)
        self.problem = problem
        super().__init__(f'{self.path}: {problem}')
