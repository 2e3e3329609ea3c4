"""The ``/dataset/info`` message's declared JSON format (:mod:`tactile_sim.io.dataset_bag`), a
pydantic schema; imported when a dataset bag is read. Shapes against the declared count and the
content checksums are checked by the reader, against the messages."""

from typing import Annotated, Any

from tactile_common.core.schema import MISSING, Field, Issue, Schema, const, fields_with
from tactile_sim.io.dataset_bag import FORMAT, FORMAT_VERSION, INFO_TOPIC

InfoFormat = const(FORMAT, f'format is not {FORMAT!r}')
InfoVersion = const(FORMAT_VERSION, f'format_version {{input}} is not supported (this reader '
                                    f'handles {FORMAT_VERSION} only; older bags carry no content '
                                    'checksums: regenerate them)')


class DatasetInfo(Schema):
    """Class names, resolutions, K, the observation stamps, exact poses (K rows of dx mm, dy mm,
    rotation deg) and perturbation indices, the dataset's meta, and ``sha256``: content name ->
    hex digest."""

    format: InfoFormat
    format_version: InfoVersion
    class_names: list[str]
    resolutions: list[Annotated[int, Field(ge=1)]]
    n_observations: Annotated[int, Field(ge=0)]
    stamp_base_ns: int
    stamp_step_ns: Annotated[int, Field(ge=1)]
    poses: list[list[float]]
    perturbation: list[int]
    meta: dict[str, Any]
    sha256: dict[str, str]


def describe(found: list[Issue]) -> str:
    """``/dataset/info: missing key 'poses'``, ``/dataset/info: sha256: must be a mapping, ...``."""
    first = found[0]
    if first.kind == 'model_type' and not first.loc:
        return f'{INFO_TOPIC}: must be a JSON object, got {type(first.input).__name__}'
    if first.loc in (('format',), ('format_version',)) and first.whole:
        return f'{INFO_TOPIC}: {first.problem}'
    missing = fields_with(found, MISSING)
    if missing:
        return f'{INFO_TOPIC}: missing key {missing[0]!r}'
    return f'{INFO_TOPIC}: ' + (first.problem if first.whole else f'{first.field}: {first.problem}')
