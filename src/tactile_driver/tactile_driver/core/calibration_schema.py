"""The calibration file's declared JSON format (:mod:`tactile_driver.core.calibration`), a
pydantic schema; imported when a calibration file is loaded."""

from typing import Annotated

import numpy as np

from tactile_common.core.schema import (
    MISSING,
    UNKNOWN,
    ConfigDict,
    Field,
    Issue,
    Schema,
    const,
    fields_with,
    model_validator,
    on_error,
)
from tactile_driver.core.calibration import FORMAT, MAX_SIDE, VERSION, calibration_problem

CalibrationFormat = const(FORMAT, f'format is {{input}}, expected {FORMAT!r}')
CalibrationVersion = const(VERSION, f'version {{input}} is not supported (expected {VERSION})')
# NaN passes the type: calibration_problem names it ('offset contains NaN or Inf')
Grid = Annotated[list[list[float]],
                 on_error('must hold numbers only (a list of rows of numbers)', deep=True)]
Count = Annotated[int, Field(ge=0), on_error('must be a non-negative integer, got {input}')]


class CalibrationDocument(Schema):
    """``{"format", "version", "n_side", "offset", "gain", "tare_frames"}``: ``offset`` (newtons)
    and ``gain`` are ``n_side`` rows of ``n_side`` numbers."""

    model_config = ConfigDict(allow_inf_nan=True)

    format: CalibrationFormat
    version: CalibrationVersion
    n_side: Annotated[int, Field(ge=1, le=MAX_SIDE),
                      on_error(f'must be an integer in 1..{MAX_SIDE}, got {{input}}')]
    offset: Grid
    gain: Grid
    tare_frames: Count

    @model_validator(mode='after')
    def _square(self):
        n = self.n_side
        for name in ('offset', 'gain'):
            rows = getattr(self, name)
            if len(rows) != n or any(len(row) != n for row in rows):
                raise ValueError(f'{name} must be a list of {n} rows of {n} numbers')
        problem = calibration_problem(*self.arrays())
        if problem:
            raise ValueError(problem)
        return self

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``(offset, gain)`` as (N, N) float32."""
        return np.asarray(self.offset, dtype=np.float32), np.asarray(self.gain, dtype=np.float32)


def describe(found: list[Issue]) -> str:
    """``format is ...``, ``missing fields [...], unknown fields [...]``, ``n_side must be ...``."""
    first = found[0]
    if first.kind == 'model_type' and not first.loc:
        return 'calibration must be a JSON object'
    if first.loc in (('format',), ('version',)) and first.whole:
        return first.problem
    missing, unknown = fields_with(found, MISSING), fields_with(found, UNKNOWN)
    if missing or unknown:
        return f'missing fields {sorted(missing)}, unknown fields {sorted(map(str, unknown))}'
    return first.problem if first.whole else f'{first.field} {first.problem}'
