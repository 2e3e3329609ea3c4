"""Matrix products whose bits do not depend on the BLAS: its threads, blocking or CPU kernel.

A BLAS sums the d products of a dot product in an order (and with FMA or not) that depends on the
thread count and on the kernel chosen for the CPU (Haswell, SkylakeX, Zen, ...), so ``A @ B`` may
differ in the last bits between machines, and a grid search or libsvm run fed with it may then
pick another C. Here every product the BLAS computes is exact, so its order cannot matter:

- ``split_rows`` writes each row of A as slices ``A = sum_i S_i * unit_i`` with S_i integers of
  at most ``bits`` bits and ``unit_i`` a power of two per row (error-free: Ozaki's scheme).
- Integers of ``bits_a`` and ``bits_b`` bits with ``bits_a + bits_b + ceil(log2 d) <= 53`` have
  every partial sum of their d products an integer below 2^53: exact in float64, whatever the
  order, blocking, thread count or FMA. So ``S_i @ T_j`` is the same on every BLAS.
- The slice products are scaled (by powers of two: exact) and added in one fixed order (numpy
  elementwise adds: the same on any CPU).

``ordered_matmul`` is A @ B to about float64 accuracy (slices whose product is below
2^-(3 bits) of the largest are dropped); ``exact_gram`` quantises each row to one slice, the grid
the classifier's features live on, and is then one exact GEMM: the Gram of the quantised rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ['Slices', 'cos_sin', 'exact_gram', 'ordered_matmul', 'quantise_rows', 'slice_bits',
           'split_rows']

# three slices of >= 20 bits cover a float64 mantissa (53 bits) of each row's largest entry
N_SLICES = 3


def slice_bits(d: int) -> int:
    """Bits per slice for an inner dimension d: 2 * bits + ceil(log2 d) <= 53 (so d products of
    two slices, and all their partial sums, are exact integers in float64)."""
    return (53 - math.ceil(math.log2(max(int(d), 2)))) // 2


@dataclass(frozen=True)
class Slices:
    """A (n, d) matrix as ``sum_i parts[i] * units[i][:, None]``.

    parts: tuple of (n, d) float64 arrays holding integers of at most ``bits`` bits (magnitude
    <= 2^bits); units: tuple of (n,) float64 powers of two (one per row and slice); bits: the bit
    budget the slices were cut for (``slice_bits`` of the inner dimension). Slices that are all
    zero are left out (a row on the grid of the first slice has one part).
    """
    parts: tuple
    units: tuple
    bits: int

    @property
    def shape(self) -> tuple:
        return self.parts[0].shape


def _row_exponents(A: np.ndarray) -> np.ndarray:
    """(n,) int: the smallest e with max_j |A[r, j]| <= 2^e (0 for a zero row)."""
    peak = np.max(np.abs(A), axis=1) if A.shape[1] else np.zeros(A.shape[0])
    mant, e = np.frexp(peak)
    # frexp gives peak = mant * 2^e with mant in [0.5, 1): a power of two needs one bit less
    return np.where(peak == 0, 0, np.where(mant == 0.5, e - 1, e)).astype(np.int64)


def split_rows(A, bits: int, n_slices: int = N_SLICES) -> Slices:
    """Error-free split of the rows of A (n, d) into up to ``n_slices`` integer slices.

    Slice i of row r has unit 2^(e_r - bits (i + 1)), e_r from the row's largest magnitude, so
    |S_0| <= 2^bits and |S_i| <= 2^(bits - 1) after it (each remainder is at most half a unit).
    What is left after the last slice (below 2^-(n_slices bits) of the row's peak) is dropped.
    """
    R = np.array(A, dtype=np.float64, copy=True, order='C')
    if R.ndim != 2:
        raise ValueError(f'split_rows needs a 2-D array, got shape {R.shape}')
    if not np.all(np.isfinite(R)):
        raise ValueError('split_rows: the matrix contains NaN or infinite values')
    e = _row_exponents(R)
    if R.size >= _KERNEL_MIN_SIZE:
        return _split_large(R, e, bits, n_slices)
    parts, units = [], []
    for i in range(n_slices):
        unit = np.ldexp(1.0, e - bits * (i + 1))
        S = R * np.ldexp(1.0, bits * (i + 1) - e)[:, None]     # R / unit: exact (powers of two)
        np.rint(S, out=S)
        if S.any():
            parts.append(S)
            units.append(unit)
            R -= S * unit[:, None]                 # exact: S * unit is R rounded to the unit
        if i + 1 < n_slices and not R.any():
            break
    if not parts:
        parts, units = [np.zeros_like(R)], [np.ones(R.shape[0])]
    return Slices(tuple(parts), tuple(units), bits)


# above this many entries one compiled pass per row beats numpy's six passes per slice; both
# compute the same bits (every step is exact: products by powers of two, rint, exact subtraction)
_KERNEL_MIN_SIZE = 1 << 16
_kernel = None


def _split_large(R: np.ndarray, e: np.ndarray, bits: int, n_slices: int) -> Slices:
    global _kernel
    if _kernel is None:
        import numba  # only here: the nodes' model loading never splits large matrices

        @numba.njit(cache=True, nogil=True)
        def kernel(R, inv, unit, parts, nonzero):
            for r in range(R.shape[0]):
                for i in range(parts.shape[0]):
                    for j in range(R.shape[1]):
                        s = np.rint(R[r, j] * inv[i, r])
                        parts[i, r, j] = s
                        if s != 0.0:
                            nonzero[i] = True
                        R[r, j] -= s * unit[i, r]
        _kernel = kernel
    shifts = bits * np.arange(1, n_slices + 1)[:, None]
    unit = np.ldexp(1.0, e[None, :] - shifts)
    inv = np.ldexp(1.0, shifts - e[None, :])
    parts = np.empty((n_slices,) + R.shape)
    nonzero = np.zeros(n_slices, dtype=np.bool_)
    _kernel(R, inv, unit, parts, nonzero)
    keep = [i for i in range(n_slices) if nonzero[i]]
    if not keep:
        return Slices((np.zeros_like(R),), (np.ones(R.shape[0]),), bits)
    return Slices(tuple(parts[i] for i in keep), tuple(unit[i] for i in keep), bits)


def quantise_rows(X) -> np.ndarray:
    """X (n, d) with each row rounded to its grid of 2^-slice_bits(d) of its largest magnitude
    (power-of-two steps): the features whose Gram ``exact_gram`` computes exactly. float64."""
    X = np.asarray(X, dtype=np.float64)
    s = split_rows(X, slice_bits(X.shape[1]), n_slices=1)
    return s.parts[0] * s.units[0][:, None]


def _as_slices(A, bits: int, n_slices: int = N_SLICES) -> Slices:
    if isinstance(A, Slices):
        if A.bits > bits:
            raise ValueError(f'slices of {A.bits} bits are too wide for this product '
                             f'({bits} bits per slice at most)')
        return A
    return split_rows(A, bits, n_slices)


def ordered_matmul(A, B, *, n_slices: int = N_SLICES) -> np.ndarray:
    """A (n, d) @ B (d, m) -> (n, m) float64, the same bits on every BLAS and CPU.

    A may be given as ``split_rows(A, slice_bits(d))`` and B as ``split_rows(B.T,
    slice_bits(d))`` (a ``Slices``) to reuse the split over many products. With the default three
    slices it is accurate to a few float64 ulps of ``sum_k |A[r, k]| |B[k, c]|`` (the same bound
    as a BLAS dot product), in up to 6 GEMMs; ``n_slices=2`` keeps about 2^-(2 bits) of it
    (~1e-12 for d = 4096) in 3 GEMMs, for products that only feed decisions or float32 outputs.
    """
    d = (A.shape[1] if isinstance(A, Slices) else np.shape(A)[1])
    bits = slice_bits(d)
    sa = _as_slices(A, bits, n_slices)
    sb = (_as_slices(B, bits, n_slices) if isinstance(B, Slices)
          else _as_slices(np.asarray(B).T, bits, n_slices))
    if sb.shape[1] != d:
        raise ValueError(f'inner dimensions differ: {d} and {sb.shape[1]}')
    out = np.zeros((sa.shape[0], sb.shape[0]))
    # smallest terms first (i + j descending), each level in a fixed (i, j) order
    levels = len(sa.parts) + len(sb.parts) - 2
    for level in range(min(levels, n_slices - 1), -1, -1):
        for i in range(len(sa.parts)):
            j = level - i
            if 0 <= j < len(sb.parts):
                exact = sa.parts[i] @ sb.parts[j].T          # integers < 2^53: exact on any BLAS
                out += exact * sa.units[i][:, None] * sb.units[j][None, :]
    return out


def exact_gram(X, Y=None) -> np.ndarray:
    """The Gram matrix of the quantised rows: ``quantise_rows(X) @ quantise_rows(Y).T``, exactly.

    X (n, d), Y (m, d) (default X) -> (n, m) float64. Each row is rounded to 2^-slice_bits(d) of
    its peak (e.g. 20 bits for d = 4096, 24 for d = 16): one GEMM of integers whose every partial
    sum is exact, so any BLAS order, thread count or FMA gives these bits, and the Gram of a subset
    of rows is the same submatrix (rows are quantised one by one).
    """
    X = np.asarray(X, dtype=np.float64)
    d = X.shape[1]
    bits = slice_bits(d)
    sx = split_rows(X, bits, n_slices=1)
    sy = sx if Y is None else split_rows(np.asarray(Y, dtype=np.float64), bits, n_slices=1)
    if sy.shape[1] != d:
        raise ValueError(f'feature counts differ: {d} and {sy.shape[1]}')
    K = sx.parts[0] @ sy.parts[0].T
    K *= sx.units[0][:, None]
    K *= sy.units[0][None, :]
    return K


def cos_sin(angles) -> tuple[np.ndarray, np.ndarray]:
    """(cos, sin) of float64 angles (any shape), element by element through the C library.

    numpy's float64 sin / cos may take a SIMD path chosen for the CPU (AVX2, AVX-512), whose last
    bit can differ from another CPU's; ``math.cos`` / ``math.sin`` are the same code everywhere.
    """
    a = np.asarray(angles, dtype=np.float64)
    flat = a.reshape(-1).tolist()
    return (np.array([math.cos(t) for t in flat]).reshape(a.shape),
            np.array([math.sin(t) for t in flat]).reshape(a.shape))
