"""Per-taxel calibration: ``force = gain * (reading - offset)``, tare, and a validated JSON file.

The file (``tactile_driver.calibration`` version 1) is plain JSON, small enough to read and diff::

    {"format": "tactile_driver.calibration", "version": 1, "n_side": 64,
     "offset": [[...64 floats...], ...64 rows...], "gain": [[...], ...], "tare_frames": 100}

``offset`` is in newtons (the reading at rest), ``gain`` is dimensionless (1 = the device's own
scale is right). :func:`load_calibration` refuses a file that is not exactly this, naming the file
and the problem; no pickle is involved anywhere.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tactile_common.core.errors import InvalidFileError, parse_json

FORMAT = 'tactile_driver.calibration'
VERSION = 1
MAX_SIDE = 1024
#: Refuse larger files before parsing (a 1024 x 1024 calibration is about 40 MB of JSON).
MAX_BYTES = 64 * 1024 * 1024


@dataclass(frozen=True)
class Calibration:
    """``offset`` (N, N) float32 newtons, ``gain`` (N, N) float32, ``tare_frames`` averaged."""
    offset: np.ndarray
    gain: np.ndarray
    tare_frames: int = 0

    def __post_init__(self):
        problem = calibration_problem(self.offset, self.gain)
        if problem:
            raise ValueError(problem)

    @property
    def n_side(self) -> int:
        return int(self.offset.shape[0])

    @classmethod
    def identity(cls, n_side: int) -> 'Calibration':
        return cls(np.zeros((n_side, n_side), np.float32), np.ones((n_side, n_side), np.float32))

    def apply(self, reading: np.ndarray) -> np.ndarray:
        """``(N, N)`` reading (N) -> calibrated ``(N, N)`` float32 forces (N)."""
        return (self.gain * (reading - self.offset)).astype(np.float32, copy=False)

    def with_offset(self, offset: np.ndarray, frames: int) -> 'Calibration':
        return Calibration(np.asarray(offset, np.float32), self.gain, int(frames))

    def to_json(self) -> str:
        return json.dumps({'format': FORMAT, 'version': VERSION, 'n_side': self.n_side,
                           'offset': self.offset.astype(float).tolist(),
                           'gain': self.gain.astype(float).tolist(),
                           'tare_frames': self.tare_frames})


def calibration_problem(offset, gain) -> str | None:
    """Why ``offset``/``gain`` are not a usable calibration, or None."""
    for name, a in (('offset', offset), ('gain', gain)):
        if not isinstance(a, np.ndarray) or a.ndim != 2 or a.shape[0] != a.shape[1] \
                or not 1 <= a.shape[0] <= MAX_SIDE:
            return f'{name} must be a square N x N array (1 <= N <= {MAX_SIDE}), got shape ' \
                   f'{getattr(a, "shape", None)}'
        if not np.isfinite(a).all():
            return f'{name} contains NaN or Inf'
    if offset.shape != gain.shape:
        return (f'offset is {offset.shape[0]} x {offset.shape[1]} but gain is '
                f'{gain.shape[0]} x {gain.shape[1]}')
    if (gain < 0).any():
        return f'gain must be >= 0 (0 = a dead taxel), got a minimum of {float(gain.min()):g}'
    return None


def tare(frames: np.ndarray, previous: Calibration | None = None) -> Calibration:
    """Zero offset = per-taxel mean of ``frames`` ``(K, N, N)`` newtons taken at rest; the gain of
    ``previous`` is kept (identity if None or of another size)."""
    frames = np.asarray(frames, dtype=np.float64)
    if frames.ndim != 3 or frames.shape[0] < 1 or frames.shape[1] != frames.shape[2]:
        raise ValueError(f'tare needs (K, N, N) frames, got shape {frames.shape}')
    n = frames.shape[1]
    base = previous if previous is not None and previous.n_side == n else Calibration.identity(n)
    return base.with_offset(frames.mean(axis=0), frames.shape[0])


def parse_calibration(text: str, path: str | os.PathLike = '<calibration>') -> Calibration:
    """Validate calibration JSON (schema:
    :class:`tactile_driver.core.calibration_schema.CalibrationDocument`); raises
    :class:`InvalidFileError` naming ``path`` and the field."""
    from tactile_common.core.schema import validate
    from tactile_driver.core.calibration_schema import CalibrationDocument, describe

    try:
        doc = parse_json(text, 'calibration')
    except ValueError as exc:
        raise InvalidFileError(path, str(exc)) from None
    cal = validate(CalibrationDocument, doc, describe, path)
    return Calibration(*cal.arrays(), cal.tare_frames)


def load_calibration(path: str | os.PathLike) -> Calibration:
    """Read and validate a calibration file (see the module docstring)."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise InvalidFileError(path, f'{size} bytes is too large for a calibration file')
        text = path.read_text(encoding='utf-8')
    except UnicodeDecodeError:
        raise InvalidFileError(path, 'not UTF-8 text') from None
    except OSError as exc:
        raise InvalidFileError(path, f'cannot read ({exc.strerror or exc})') from None
    return parse_calibration(text, path)


def save_calibration(cal: Calibration, path: str | os.PathLike) -> Path:
    """Write atomically (temporary file + rename), so a crash never leaves half a file."""
    path = Path(path)
    tmp = path.with_name(path.name + '.tmp')
    tmp.write_text(cal.to_json(), encoding='utf-8')
    os.replace(tmp, path)
    return path
