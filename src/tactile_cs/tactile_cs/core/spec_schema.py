"""The measurement spec's declared JSON format (:mod:`tactile_cs.core.spec`), a pydantic schema.

Imported by :meth:`MeasurementSpec.from_json` when a spec is parsed, not before (see
:mod:`tactile_common.core.schema`). The recipe rules and the checksum pattern are
:class:`~tactile_cs.core.spec.MeasurementSpec`'s own checks, run here as the model validator so
a nested spec (feature specs, model files) is refused with the same words.
"""


from tactile_common.core.schema import (
    MISSING,
    UNKNOWN,
    Issue,
    Schema,
    const,
    fields_with,
    model_validator,
)
from tactile_cs.core.spec import FORMAT, MeasurementSpec

SpecFormat = const(FORMAT, f'not a measurement spec: format {{input}} != {FORMAT!r}')


class MeasurementSpecDocument(Schema):
    """``{"format", "version", "kind", "n", "m", "block_size", "seed", "checksum"[, "chain"]}``;
    ``chain`` (a :class:`~tactile_cs.core.chain.ChainSpec` object) is optional: absent = ideal."""

    format: SpecFormat
    version: int
    kind: str
    n: int
    m: int
    block_size: int
    seed: int
    checksum: str
    chain: dict | None = None

    @model_validator(mode='after')
    def _recipe(self):
        self.to_spec()   # ValueError naming the field: range, kind, version, checksum pattern
        return self

    def to_spec(self) -> MeasurementSpec:
        """The spec; its matrix is not rebuilt (:meth:`MeasurementSpec.build` checks that)."""
        chain = None
        if self.chain is not None:
            from tactile_cs.core.chain import ChainSpec
            try:
                chain = ChainSpec.from_dict(self.chain)
            except ValueError as exc:
                raise ValueError(f'measurement spec chain: {exc}') from None
        return MeasurementSpec(kind=self.kind, n=self.n, m=self.m, block_size=self.block_size,
                               seed=self.seed, version=self.version, checksum=self.checksum,
                               chain=chain)


def describe(found: list[Issue]) -> str:
    """``measurement spec lacks field(s) ['seed']``, ``n must be an integer, got '4096'``, ..."""
    first = found[0]
    if first.kind == 'model_type' and not first.loc:
        return f'measurement spec must be a JSON object, got {type(first.input).__name__}'
    if first.loc == ('format',) and first.whole:     # another kind of file: say so first
        return first.problem
    missing, unknown = fields_with(found, MISSING), fields_with(found, UNKNOWN)
    if missing:
        return f'measurement spec lacks field(s) {missing}'
    if unknown:
        return f'measurement spec has unknown field(s) {sorted(map(str, unknown))}'
    return first.problem if first.whole else f'{first.field} {first.problem}'
