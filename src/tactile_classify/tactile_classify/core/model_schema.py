"""The model's ``<stem>.json`` declared format (:mod:`tactile_classify.core.model_io`), a pydantic
schema with the feature spec (and its measurement spec) nested; imported when a model is loaded.
The ``.npz`` half is plain arrays, checked member by member in ``model_io``."""

from typing import Annotated, Any

from tactile_classify.core import features_schema
from tactile_classify.core.features_schema import FeatureSpecDocument
from tactile_classify.core.model_io import (
    DEPTH_BINNED_FORMAT,
    DEPTH_BINNED_VERSION,
    FORMAT,
    FORMAT_VERSION,
    MAX_BINS,
    MAX_CLASSES,
)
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
    model_validator,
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
    return _describe_top(found) or (first.problem if first.whole
                                    else f'{first.field} {first.problem}')


def _describe_top(found: list[Issue]) -> str | None:
    """What both model documents say of their top level (shape, format, missing and unknown
    fields, the feature spec); None when the problem lies elsewhere."""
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
    return None


# ---------------------------------------------------------------- depth-binned models
BinnedFormat = const(DEPTH_BINNED_FORMAT, f'not a depth-binned model: format {{input}} != '
                                          f'{DEPTH_BINNED_FORMAT!r}')
BinnedVersion = const(DEPTH_BINNED_VERSION, f'unsupported format_version {{input}} (this build '
                                            f'reads {DEPTH_BINNED_VERSION})')


def _class_indices(value: list[int]) -> list[int]:
    if len(value) < 2 or len(value) > MAX_CLASSES:
        raise Problem(f'must hold 2..{MAX_CLASSES} class indices, got {len(value)}')
    if value[0] < 0 or any(b <= a for a, b in zip(value[:-1], value[1:], strict=True)):
        raise Problem(f'must be strictly increasing non-negative class indices, got {value}')
    return value


def _edges(value: list[float]) -> list[float]:
    if len(value) < 2 or len(value) > MAX_BINS + 1:
        raise Problem(f'must hold 2..{MAX_BINS + 1} depths, got {len(value)}')
    if any(b <= a for a, b in zip(value[:-1], value[1:], strict=True)):
        raise Problem(f'must be strictly increasing depths (m), got {value}')
    return value


ClassIndices = Annotated[list[int], AfterValidator(_class_indices)]
Probability = Annotated[float, Field(gt=0, lt=1), on_error('must lie in (0, 1), got {input}')]


class DepthBinDocument(Schema):
    """One depth bin: its DAGSVM's classes (a subset of the model's), C, and the calibration
    of its pair scores (as a DAGSVM model's ``calibration``)."""

    classes: ClassIndices
    C: PositiveNumber
    calibration: CalibrationDocument


class DepthBinnedModelDocument(Schema):
    """A :class:`~tactile_classify.core.partial.DepthBinnedClassifier`: bin b holds depths in
    ``(edges_m[b], edges_m[b + 1]]``; its arrays are ``bin<b>_*`` in the ``.npz``."""

    format: BinnedFormat
    format_version: BinnedVersion
    class_names: Annotated[list[str], Field(min_length=2, max_length=MAX_CLASSES)]
    classes: ClassIndices
    edges_m: Annotated[list[float], AfterValidator(_edges)]
    absent_proba: Probability
    bins: Annotated[list[DepthBinDocument], Field(min_length=1, max_length=MAX_BINS)]
    feature_spec: FeatureSpecDocument
    npz_sha256: Sha256
    training: dict[str, Any]

    @model_validator(mode='after')
    def _one_bin_per_interval(self):
        if len(self.bins) != len(self.edges_m) - 1:
            raise ValueError(f'bins has {len(self.bins)} entries but edges_m has '
                             f'{len(self.edges_m)} edges ({len(self.edges_m) - 1} bins)')
        return self


def describe_binned(found: list[Issue]) -> str:
    """As :func:`describe`, entries named by their place: ``bins[3].C must be ...``."""
    first = found[0]
    top = _describe_top(found)
    if top is not None:
        return top
    for at in sorted({i.loc[:2] for i in found if i.loc[:1] == ('bins',) and len(i.loc) > 2}):
        inner = below(found, at)
        missing, unknown = fields_with(inner, MISSING), fields_with(inner, UNKNOWN)
        name = f'bins[{at[1]}]'
        if missing:
            return f'{name}: missing field(s) {missing}'
        if unknown:
            return f'{name}: unknown field(s) {sorted(map(str, unknown))}'
    return first.problem if first.whole else f'{first.field} {first.problem}'
