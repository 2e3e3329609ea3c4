"""Measurement operators Phi (m, n) as skin hardware applies them: SBHE and alternatives.

SBHE (Gan, Do & Tran 2008, as in the authors' SRM toolbox ``blk_f1d.m``) is
``Phi = Q_m W P_n``:

1. ``P_n`` permutes the taxels: ``z = x[perm]`` (``z[j] = x[perm[j]]``);
2. ``W`` splits ``z`` into ``n / B`` consecutive blocks of ``B`` and multiplies each block by the
   orthonormal Sylvester Hadamard ``H_B / sqrt(B)`` (``scipy.linalg.hadamard`` ordering, row 0 is
   the all-ones "DC" row, no special treatment);
3. ``Q_m`` keeps outputs ``rows[0], ..., rows[m-1]`` of the length-n result, in that order.

So measurement ``i`` with ``b, r = divmod(rows[i], B)`` is
``sum_c H_B[r, c] / sqrt(B) * x[perm[b * B + c]]``: a +-1/sqrt(B) combination of the 32 taxels of
one group. Rows are orthonormal (``Phi @ Phi.T == I_m``).

Draw order (``rng = numpy.random.default_rng(numpy.random.SeedSequence(seed))``; another
implementation using NumPy's PCG64 Generator reproduces Phi from these calls):

``'sbhe'``
    ``perm = rng.permutation(n)``; then ``rows = rng.permutation(n)[:m]`` (uniform over all n
    rows without replacement: the first m entries of a second random permutation, as the
    authors' ``fast_cs2d.m`` does).
``'sbhe_stratified'`` (a deviation from SBHE, not in the paper)
    ``perm = rng.permutation(n)``; with ``nb = n // B`` and ``q, r = divmod(m, nb)``,
    ``extra = rng.permutation(nb)[:r]`` are the blocks that get ``q + 1`` rows, the others get
    ``q``; then for every block ``b = 0, 1, ...`` with ``k_b > 0`` rows, in ascending order,
    ``b * B + rng.permutation(B)[:k_b]`` are appended to ``rows``. For ``m <= n / B`` the rows
    therefore lie in m distinct blocks and touch exactly ``B * m`` taxels (uniform SBHE touches
    at most that many, usually fewer).
``'gaussian'`` (not in the paper)
    ``Phi = rng.standard_normal((m, n)) / sqrt(n)``: i.i.d. N(0, 1/n), so rows have unit norm in
    expectation (measurement noise comparable to SBHE) but are not orthonormal.
``'bernoulli'`` (not in the paper)
    ``Phi = (2 * rng.integers(0, 2, size=(m, n), dtype=np.int8) - 1) / sqrt(n)``: entries
    +-1/sqrt(n), rows of exactly unit norm, not orthogonal.

The SBHE kinds never store a dense matrix. :meth:`MeasurementOperator.apply` computes only the
kept rows (gather each row's B taxels, dot with its Hadamard row: O(m B)) for m <= 256, and
otherwise runs an in-place fast Walsh-Hadamard transform over the touched blocks (O(n log B));
the adjoint always uses the FWHT. The dense kinds store Phi (they model no wiring
simplification).
"""

from __future__ import annotations

import functools

import numpy as np

from tactile_cs.core.spec import (
    KINDS,
    VERSION,
    MeasurementSpec,
    compute_checksum,
    validate_parameters,
)

__all__ = ['KINDS', 'MeasurementOperator', 'as_signal_batch', 'make_operator']

# apply() computes only the kept rows (m * B multiply-adds) up to this m; above it, fast
# Walsh-Hadamard transforms of the touched blocks (<= n log2 B adds) are cheaper
# (benchmarks/bench_sbhe.py: rows faster for m <= 256, FWHT faster at m = 1024).
_ROWS_PATH_MAX_M = 256


def sylvester_hadamard(b: int) -> np.ndarray:
    """The (b, b) Sylvester Hadamard matrix of +-1 (float64; b a power of two), in
    ``scipy.linalg.hadamard``'s order: ``H_2k = [[H_k, H_k], [H_k, -H_k]]``, row 0 all ones."""
    h = np.ones((1, 1))
    while h.shape[0] < b:
        h = np.block([[h, h], [h, -h]])
    return h


@functools.cache
def _kernels():
    # numba costs a node ~0.25 s to import: loaded when a matrix-free operator first applies
    # (cached: the compressor calls this per frame, an import statement each time is not free)
    from tactile_cs.core import sbhe_kernels
    return sbhe_kernels


class MeasurementOperator:
    """A measurement matrix Phi (m, n) with fast forward and adjoint application.

    Build it with :func:`make_operator` or :meth:`MeasurementSpec.build`, not directly.

    Attributes
    ----------
    n, m : int
        Signal length (taxels) and number of measurements.
    spec : MeasurementSpec
        Kind, sizes, seed and checksum of this Phi.
    lipschitz : float
        Largest eigenvalue of ``Phi.T @ Phi`` (exactly 1.0 for the SBHE kinds).
    """

    def __init__(self, spec: MeasurementSpec, *, perm=None, rows=None, dense=None):
        self.spec = spec
        self.n = spec.n
        self.m = spec.m
        self._dense = dense
        if dense is None:
            b = spec.block_size
            self._perm = perm
            self._rows = rows
            self._hadamard = {np.dtype(np.float64): sylvester_hadamard(b) / np.sqrt(b)}
            self._hadamard[np.dtype(np.float32)] = self._hadamard[np.dtype(np.float64)].astype(
                np.float32)
            block_of_row, row_in_block = np.divmod(rows, b)
            hit, local_block = np.unique(block_of_row, return_inverse=True)
            # Taxels of the touched blocks (n_hit, B) and each kept row's index into them, so
            # blocks no row uses are never read.
            self._hit_taxels = perm.reshape(-1, b)[hit]
            self._rows_local = local_block * b + row_in_block
            self._row_in_block = row_in_block
            self._scale = 1.0 / np.sqrt(b)
            if self.m <= _ROWS_PATH_MAX_M:
                # Each kept row's 32 taxels and its +-1/sqrt(B) Hadamard row, (m, B) each.
                self._row_taxels = perm.reshape(-1, b)[block_of_row]
                self._row_signs = {dt: np.ascontiguousarray(h[row_in_block])
                                   for dt, h in self._hadamard.items()}

    # -- public, validating ------------------------------------------------------------------
    def apply(self, x) -> np.ndarray:
        """Measure: ``y = Phi @ x``.

        Parameters
        ----------
        x : array_like, shape (n,) or (k, n)
            Real signal(s), e.g. ``image.reshape(-1)`` (row-major), newtons.

        Returns
        -------
        y : ndarray, shape (m,) or (k, m)
            float32 if ``x`` is float32, else float64.
        """
        x2, single = as_signal_batch(x, self.n, 'x')
        y = self._forward(x2)
        return y[0] if single else y

    def adjoint(self, y) -> np.ndarray:
        """Back-project: ``x = Phi.T @ y``.

        Parameters
        ----------
        y : array_like, shape (m,) or (k, m)

        Returns
        -------
        x : ndarray, shape (n,) or (k, n)
            float32 if ``y`` is float32, else float64.
        """
        y2, single = as_signal_batch(y, self.m, 'y')
        x = self._backward(y2)
        return x[0] if single else x

    def to_dense(self) -> np.ndarray:
        """Phi as an (m, n) float64 array, for checks only (the SBHE kinds never need it)."""
        if self._dense is not None:
            return self._dense.copy()
        b = self.spec.block_size
        out = np.zeros((self.m, self.n))
        out[np.arange(self.m)[:, None], self._perm.reshape(-1, b)[self._rows // b]] = \
            self._hadamard[np.dtype(np.float64)][self._row_in_block]
        return out

    def taxels_used(self) -> np.ndarray:
        """Sorted int64 indices of the columns of Phi that hold a nonzero (taxels that enter any
        measurement). For SBHE at most ``B * min(m, n / B)``."""
        if self._dense is not None:
            return np.flatnonzero(np.any(self._dense != 0, axis=0)).astype(np.int64)
        return np.sort(self._hit_taxels.reshape(-1))

    @functools.cached_property
    def lipschitz(self) -> float:
        if self._dense is None:
            return 1.0
        a = self._dense
        if self.m <= 1024:              # small Gram matrix: exact
            return float(np.linalg.eigvalsh(a @ a.T)[-1])
        import scipy.sparse.linalg

        gram = scipy.sparse.linalg.LinearOperator((self.n, self.n), dtype=np.float64,
                                                  matvec=lambda v: a.T @ (a @ v))
        # A fixed start vector keeps the estimate (and so recovery) deterministic.
        return float(scipy.sparse.linalg.eigsh(gram, k=1, v0=np.ones(self.n),
                                               return_eigenvectors=False)[0])

    def _normal_residual(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``Phi.T @ (Phi @ x - y)`` per frame for (k, n) x and (k, m) y, float64: the gradient
        of ``1/2 ||Phi x - y||^2``. For SBHE one fused pass over the touched blocks with fast
        Walsh-Hadamard transforms (n log2 B adds instead of two B x B block products)."""
        if self._dense is not None:
            return (x @ self._dense.T - y) @ self._dense
        out = np.zeros(x.shape)
        _kernels().sbhe_normal_residual(x, y, self._hit_taxels, self._rows_local, self._scale, out)
        return out

    def __repr__(self) -> str:
        return f'MeasurementOperator({self.spec.fingerprint}, m={self.m}, n={self.n})'

    # -- internal, no validation: 2-D C-contiguous float32/float64 input -------------------
    def _dense_slices(self, n_slices: int):
        # Phi's rows split once per precision for ordered_matmul (the product's right operand)
        cache = self.__dict__.setdefault('_dense_split', {})
        if n_slices not in cache:
            from tactile_common.core.exact import slice_bits, split_rows
            cache[n_slices] = split_rows(self._dense, slice_bits(self.n), n_slices)
        return cache[n_slices]

    def _forward(self, x: np.ndarray) -> np.ndarray:
        if self._dense is not None:
            # the same measurements on any BLAS and CPU (a BLAS product's last bits vary with its
            # kernel and threads), so features trained on one machine are those of another
            from tactile_common.core.exact import ordered_matmul
            # float32 input: two slices (~1e-12 relative) are far below its precision
            n_slices = 2 if x.dtype == np.float32 else 3
            y = ordered_matmul(x.astype(np.float64, copy=False), self._dense_slices(n_slices),
                               n_slices=n_slices)
            return y.astype(x.dtype, copy=False)
        out = np.empty((x.shape[0], self.m), dtype=x.dtype)
        if self.m <= _ROWS_PATH_MAX_M:
            _kernels().sbhe_rows(x, self._row_taxels, self._row_signs[x.dtype], out)
            return out
        _kernels().sbhe_forward(x, self._hit_taxels, self._rows_local, x.dtype.type(self._scale),
                      np.empty(self._hit_taxels.size, dtype=x.dtype), out)
        return out

    def _backward(self, y: np.ndarray) -> np.ndarray:
        if self._dense is not None:
            return y @ self._dense.astype(y.dtype, copy=False)
        out = np.zeros((y.shape[0], self.n), dtype=y.dtype)
        _kernels().sbhe_adjoint(y, self._hit_taxels, self._rows_local, y.dtype.type(self._scale),
                      np.empty(self._hit_taxels.size, dtype=y.dtype), out)
        return out


def as_signal_batch(a, length: int, name: str) -> tuple[np.ndarray, bool]:
    """Validate signal(s) of the given length; return a C-contiguous (k, length) array and
    whether the input was a single (length,) vector.

    float32 input stays float32; every other real dtype becomes float64.

    Raises
    ------
    ValueError
        Non-real dtype, wrong shape, or NaN / Inf entries.
    """
    a = np.asarray(a)
    if a.dtype.kind not in 'fiub':
        raise ValueError(f'{name} must be real numbers, got dtype {a.dtype}')
    if a.ndim not in (1, 2) or a.shape[-1] != length:
        raise ValueError(f'{name} must have shape ({length},) or (k, {length}), got {a.shape}')
    if a.dtype != np.float32:
        a = a.astype(np.float64, copy=False)
    if not np.isfinite(a).all():
        raise ValueError(f'{name} contains NaN or Inf ({np.count_nonzero(~np.isfinite(a))} '
                         'entries)')
    single = a.ndim == 1
    return np.ascontiguousarray(a.reshape(1, -1) if single else a), single


def _draw(kind: str, n: int, m: int, block_size: int, seed: int):
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    if kind == 'gaussian':
        return rng.standard_normal((m, n)) / np.sqrt(n)
    if kind == 'bernoulli':
        return (2.0 * rng.integers(0, 2, size=(m, n), dtype=np.int8) - 1.0) / np.sqrt(n)
    perm = rng.permutation(n).astype(np.int64)
    if kind == 'sbhe':
        return perm, rng.permutation(n)[:m].astype(np.int64)
    nb = n // block_size
    q, r = divmod(m, nb)
    counts = np.full(nb, q, dtype=np.int64)
    counts[rng.permutation(nb)[:r]] += 1
    rows = [b * block_size + rng.permutation(block_size)[:k] for b, k in enumerate(counts) if k]
    return perm, np.concatenate(rows).astype(np.int64)


def make_operator(kind: str = 'sbhe', n: int = 4096, m: int = 64, block_size: int = 32,
                  seed: int = 0) -> MeasurementOperator:
    """Draw a measurement operator (see the module docstring for each kind and the draw order).

    Parameters
    ----------
    kind : {'sbhe', 'sbhe_stratified', 'gaussian', 'bernoulli'}
    n : int
        Taxels (4096 for the 64 x 64 pad).
    m : int
        Measurements, ``1 <= m <= n`` (the paper uses 1024, 256, 64, 16, 4, 1).
    block_size : int
        SBHE group size B (power of two dividing n). Ignored by the dense kinds, whose spec
        records ``block_size = n`` (every row mixes all taxels).
    seed : int
        ``0 <= seed < 2**64``. Same seed -> identical Phi (and checksum).

    Raises
    ------
    ValueError
        Unknown kind, non-integer or out-of-range n / m / block_size / seed.
    """
    if kind in ('gaussian', 'bernoulli') and isinstance(n, (int, np.integer)) \
            and not isinstance(n, bool):
        block_size = n
    kind, n, m, block_size, seed = validate_parameters(kind, n, m, block_size, seed)
    drawn = _draw(kind, n, m, block_size, seed)
    if kind.startswith('sbhe'):
        perm, rows = drawn
        spec = MeasurementSpec(kind, n, m, block_size, seed, VERSION,
                               compute_checksum(kind, n, m, block_size, perm, rows))
        return MeasurementOperator(spec, perm=perm, rows=rows)
    spec = MeasurementSpec(kind, n, m, block_size, seed, VERSION,
                           compute_checksum(kind, n, m, block_size, drawn))
    return MeasurementOperator(spec, dense=drawn)
