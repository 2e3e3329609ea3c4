"""MeasurementSpec: the portable, checksummed description of a measurement matrix.

A spec travels with every measurement stream and every trained model so that a consumer can
refuse measurements taken with a different Phi. The JSON text is::

    {"format": "tactile_cs.measurement_spec", "version": 1, "kind": "sbhe", "n": 4096,
     "m": 64, "block_size": 32, "seed": 0, "checksum": "<64 lowercase hex>"}

``checksum`` is the SHA-256 of the bytes defined by :func:`checksum_bytes_header` followed by the
matrix data (see :func:`compute_checksum`), so it pins the matrix itself, not just its recipe: a
spec whose seed no longer builds the recorded matrix (edited file, changed RNG) is refused.

An optional last key ``"chain"`` names the skin's measurement chain
(:class:`tactile_cs.core.chain.ChainSpec`, its ``to_dict()`` object): the ADC, noise and gains
the measurements went through. It is omitted for the ideal chain ``y = Phi x``, so a spec without
it (every spec written before the chain existed) is the ideal chain, and its text and checksum
are unchanged. The chain is not part of the checksum or the fingerprint, which pin Phi: a
consumer checks the two apart (:func:`tactile_cs.core.chain.chain_mismatch`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re

import numpy as np

from tactile_common.core.errors import InvalidFileError, parse_json

FORMAT = 'tactile_cs.measurement_spec'
VERSION = 1
KINDS = ('sbhe', 'sbhe_stratified', 'gaussian', 'bernoulli')
# Upper bounds checked before anything is allocated: n taxels (a 1024 x 1024 skin), and m * n
# entries for the kinds stored densely (128 MiB of float64).
MAX_N = 2 ** 20
MAX_DENSE_ENTRIES = 2 ** 24
MAX_SEED = 2 ** 64 - 1
_HEX64 = re.compile(r'[0-9a-f]{64}')


def _as_int(name: str, value) -> int:
    """Return ``value`` as a Python int; bools, floats and strings are refused."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f'{name} must be an integer, got {value!r} ({type(value).__name__})')
    return int(value)


def validate_parameters(kind, n, m, block_size, seed) -> tuple[str, int, int, int, int]:
    """Check a measurement recipe and return it as ``(kind, n, m, block_size, seed)`` ints.

    Rules: ``kind`` in :data:`KINDS`; ``1 <= n <= MAX_N``; ``1 <= m <= n``;
    ``0 <= seed <= 2**64 - 1``. For ``'sbhe'``/``'sbhe_stratified'`` the block size is a power
    of two with ``block_size <= n`` and ``n % block_size == 0``. For ``'gaussian'``/``'bernoulli'``
    every row mixes all taxels, so ``block_size`` must equal ``n`` and ``m * n`` must not exceed
    :data:`MAX_DENSE_ENTRIES`.

    Raises
    ------
    ValueError
        Naming the offending field and value.
    """
    if not isinstance(kind, str) or kind not in KINDS:
        raise ValueError(f'unknown measurement kind {kind!r}; expected one of {KINDS}')
    n = _as_int('n', n)
    m = _as_int('m', m)
    block_size = _as_int('block_size', block_size)
    seed = _as_int('seed', seed)
    if not 1 <= n <= MAX_N:
        raise ValueError(f'n must be in [1, {MAX_N}], got {n}')
    if not 1 <= m <= n:
        raise ValueError(f'm must be in [1, n={n}], got {m}')
    if not 0 <= seed <= MAX_SEED:
        raise ValueError(f'seed must be in [0, 2**64 - 1], got {seed}')
    if kind.startswith('sbhe'):
        if block_size < 1 or block_size & (block_size - 1):
            raise ValueError(f'block_size must be a power of two, got {block_size}')
        if block_size > n or n % block_size:
            raise ValueError(f'n={n} is not divisible by block_size={block_size}')
    else:
        if block_size != n:
            raise ValueError(f'block_size must equal n={n} for kind {kind!r} (every row mixes '
                             f'all taxels), got {block_size}')
        if m * n > MAX_DENSE_ENTRIES:
            raise ValueError(f'm * n = {m * n} exceeds {MAX_DENSE_ENTRIES} entries for the dense '
                             f'kind {kind!r}')
    return kind, n, m, block_size, seed


def checksum_bytes_header(kind: str, n: int, m: int, block_size: int) -> bytes:
    """The ASCII header hashed before the matrix data, e.g.
    ``b'tactile_cs.measurement_spec v1 kind=sbhe n=4096 m=64 block_size=32\\n'``."""
    return f'{FORMAT} v{VERSION} kind={kind} n={n} m={m} block_size={block_size}\n'.encode('ascii')


def compute_checksum(kind: str, n: int, m: int, block_size: int, *arrays: np.ndarray) -> str:
    """SHA-256 hex digest of the header followed by each array's little-endian bytes.

    The arrays are, for ``'sbhe'``/``'sbhe_stratified'``: the permutation (n,) then the kept row
    indices (m,), both as little-endian int64 (``'<i8'``); for ``'gaussian'``/``'bernoulli'``:
    the (m, n) matrix as little-endian float64 (``'<f8'``), row-major.
    """
    h = hashlib.sha256(checksum_bytes_header(kind, n, m, block_size))
    for a in arrays:
        dtype = '<i8' if np.issubdtype(a.dtype, np.integer) else '<f8'
        h.update(np.ascontiguousarray(a, dtype=dtype).tobytes())
    return h.hexdigest()


@dataclasses.dataclass(frozen=True)
class MeasurementSpec:
    """What a consumer needs to rebuild, and to recognise, one measurement matrix Phi (m, n).

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    n, m : int
        Signal length (taxels) and number of measurements.
    block_size : int
        Taxels per measurement group: B for the SBHE kinds, n for the dense kinds.
    seed : int
        Seed of the draw (``numpy.random.SeedSequence(seed)``).
    version : int
        Format version; only :data:`VERSION` is understood.
    checksum : str
        SHA-256 hex of the matrix data, see :func:`compute_checksum`.
    chain : ChainSpec or None
        The measurement chain the measurements go through; None is the ideal chain (an ideal
        chain without timing, whatever its seed, is stored as None).
    """

    kind: str
    n: int
    m: int
    block_size: int
    seed: int
    version: int
    checksum: str
    chain: object = None

    def __post_init__(self):
        validate_parameters(self.kind, self.n, self.m, self.block_size, self.seed)
        if _as_int('version', self.version) != VERSION:
            raise ValueError(f'unsupported measurement spec version {self.version!r}; '
                             f'this build reads version {VERSION}')
        if not isinstance(self.checksum, str) or not _HEX64.fullmatch(self.checksum):
            raise ValueError(f'checksum must be 64 lowercase hex characters, got {self.checksum!r}')
        if self.chain is not None:
            from tactile_cs.core.chain import ChainSpec  # chain imports sbhe, which imports this
            if not isinstance(self.chain, ChainSpec):
                raise ValueError(f'chain must be a ChainSpec, got {type(self.chain).__name__}')
            c = self.chain
            if c.is_ideal and c.channels == 1 and c.rate_hz is None:
                # one spelling of the ideal chain (its seed draws nothing)
                object.__setattr__(self, 'chain', None)

    @property
    def chain_spec(self):
        """The measurement chain as a ChainSpec (``ChainSpec()``, the ideal one, when None)."""
        from tactile_cs.core.chain import ChainSpec
        return ChainSpec() if self.chain is None else self.chain

    def with_chain(self, chain) -> 'MeasurementSpec':
        """This spec naming ``chain`` (a ChainSpec, or None for the ideal chain)."""
        return dataclasses.replace(self, chain=chain)

    @property
    def fingerprint(self) -> str:
        """Short measurement-space id, ``kind + '-' + first 16 hex of checksum``, e.g.
        ``'sbhe-1a2b3c4d5e6f7a8b'`` (used as the ``frame_id`` of measurement messages)."""
        return f'{self.kind}-{self.checksum[:16]}'

    def to_json(self) -> str:
        """The spec as one JSON object (keys in a fixed order, see the module docstring;
        ``chain`` only when it is not the ideal chain)."""
        obj = {'format': FORMAT, 'version': self.version, 'kind': self.kind, 'n': self.n,
               'm': self.m, 'block_size': self.block_size, 'seed': self.seed,
               'checksum': self.checksum}
        if self.chain is not None:
            obj['chain'] = self.chain.to_dict()
        return json.dumps(obj)

    @classmethod
    def from_json(cls, text: str) -> 'MeasurementSpec':
        """Parse and fully validate a spec, including that its seed rebuilds its checksum.

        The JSON is checked against its schema
        (:class:`tactile_cs.core.spec_schema.MeasurementSpecDocument`).

        Raises
        ------
        ValueError
            Invalid JSON, missing or unknown keys, wrong types, out-of-range values, unknown
            format/version, or ``checksum mismatch: spec does not describe the matrix its seed
            builds``.
        """
        from tactile_common.core.schema import validate
        from tactile_cs.core.spec_schema import MeasurementSpecDocument, describe

        obj = parse_json(text, 'measurement spec')
        spec = validate(MeasurementSpecDocument, obj, describe).to_spec()
        spec.build()
        return spec

    def build(self):
        """Rebuild the :class:`~tactile_cs.core.sbhe.MeasurementOperator` and verify its checksum.

        Raises
        ------
        ValueError
            ``checksum mismatch: spec does not describe the matrix its seed builds``.
        """
        from tactile_cs.core.sbhe import make_operator  # sbhe imports this module

        op = make_operator(self.kind, n=self.n, m=self.m, block_size=self.block_size,
                           seed=self.seed)
        if op.spec.checksum != self.checksum:
            raise ValueError('checksum mismatch: spec does not describe the matrix its seed '
                             f'builds (recorded {self.checksum[:16]}..., rebuilt '
                             f'{op.spec.checksum[:16]}...)')
        return op


def save_spec(spec: MeasurementSpec, path: str | os.PathLike) -> None:
    """Write ``spec.to_json()`` (plus a newline) to ``path`` (UTF-8)."""
    with open(path, 'w', encoding='utf-8') as f:
        f.write(spec.to_json() + '\n')


# A valid spec is ~200 bytes; refuse to read anything much larger into memory.
_MAX_SPEC_BYTES = 1 << 16


def load_spec(path: str | os.PathLike) -> MeasurementSpec:
    """Read and fully validate a spec file written by :func:`save_spec`.

    Raises
    ------
    InvalidFileError
        Naming the file and the problem (missing, too large, not UTF-8, truncated JSON, bad field,
        checksum mismatch).
    """
    try:
        with open(path, 'rb') as f:
            data = f.read(_MAX_SPEC_BYTES + 1)
    except OSError as exc:
        raise InvalidFileError(path, f'cannot read measurement spec ({exc.strerror})') from None
    if len(data) > _MAX_SPEC_BYTES:
        raise InvalidFileError(path, f'measurement spec larger than {_MAX_SPEC_BYTES} bytes')
    try:
        return MeasurementSpec.from_json(data.decode('utf-8'))
    except UnicodeDecodeError:
        raise InvalidFileError(path, 'measurement spec is not UTF-8 text') from None
    except ValueError as exc:
        raise InvalidFileError(path, str(exc)) from None
