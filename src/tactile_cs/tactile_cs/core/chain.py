"""The measurement chain of a compressed-sensing skin: from taxel forces to the numbers it reports.

:meth:`MeasurementOperator.apply <tactile_cs.core.sbhe.MeasurementOperator.apply>` computes
``y = Phi x`` exactly, in floating point, on the whole image at one instant. A skin that sums
taxel signals in analog hardware (the paper's proposal; the Single-Pixel Tactile Skin of
Slepyan et al. 2025 is one) measures differently. :class:`MeasurementChain` models it, frame by
frame, in this order (units: N = newtons of taxel force, the unit of the dataset's images):

1. **Taxel noise** ``e_j ~ N(0, sigma_x**2)`` N per taxel and frame, added before the sum, so
   every measurement that uses taxel j carries it ("noise folding").
2. **Gain mismatch** ``g_j = 1 + gain_sigma * z_j``, ``z_j ~ N(0, 1)``: one draw per skin (the
   gains belong to the device, not to a frame). The taxel emits ``g_j (x_j + e_j)``.
3. **Analog sum** ``s_i = sum_j w_ij g_j (x_j + e_j)`` N, with the hardware weights
   ``W = sqrt(B) * Phi``. The software Phi has orthonormal rows, ``+-1/sqrt(B)`` for SBHE; the
   hardware adds and subtracts, it does not scale: ``W`` is ``+-1`` for ``'sbhe'``,
   ``'sbhe_stratified'`` and ``'bernoulli'`` (whose spec records ``B = n``), and N(0, 1) analog
   weights for ``'gaussian'``. So ``s = sqrt(B) * Phi (g * (x + e))``: a contact of k loaded
   taxels gives a sum of order ``k f``, and the full scale must cover the largest sum expected.
4. **Measurement noise** ``s_i + sigma_y * u_i``, ``u_i ~ N(0, 1)`` per measurement and frame:
   amplifier and ADC input noise, after the sum (not folded). ``sigma_y`` is in N of the sum.
5. **ADC** with ``bits`` b and full scale F (N): the input range is ``[-F, F]``, the step
   ``lsb = 2 F / 2**b``, and the code ``c_i = floor(s_i / lsb)`` clipped to
   ``[-2**(b-1), 2**(b-1) - 1]`` (a mid-rise quantiser: b = 1 is the sign of the sum, the
   1-bit compressed sensing regime). A measurement with ``|s_i| > F`` saturates: its code is
   the end code and it is flagged in :attr:`ChainOutput.clipped`. Every other measurement is
   within half an LSB of ``s_i``. Without ``bits`` (an ideal analog read-out) a finite
   ``full_scale`` only clips ``s_i`` to ``[-F, F]``, flagged the same way.
6. **Reported value** in the software's y units (those of ``Phi x``):
   ``y_i = (c_i + 1/2) * scale`` with ``scale = lsb / sqrt(B)`` (:attr:`ChainOutput.scale`); the
   skin sends the codes ``c_i`` (:attr:`ChainOutput.counts`), b bits each. Without an ADC,
   ``y_i = s_i / sqrt(B)``.

The **ideal chain** (``ChainSpec()``: no noise, unit gains, no ADC, infinite range) returns
``operator.apply(x)`` itself, bit for bit, float32 for float32 input: the chain never multiplies by
``sqrt(B)`` and back unless an ADC or a range needs the hardware units.

**Timing.** ``channels`` C digitise ``rate_hz`` R measurements per second each. Measurement i is
taken on channel ``i % C`` at ``t_i = (i // C) / R`` s after the frame starts, and a frame of m
measurements lasts ``ceil(m / C) / R`` s (``m / (C R)`` when C divides m). SBHE rows can be taken
in any fixed order, so the first k measurements of a frame are a smaller SBHE (a prefix).

**Random draws** (``SeedSequence`` children of ``seed``; another implementation using NumPy's
PCG64 Generator reproduces them; ``rng(key) = numpy.random.default_rng(SeedSequence(seed,
spawn_key=key))``):

- gains: ``rng((0,)).standard_normal(n)``, once per chain;
- taxel noise of frame f: ``rng((1, f)).standard_normal(n)`` (only when ``sigma_x > 0``);
- measurement noise of frame f: ``rng((2, f)).standard_normal(m)`` (only when ``sigma_y > 0``).

Frame f is ``first_frame + k`` for row k of a batch, so a frame's noise does not depend on how the
frames are batched, and the first k of m measurement noises are those of a k-measurement chain.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import numbers
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tactile_common.core.errors import InvalidFileError, parse_json

if TYPE_CHECKING:   # sbhe (numba) is imported when a chain measures, not to read or compare one
    from tactile_cs.core.sbhe import MeasurementOperator

__all__ = ['CHAIN_FIELDS', 'ChainOutput', 'ChainSpec', 'MeasurementChain', 'chain_differences',
           'chain_mismatch', 'load_chain', 'parse_chain', 'worst_case_full_scale']

FORMAT = 'tactile_cs.chain_spec'
VERSION = 1
MAX_BITS = 24
MAX_SEED = 2 ** 64 - 1
MAX_CHANNELS = 4096
#: the fields of a chain, in their canonical order (the JSON form adds "format" and "version")
CHAIN_FIELDS = ('bits', 'full_scale', 'sigma_x', 'sigma_y', 'gain_sigma', 'seed', 'channels',
                'rate_hz')
_FIELD_HELP = {
    'bits': 'ADC bits, 1..24, or none (no ADC)',
    'full_scale': 'ADC range +-full_scale, newtons of the analog sum (> 0), or none (infinite)',
    'sigma_x': 'taxel noise before the sum, newtons per taxel (>= 0)',
    'sigma_y': 'measurement noise after the sum, newtons of the sum (>= 0)',
    'gain_sigma': 'relative taxel gain mismatch, 0..1',
    'seed': 'seed of the gains and noise, 0..2**64-1',
    'channels': 'parallel measurement channels, 1..4096',
    'rate_hz': 'measurements per second per channel (> 0), or none (timing not modelled)',
}
# A chain file is a few hundred bytes; refuse to read anything much larger into memory.
_MAX_FILE_BYTES = 1 << 16


def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _as_float(name: str, v, *, low: float, low_open: bool = False, high: float | None = None,
              optional: bool = False, inf_is_none: bool = False):
    if v is None and optional:
        return None
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real):
        raise ValueError(f'chain field {name!r} must be a number, got {v!r} ({type(v).__name__})')
    f = float(v)
    if inf_is_none and f == math.inf:
        return None
    bad = not math.isfinite(f) or f < low or (low_open and f == low) or \
        (high is not None and f > high)
    if bad:
        raise ValueError(f'chain field {name!r} = {v!r} is out of range: {_FIELD_HELP[name]}')
    return f


def _as_int(name: str, v, low: int, high: int, optional: bool = False):
    if v is None and optional:
        return None
    if not _is_int(v):
        raise ValueError(f'chain field {name!r} must be an integer, got {v!r} '
                         f'({type(v).__name__})')
    i = int(v)
    if not low <= i <= high:
        raise ValueError(f'chain field {name!r} = {i} is out of range: {_FIELD_HELP[name]}')
    return i


@dataclasses.dataclass(frozen=True)
class ChainSpec:
    """What a skin's measurement chain does to ``Phi x``: the portable, frozen description.

    Attributes
    ----------
    bits : int or None
        ADC resolution, 1..24 bits per measurement; None: no ADC (analog values).
    full_scale : float or None
        ADC input range ``[-full_scale, full_scale]``, N of the analog sum (see the module
        docstring; :func:`worst_case_full_scale` gives the range no press can exceed). None:
        infinite (only allowed without ``bits``).
    sigma_x : float
        Taxel noise standard deviation before the sum, N per taxel and frame.
    sigma_y : float
        Measurement noise standard deviation after the sum, N of the sum, per measurement.
    gain_sigma : float
        Relative standard deviation of the per-taxel gains, 0..1.
    seed : int
        Seed of the gains and the noise (``numpy.random.SeedSequence(seed)`` children).
    channels : int
        Measurement channels digitising in parallel, 1..4096.
    rate_hz : float or None
        Measurements per second per channel; None: timing not modelled.

    The defaults are the ideal chain: :meth:`MeasurementChain.measure` then returns
    ``Phi x`` exactly.
    """

    bits: int | None = None
    full_scale: float | None = None
    sigma_x: float = 0.0
    sigma_y: float = 0.0
    gain_sigma: float = 0.0
    seed: int = 0
    channels: int = 1
    rate_hz: float | None = None

    def __post_init__(self):
        put = object.__setattr__   # frozen: normalise the values once, here
        put(self, 'bits', _as_int('bits', self.bits, 1, MAX_BITS, optional=True))
        put(self, 'full_scale', _as_float('full_scale', self.full_scale, low=0.0, low_open=True,
                                          optional=True, inf_is_none=True))
        put(self, 'sigma_x', _as_float('sigma_x', self.sigma_x, low=0.0))
        put(self, 'sigma_y', _as_float('sigma_y', self.sigma_y, low=0.0))
        put(self, 'gain_sigma', _as_float('gain_sigma', self.gain_sigma, low=0.0, high=1.0))
        put(self, 'seed', _as_int('seed', self.seed, 0, MAX_SEED))
        put(self, 'channels', _as_int('channels', self.channels, 1, MAX_CHANNELS))
        put(self, 'rate_hz', _as_float('rate_hz', self.rate_hz, low=0.0, low_open=True,
                                       optional=True))
        if self.bits is not None and self.full_scale is None:
            raise ValueError('chain: bits needs a full_scale (the ADC range +-full_scale in '
                             'newtons of the analog sum; an SBHE row of 32 taxels of at most '
                             '0.02 N sums to at most 0.64 N)')

    # -- what it does ------------------------------------------------------------------------
    @property
    def is_ideal(self) -> bool:
        """True if the chain leaves ``Phi x`` unchanged (no noise, unit gains, no ADC, no range);
        ``channels`` and ``rate_hz`` only time the measurements."""
        return (self.bits is None and self.full_scale is None and self.sigma_x == 0.0
                and self.sigma_y == 0.0 and self.gain_sigma == 0.0)

    def frame_time(self, m: int) -> float:
        """Seconds to take one frame of ``m`` measurements, ``ceil(m / channels) / rate_hz``.

        Raises
        ------
        ValueError
            ``rate_hz`` is None, or m < 1.
        """
        if self.rate_hz is None:
            raise ValueError('chain: rate_hz is not set, so frames have no duration')
        m = _as_int_m(m)
        return -(-m // self.channels) / self.rate_hz

    def measurement_times(self, m: int) -> np.ndarray:
        """(m,) float64 seconds from the frame's start at which each measurement is taken:
        ``(i // channels) / rate_hz`` (measurement i on channel ``i % channels``)."""
        if self.rate_hz is None:
            raise ValueError('chain: rate_hz is not set, so measurements have no times')
        m = _as_int_m(m)
        return (np.arange(m) // self.channels) / self.rate_hz

    def bits_per_frame(self, m: int) -> int | None:
        """Payload bits of one frame, ``m * bits`` (None without an ADC)."""
        return None if self.bits is None else _as_int_m(m) * self.bits

    def describe(self) -> str:
        """Short human-readable summary, e.g. ``'8 bit +-0.64 N, sigma_y 0.001 N'``, or
        ``'ideal'``."""
        parts = []
        if self.bits is not None:
            parts.append(f'{self.bits} bit +-{self.full_scale:g} N')
        elif self.full_scale is not None:
            parts.append(f'analog +-{self.full_scale:g} N')
        for name in ('sigma_x', 'sigma_y'):
            if getattr(self, name):
                parts.append(f'{name} {getattr(self, name):g} N')
        if self.gain_sigma:
            parts.append(f'gain_sigma {self.gain_sigma:g}')
        if not parts:
            parts.append('ideal')
        if self.channels != 1 or self.rate_hz is not None:
            rate = '' if self.rate_hz is None else f' at {self.rate_hz:g} /s'
            parts.append(f'{self.channels} channel{"s" if self.channels > 1 else ""}{rate}')
        return ', '.join(parts)

    # -- portable form -----------------------------------------------------------------------
    def to_dict(self) -> dict:
        """``{"format": ..., "version": 1, <CHAIN_FIELDS in order>}``: JSON-ready."""
        return {'format': FORMAT, 'version': VERSION,
                **{name: getattr(self, name) for name in CHAIN_FIELDS}}

    def to_json(self) -> str:
        """The canonical JSON text: keys in the order of :meth:`to_dict`, no whitespace, floats
        as Python's shortest round-trip repr (``0.001``, ``1000000.0``), ints as ints, None as
        null. Equal specs give equal text."""
        return json.dumps(self.to_dict(), separators=(',', ':'), allow_nan=False)

    @property
    def fingerprint(self) -> str:
        """``'chain-' + first 16 hex of SHA-256(to_json())``, e.g. ``'chain-3f0c...'``."""
        return 'chain-' + hashlib.sha256(self.to_json().encode('ascii')).hexdigest()[:16]

    def replace(self, **changes) -> 'ChainSpec':
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_dict(cls, obj) -> 'ChainSpec':
        """Build from a mapping of fields. ``format``/``version`` may be present (the JSON form)
        and must then be right; missing fields take the ideal defaults.

        Raises
        ------
        ValueError
            Not a mapping, unknown field (the message lists the fields), wrong type or range.
        """
        if not isinstance(obj, dict):
            raise ValueError(f'chain must be a mapping of fields, got {type(obj).__name__}')
        obj = dict(obj)
        fmt, version = obj.pop('format', FORMAT), obj.pop('version', VERSION)
        if fmt != FORMAT:
            raise ValueError(f'not a chain spec: format {fmt!r} != {FORMAT!r}')
        if not _is_int(version) or version != VERSION:
            raise ValueError(f'unsupported chain spec version {version!r}; this build reads '
                             f'version {VERSION}')
        unknown = sorted(str(k) for k in obj if k not in CHAIN_FIELDS)
        if unknown:
            raise ValueError(f'unknown chain field(s) {unknown}; the fields are: '
                             + '; '.join(f'{k} ({v})' for k, v in _FIELD_HELP.items()))
        return cls(**obj)

    @classmethod
    def from_json(cls, text: str) -> 'ChainSpec':
        """Parse the JSON form (or a bare JSON object of fields); see :meth:`from_dict`."""
        return cls.from_dict(parse_json(text, 'chain spec'))


def _as_int_m(m) -> int:
    if not _is_int(m) or m < 1:
        raise ValueError(f'm must be an integer >= 1, got {m!r}')
    return int(m)


def _parse_value(key: str, text: str):
    t = text.strip()
    if t.lower() in ('none', 'null', ''):
        return None
    if t.lower() in ('inf', '+inf', 'infinity') and key == 'full_scale':
        return math.inf
    if key in ('bits', 'seed', 'channels'):
        try:
            return int(t, 10)
        except ValueError:
            raise ValueError(f'chain field {key!r} must be an integer, got {t!r}') from None
    try:
        return float(t)
    except ValueError:
        raise ValueError(f'chain field {key!r} must be a number, got {t!r}') from None


def parse_chain(text: str) -> ChainSpec:
    """A chain from a command-line value: ``'bits=8,full_scale=0.64,sigma_y=0.001'`` (fields of
    :class:`ChainSpec`, comma separated; ``none`` for None; ``ideal`` or ``''`` for the ideal
    chain), or the path of a JSON / YAML chain file (:func:`load_chain`).

    Raises
    ------
    ValueError
        Naming the bad item or field (and the valid fields).
    InvalidFileError
        A chain file that cannot be read or is invalid.
    """
    if not isinstance(text, str):
        raise ValueError(f'chain must be a string, got {type(text).__name__}')
    t = text.strip()
    if t.lower() in ('', 'ideal'):
        return ChainSpec()
    if t.endswith(('.json', '.yaml', '.yml')) or os.path.isfile(t):
        return load_chain(t)
    if '=' not in t:
        raise ValueError(f'chain {t!r} is neither key=value fields (e.g. '
                         "'bits=8,full_scale=0.64,sigma_y=0.001') nor a chain file (.json, .yaml)")
    fields = {}
    for item in t.split(','):
        key, sep, value = item.partition('=')
        key = key.strip()
        if not sep or not key:
            raise ValueError(f'chain item {item.strip()!r} is not key=value (e.g. '
                             "'bits=8,full_scale=0.64,sigma_y=0.001')")
        if key in fields:
            raise ValueError(f'chain field {key!r} given twice')
        if key not in CHAIN_FIELDS:
            raise ValueError(f'unknown chain field {key!r}; the fields are: '
                             + '; '.join(f'{k} ({v})' for k, v in _FIELD_HELP.items()))
        fields[key] = _parse_value(key, value)
    return ChainSpec.from_dict(fields)


def load_chain(path: str | os.PathLike) -> ChainSpec:
    """Read a chain file: a JSON or YAML mapping of :class:`ChainSpec` fields (the canonical JSON
    form of :meth:`ChainSpec.to_json` included).

    Raises
    ------
    InvalidFileError
        Naming the file and the problem (missing, too large, not UTF-8, not JSON / YAML, bad
        field).
    """
    try:
        with open(path, 'rb') as f:
            data = f.read(_MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise InvalidFileError(path, f'cannot read chain file ({exc.strerror})') from None
    if len(data) > _MAX_FILE_BYTES:
        raise InvalidFileError(path, f'chain file larger than {_MAX_FILE_BYTES} bytes')
    try:
        text = data.decode('utf-8')
    except UnicodeDecodeError:
        raise InvalidFileError(path, 'chain file is not UTF-8 text') from None
    try:
        if Path(path).suffix.lower() in ('.yaml', '.yml'):
            import yaml
            try:
                obj = yaml.safe_load(text)
            except yaml.YAMLError as exc:
                raise ValueError(f'not valid YAML ({exc})') from None
        else:
            obj = parse_json(text, 'chain spec')
        return ChainSpec.from_dict(obj)
    except ValueError as exc:
        raise InvalidFileError(path, str(exc)) from None


#: the fields that change the measured values (channels and rate only time them)
VALUE_FIELDS = ('bits', 'full_scale', 'sigma_x', 'sigma_y', 'gain_sigma')


def chain_differences(expected: ChainSpec | None, got: ChainSpec | None) -> list[str]:
    """How ``got`` measures differently from ``expected`` (None = the ideal chain), e.g.
    ``['bits 8 vs none', 'sigma_y 0.001 vs 0']``, expected's value first; empty when the two give
    measurements of the same distribution.

    Compared: :data:`VALUE_FIELDS`, and ``seed`` when either chain has gain mismatch (the seed
    then draws the skin's gains, a property of the device; otherwise it only picks the noise
    draws). ``channels`` and ``rate_hz`` time the measurements and do not change them.
    """
    a, b = expected or ChainSpec(), got or ChainSpec()

    def text(v):
        return 'none' if v is None else f'{v:g}'
    names = VALUE_FIELDS + (('seed',) if a.gain_sigma > 0 or b.gain_sigma > 0 else ())
    return [f'{name} {text(getattr(a, name))} vs {text(getattr(b, name))}'
            for name in names if getattr(a, name) != getattr(b, name)]


def chain_mismatch(expected: ChainSpec | None, got: ChainSpec | None, *,
                   expected_is: str = 'the model was trained for',
                   got_is: str = 'the measurements come through') -> str | None:
    """Why measurements through ``got`` must not be fed to what expects ``expected``, naming
    both chains (:meth:`ChainSpec.describe` and fingerprint) and their differences; None when
    :func:`chain_differences` finds none. None stands for the ideal chain."""
    diffs = chain_differences(expected, got)
    if not diffs:
        return None
    a, b = expected or ChainSpec(), got or ChainSpec()
    return (f'measurement chain mismatch: {expected_is} the chain {a.describe()!r} '
            f'({a.fingerprint}), {got_is} {b.describe()!r} ({b.fingerprint}) '
            f'({", ".join(diffs)})')


def _rng(seed: int, key: tuple) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))


def hardware_weights_scale(operator: MeasurementOperator) -> float:
    """``sqrt(B)``: the hardware weights are ``sqrt(B) * Phi`` (``+-1`` for SBHE)."""
    return math.sqrt(operator.spec.block_size)


def worst_case_full_scale(operator: MeasurementOperator, taxel_range=(0.0, 0.02)) -> float:
    """The smallest ADC full scale (N of the analog sum) that no noiseless press within
    ``taxel_range`` can exceed on any kept row: ``max_i max(sum_j max(w_ij, 0) * hi - sum_j
    min(w_ij, 0) * lo, ...)``, i.e. the largest ``|sum_j w_ij x_j|`` over ``x`` in the box.

    For SBHE with B = 32 and the paper's range [0, 0.02] N: 0.64 N if a DC (all-ones) row is
    kept, else 0.32 N.

    Parameters
    ----------
    operator : MeasurementOperator
    taxel_range : (lo, hi)
        Taxel force range, N (the paper's [0, 0.02]).
    """
    lo, hi = (float(v) for v in taxel_range)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ValueError(f'taxel_range must be finite (lo, hi) with lo <= hi, got {taxel_range!r}')
    w = operator.to_dense() * hardware_weights_scale(operator)
    pos, neg = np.clip(w, 0, None), np.clip(w, None, 0)
    top = pos.sum(1) * hi + neg.sum(1) * lo          # the largest sum of each row
    bottom = pos.sum(1) * lo + neg.sum(1) * hi       # the smallest
    return float(max(np.abs(top).max(), np.abs(bottom).max()))


@dataclasses.dataclass(frozen=True)
class ChainOutput:
    """What one call of :meth:`MeasurementChain.measure` returns.

    Attributes
    ----------
    y : ndarray, shape (m,) or (k, m)
        The measurements in the software's y units (those of ``Phi x``): what a classifier
        trained on ``Phi x`` takes. With an ADC, ``(counts + 0.5) * scale``.
    counts : ndarray of int32 or None
        ADC codes, same shape as ``y``, in ``[-2**(bits-1), 2**(bits-1) - 1]`` (what the skin
        sends, ``bits`` each); None without an ADC.
    clipped : ndarray of bool
        Same shape as ``y``: the analog sum exceeded the full scale (saturated measurement).
    scale : float or None
        Software y units per ADC count, ``lsb / sqrt(B)``; None without an ADC.
    """

    y: np.ndarray
    counts: np.ndarray | None
    clipped: np.ndarray
    scale: float | None


class MeasurementChain:
    """A :class:`ChainSpec` bound to one measurement operator (the gains are drawn here).

    Parameters
    ----------
    spec : ChainSpec
    operator : MeasurementOperator

    Attributes
    ----------
    gains : ndarray (n,) float64 or None
        Per-taxel gains (None when ``gain_sigma == 0``: unit gains).
    weight_scale : float
        ``sqrt(B)``: the analog sum is ``weight_scale * Phi x`` (hardware units, N).
    lsb : float or None
        ADC step, N of the analog sum, ``2 * full_scale / 2**bits``.
    scale : float or None
        Software y units per ADC count, ``lsb / weight_scale``.
    """

    def __init__(self, spec: ChainSpec, operator: MeasurementOperator):
        if not isinstance(spec, ChainSpec):
            raise ValueError(f'expected a ChainSpec, got {type(spec).__name__}')
        self.spec = spec
        self.operator = operator
        self.weight_scale = hardware_weights_scale(operator)
        self.gains = None
        if spec.gain_sigma > 0:
            self.gains = 1.0 + spec.gain_sigma * _rng(spec.seed, (0,)).standard_normal(operator.n)
        self.lsb = None if spec.bits is None else 2.0 * spec.full_scale / 2 ** spec.bits
        self.scale = None if self.lsb is None else self.lsb / self.weight_scale

    def __repr__(self) -> str:
        return (f'MeasurementChain({self.spec.describe()!r}, {self.spec.fingerprint}, '
                f'{self.operator.spec.fingerprint})')

    def measure(self, x, *, first_frame: int = 0) -> ChainOutput:
        """Measure frame(s) through the chain.

        Parameters
        ----------
        x : array_like, shape (n,) or (k, n)
            Taxel forces, N (``image.reshape(-1)``, row-major), as the taxels produce them.
        first_frame : int
            Index of the first frame (row k is frame ``first_frame + k``): selects the noise
            draws (module docstring), so frames measured one at a time and in a batch agree.

        Returns
        -------
        ChainOutput
            ``y`` is ``operator.apply(x)`` itself for the ideal chain (float32 for float32
            input); any other chain computes in float64 and returns float64.
        """
        s = self.spec
        if not _is_int(first_frame) or first_frame < 0:
            raise ValueError(f'first_frame must be an integer >= 0, got {first_frame!r}')
        from tactile_cs.core.sbhe import as_signal_batch
        x2, single = as_signal_batch(x, self.operator.n, 'x')
        k = x2.shape[0]
        frames = range(int(first_frame), int(first_frame) + k)
        if s.sigma_x > 0 or self.gains is not None:
            xt = x2.astype(np.float64)                  # a copy: x is never modified
            if s.sigma_x > 0:
                for row, f in enumerate(frames):
                    xt[row] += s.sigma_x * _rng(s.seed, (1, f)).standard_normal(xt.shape[1])
            if self.gains is not None:
                xt *= self.gains
            y = self.operator._forward(xt)
        else:
            y = self.operator._forward(x2)
        counts, clipped = None, np.zeros(y.shape, dtype=bool)
        if not s.is_ideal:
            y = y.astype(np.float64, copy=False)
        if s.sigma_y > 0:
            sy = s.sigma_y / self.weight_scale          # sigma_y in software y units
            for row, f in enumerate(frames):
                y[row] += sy * _rng(s.seed, (2, f)).standard_normal(y.shape[1])
        if s.full_scale is not None:
            fs = s.full_scale / self.weight_scale       # the full scale in software y units
            clipped = np.abs(y) > fs
            if s.bits is None:
                y = np.clip(y, -fs, fs)
            else:
                half = 2 ** (s.bits - 1)
                counts = np.clip(np.floor(y / self.scale), -half, half - 1).astype(np.int32)
                y = (counts + 0.5) * self.scale
        if single:
            return ChainOutput(y[0], None if counts is None else counts[0], clipped[0],
                               self.scale)
        return ChainOutput(y, counts, clipped, self.scale)
