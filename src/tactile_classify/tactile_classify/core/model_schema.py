"""The model's ``<stem>.json`` declared format (:mod:`tactile_classify.core.model_io`), a pydantic
schema with the feature spec (and its measurement spec) nested; imported when a model is loaded.
The ``.npz`` half is plain arrays, checked member by member in ``model_io``."""

from typing import Annotated, Any

from tactile_classify.core import features_schema
from tactile_classify.core.features_schema import FeatureSpecDocument
from tactile_classify.core.model_io import FORMAT, FORMAT_VERSION, MAX_CLASSES
from tactile_common.core.schema import (
    MISSING,
    UNKNOWN,
    AfterValidator,
    Field,
    Issue,
    Problem,
    Schema,
    below,
    const,
    fields_with,
    on_error,
)

ModelFormat = const(FORMAT, f'not a DAGSVM model: format {{input}} != {FORMAT!r}')
ModelVersion = const(FORMAT_VERSION, f'unsupported format_version {{input}} (this build reads '
                                     f'{FORMAT_VERSION})')
PositiveNumber = Annotated[float, Field(gt=0),
                          on_error('must be a positive finite number, got {input}')]
Sha256 = Annotated[str, Field(pattern=r'^[0-9a-f]{64}$'),
                   on_error('must be a 64-character lowercase hex string, got {input}')]


def _max_iter(value: int) -> int:
    # -1 = no cap (libsvm); format version 1 files written by the in-house SMO carry a cap >= 1
    if value < 1 and value != -1:
        raise Problem(f'must be -1 or an integer >= 1, got {value}')
    return value


class CalibrationDocument(Schema):
    """Optional class-probability calibration (``calibration.calibrator_to_dict``):
    ``pairwise_coupling`` (A, B, n_fit per pair; min_prob; beta) or ``softmax`` (temperature,
    scale, aggregate). Sizes against the model's classes are checked when the model is built."""

    method: Annotated[str, Field(pattern=r'^(pairwise_coupling|softmax)$'),
                      on_error("must be 'pairwise_coupling' or 'softmax', got {input}")]
    A: list[float] | None = None
    B: list[float] | None = None
    n_fit: list[int] | None = None
    min_prob: PositiveNumber | None = None
    beta: PositiveNumber | None = None
    temperature: PositiveNumber | None = None
    scale: PositiveNumber | None = None
    aggregate: str | None = None

    def to_dict(self) -> dict:
        return {k: v for k, v in self.model_dump().items() if v is not None}


class ModelDocument(Schema):
    """The model metadata: class names (indexed by class index), hyper-parameters, the feature
    spec, the sha256 of the ``.npz``, a free-form training summary and, optionally, the
    calibration of class probabilities (files without it load as before)."""

    format: ModelFormat
    format_version: ModelVersion
    class_names: Annotated[list[str], Field(min_length=2, max_length=MAX_CLASSES)]
    C: PositiveNumber
    standardize: bool
    tol: PositiveNumber
    max_iter: Annotated[int, AfterValidator(_max_iter)]
    feature_spec: FeatureSpecDocument
    npz_sha256: Sha256
    training: dict[str, Any]
    calibration: CalibrationDocument | None = None


def describe(found: list[Issue]) -> str:
    """``missing field(s) [...]``, ``C must be a positive finite number, got -1``,
    ``bad feature spec: ...``."""
    first = found[0]
    if first.kind == 'model_type' and not first.loc:
        return 'top level must be a JSON object'
    if first.loc in (('format',), ('format_version',)) and first.whole:
        return first.problem
    missing, unknown = fields_with(found, MISSING), fields_with(found, UNKNOWN)
    if missing:
        return f'missing field(s) {missing}'
    if unknown:
        return f'unknown field(s) {sorted(map(str, unknown))}'
    if first.loc[:1] == ('feature_spec',):
        return f"bad feature spec: {features_schema.describe(below(found, ('feature_spec',)))}"
    return first.problem if first.whole else f'{first.field} {first.problem}'
