"""Error types shared by every loader in the stack."""

from __future__ import annotations

import json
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


def parse_json(text, what: str):
    """``json.loads`` whose every failure is a ``ValueError`` naming ``what`` (e.g. 'measurement
    spec'): bad syntax, a non-string, and deeply nested input such as ``'[' * 10**5``, which
    raises RecursionError — an exception the callers (node callbacks, loaders) do not expect."""
    try:
        return json.loads(text)
    except (TypeError, json.JSONDecodeError) as exc:
        raise ValueError(f'{what} is not valid JSON: {exc}') from None
    except RecursionError:
        raise ValueError(f'{what} is not valid JSON: nested too deeply') from None

