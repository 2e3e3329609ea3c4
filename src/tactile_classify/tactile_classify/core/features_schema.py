"""The feature spec's declared JSON format (:mod:`tactile_classify.core.features`), a pydantic
schema with the measurement spec nested; imported when a feature spec is parsed."""


from tactile_classify.core.features import FORMAT, VERSION, FeatureSpec
from tactile_common.core.schema import (
    MISSING,
    UNKNOWN,
    Issue,
    Schema,
    below,
    const,
    fields_with,
    model_validator,
)
from tactile_cs.core import spec_schema
from tactile_cs.core.spec_schema import MeasurementSpecDocument

FeatureFormat = const(FORMAT, f'not a version-{VERSION} feature spec: format {{input}}')
FeatureVersion = const(VERSION, f'not a version-{VERSION} feature spec: version {{input}}')


class FeatureSpecDocument(Schema):
    """``{"format", "version", "kind", "n_side", "measurement"}``; ``measurement`` is null
    unless ``kind`` is ``'compressed'``."""

    format: FeatureFormat
    version: FeatureVersion
    kind: str
    n_side: int
    measurement: MeasurementSpecDocument | None

    @model_validator(mode='after')
    def _kind(self):
        self.to_spec()   # ValueError naming the rule: kind, n_side, measurement for 'compressed'
        return self

    def to_spec(self) -> FeatureSpec:
        """The feature spec (a measurement's matrix is not rebuilt: ``FeatureSpec.from_dict``)."""
        meas = None if self.measurement is None else self.measurement.to_spec()
        return FeatureSpec(kind=self.kind, n_side=self.n_side, measurement=meas)


def describe(found: list[Issue]) -> str:
    """``feature spec: missing field(s) [...], unknown field(s) [...]``,
    ``measurement: n must be ...``."""
    first = found[0]
    if first.kind == 'model_type' and not first.loc:
        return f'feature spec must be a JSON object, got {type(first.input).__name__}'
    if first.loc in (('format',), ('version',)) and first.whole:
        return first.problem
    missing, unknown = fields_with(found, MISSING), fields_with(found, UNKNOWN)
    if missing or unknown:
        unknown = sorted(map(str, unknown))
        return f'feature spec: missing field(s) {missing}, unknown field(s) {unknown}'
    if first.loc[:1] == ('measurement',):
        return f"measurement: {spec_schema.describe(below(found, ('measurement',)))}"
    return first.problem if first.whole else f'feature spec: {first.field} {first.problem}'
