"""FeatureSpec: how a model's input vector is made from a tactile observation.

Three kinds:

``'compressed'``  y = Phi x with x the 64 x 64 raw image flattened row-major (n = 4096) and Phi the
                  measurement matrix described by ``measurement`` (a tactile_cs MeasurementSpec);
                  dim = m. This is what the skin hardware would send.
``'raw'``         the raw (noisy) image of an N x N array, flattened row-major; dim = N * N.
``'block_average'`` the 64 x 64 raw image averaged over (64/N) x (64/N) blocks; dim = N * N
                  (an alternative to simulating a coarser array; not in the paper).

Features are float64, in newtons (compressed: newtons times the +-1/sqrt(B) Hadamard weights).
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from tactile_common.core.errors import parse_json
from tactile_common.core.images import block_average
from tactile_cs.core.spec import MeasurementSpec

KINDS = ('compressed', 'raw', 'block_average')
FORMAT = 'tactile_classify.feature_spec'
VERSION = 1
_FULL_SIDE = 64


@dataclass(frozen=True)
class FeatureSpec:
    """What a model expects as input.

    Attributes:
        kind: one of ``KINDS``.
        n_side: source image side: 64 for 'compressed' (and the block-averaged source); N for 'raw'
            and 'block_average' (the output side).
        measurement: the MeasurementSpec for 'compressed' (n must be 64 * 64), else None.
    """

    kind: str
    n_side: int
    measurement: MeasurementSpec | None = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f'unknown feature kind {self.kind!r}; expected one of {KINDS}')
        if isinstance(self.n_side, bool) or not isinstance(self.n_side, (int, np.integer)) \
                or not 1 <= self.n_side <= _FULL_SIDE:
            raise ValueError(f'n_side must be an integer in [1, {_FULL_SIDE}], got {self.n_side!r}')
        if self.kind == 'compressed':
            if not isinstance(self.measurement, MeasurementSpec):
                raise ValueError('compressed features need a MeasurementSpec')
            if self.n_side != _FULL_SIDE or self.measurement.n != _FULL_SIDE ** 2:
                raise ValueError(f'compressed features measure the {_FULL_SIDE}x{_FULL_SIDE} '
                                 f'image: need n_side={_FULL_SIDE} and measurement '
                                 f'n={_FULL_SIDE ** 2}, got n_side={self.n_side}, '
                                 f'n={self.measurement.n}')
        elif self.measurement is not None:
            raise ValueError(f'{self.kind} features take no measurement spec')
        if self.kind == 'block_average' and _FULL_SIDE % self.n_side:
            raise ValueError(f'block_average n_side must divide {_FULL_SIDE}, got {self.n_side}')

    @classmethod
    def compressed(cls, measurement: MeasurementSpec) -> 'FeatureSpec':
        return cls('compressed', _FULL_SIDE, measurement)

    @property
    def dim(self) -> int:
        """Length of the feature vector."""
        return self.measurement.m if self.kind == 'compressed' else self.n_side ** 2

    @property
    def name(self) -> str:
        """Short human-readable id, e.g. 'sbhe m=64 (sbhe-1a2b...)', 'raw 8x8'."""
        if self.kind == 'compressed':
            return (f'{self.measurement.kind} m={self.measurement.m} '
                    f'({self.measurement.fingerprint})')
        return f'{self.kind.replace("_", "-")} {self.n_side}x{self.n_side}'

    def to_dict(self) -> dict:
        return {'format': FORMAT, 'version': VERSION, 'kind': self.kind, 'n_side': int(self.n_side),
                'measurement': (json.loads(self.measurement.to_json())
                                if self.measurement is not None else None)}

    def to_json(self) -> str:
        return json.dumps(self.to_dict())

    @classmethod
    def from_dict(cls, obj) -> 'FeatureSpec':
        """Validate (schema: :class:`tactile_classify.core.features_schema.FeatureSpecDocument`)
        and build; the nested measurement spec is re-checked against its checksum."""
        from tactile_classify.core.features_schema import FeatureSpecDocument, describe
        from tactile_common.core.schema import validate

        spec = validate(FeatureSpecDocument, obj, describe).to_spec()
        if spec.measurement is not None:
            spec.measurement.build()
        return spec

    @classmethod
    def from_json(cls, text: str) -> 'FeatureSpec':
        return cls.from_dict(parse_json(text, 'feature spec'))

    def require_compatible(self, other: 'FeatureSpec | MeasurementSpec') -> None:
        """Raise ValueError unless ``other`` produces the inputs this spec expects.

        A MeasurementSpec is compared with this spec's measurement: same Phi (same checksum;
        the message names both fingerprints), then the same measurement chain
        (:func:`tactile_cs.core.chain.chain_mismatch`, naming both chains).
        """
        if isinstance(other, MeasurementSpec):
            if self.kind != 'compressed':
                raise ValueError(f'model expects {self.name} features, got measurements '
                                 f'{other.fingerprint}')
            if other.checksum != self.measurement.checksum:
                raise ValueError(f'measurement matrix mismatch: model was trained on '
                                 f'{self.measurement.fingerprint}, measurements come from '
                                 f'{other.fingerprint}')
            from tactile_cs.core.chain import chain_mismatch
            reason = chain_mismatch(self.measurement.chain, other.chain)
            if reason:
                raise ValueError(reason)
            return
        if not isinstance(other, FeatureSpec):
            raise ValueError('expected a FeatureSpec or MeasurementSpec, got '
                             f'{type(other).__name__}')
        if self.kind == 'compressed' and other.kind == 'compressed':
            self.require_compatible(other.measurement)
        elif (self.kind, self.n_side) != (other.kind, other.n_side):
            raise ValueError(f'feature mismatch: model expects {self.name}, got {other.name}')


def make_features(dataset, spec: FeatureSpec, operator=None) -> np.ndarray:
    """Feature matrix of a dataset.

    Args:
        dataset: TactileDataset-like (``raw`` dict N -> (K, N, N) float32 newtons).
        spec: the FeatureSpec.
        operator: optional prebuilt MeasurementOperator for ``spec.measurement`` (skips rebuilding
            and re-verifying it); must have the same checksum.
    Returns:
        (K, spec.dim) float64.
    """
    source = _FULL_SIDE if spec.kind != 'raw' else spec.n_side
    if source not in dataset.raw:
        raise ValueError(f'{spec.name} features need the {source}x{source} raw images; the dataset '
                         f'has resolutions {sorted(dataset.raw)}')
    images = dataset.raw[source]
    k = images.shape[0]
    if spec.kind == 'raw':
        return images.reshape(k, -1).astype(np.float64)
    if spec.kind == 'block_average':
        return block_average(images, spec.n_side).reshape(k, -1).astype(np.float64)
    if operator is None:
        operator = spec.measurement.build()
    elif operator.spec.checksum != spec.measurement.checksum:
        raise ValueError(f'operator {operator.spec.fingerprint} does not match the feature spec\'s '
                         f'{spec.measurement.fingerprint}')
    return np.asarray(operator.apply(images.reshape(k, -1)), dtype=np.float64)
