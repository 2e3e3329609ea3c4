"""Fast orthogonal multi-level 2-D wavelet transform (periodization), batched over frames.

PyWavelets costs ~0.2 ms per ``wavedec2`` call on a 64 x 64 frame, which dominates an iterative
solver. With ``mode='periodization'`` and an orthogonal wavelet each single-level 1-D transform
of length s is an orthogonal s x s matrix ``A_s = [lowpass rows; highpass rows]``, built here once
by transforming identity columns with ``pywt.dwt``. One 2-D level is ``A_r @ LL @ A_c.T`` on the
current approximation block. ``A_s`` and its transpose are banded (filter-length nonzeros per row,
4 for db2, wrapped), so a numba kernel applies them from their (column index, weight) lists:
filter-length instead of s multiply-adds per output. The sub-bands land exactly where
``pywt.coeffs_to_array(pywt.wavedec2(x, wavelet, mode='periodization', level=L))`` puts them:
``[[cA, cV ('ad')], [cH ('da'), cD]]``, nested in the top-left corner per level.
"""

from __future__ import annotations

import numba
import numpy as np
import pywt

__all__ = ['Wavelet2D']


class Wavelet2D:
    """Orthogonal L-level 2-D DWT of (rows, cols) images, equal to PyWavelets' packed output.

    Parameters
    ----------
    shape : (int, int)
        Image shape, e.g. (64, 64). Both sides must be divisible by ``2 ** level``.
    wavelet : str
        An orthogonal PyWavelets wavelet ('db2', 'haar', 'sym4', ...).
    level : int or None
        Decomposition levels; None -> ``pywt.dwt_max_level(min(shape), wavelet)`` (4 for db2 on
        64 x 64: a 4 x 4 approximation band).

    Attributes
    ----------
    approx_shape : (int, int)
        Shape of the coarsest approximation band (top-left corner of the coefficient array).
    """

    def __init__(self, shape=(64, 64), wavelet: str = 'db2', level: int | None = None):
        try:
            w = pywt.Wavelet(wavelet)
        except (ValueError, TypeError):
            raise ValueError(f'unknown wavelet {wavelet!r}') from None
        if not w.orthogonal:
            raise ValueError(f'wavelet {wavelet!r} is not orthogonal')
        if len(shape) != 2 or any(isinstance(s, bool) or not isinstance(s, (int, np.integer))
                                  or s < 2 for s in shape):
            raise ValueError(f'shape must be two integers >= 2, got {shape!r}')
        self.shape = (int(shape[0]), int(shape[1]))
        self.wavelet = wavelet
        if level is None:
            level = pywt.dwt_max_level(min(self.shape), w.dec_len)
        if isinstance(level, bool) or not isinstance(level, (int, np.integer)) or level < 1:
            raise ValueError(f'level must be a positive integer, got {level!r}')
        if any(s % (2 ** level) for s in self.shape):
            raise ValueError(f'shape {self.shape} is not divisible by 2**level = {2 ** level}')
        self.level = int(level)
        self.approx_shape = (self.shape[0] >> self.level, self.shape[1] >> self.level)
        # Banded (index, weight) lists of A_rows and A_cols per level, stacked in the order the
        # levels run: finest first for forward, coarsest first (transposes) for inverse.
        cache = {}
        fwd, inv = [], []
        for j in range(self.level):
            r, q = self.shape[0] >> j, self.shape[1] >> j
            for s in (r, q):
                if s not in cache:
                    ca, cd = pywt.dwt(np.eye(s), w, mode='periodization', axis=0)
                    a = np.vstack([ca, cd])
                    cache[s] = (a, a.T)
            fwd.append((r, q, cache[r][0], cache[q][0]))
            inv.insert(0, (r, q, cache[r][1], cache[q][1]))
        self._plans = {dtype: (_stack(fwd, dtype), _stack(inv, dtype))
                       for dtype in (np.dtype(np.float64), np.dtype(np.float32))}

    def forward(self, x: np.ndarray) -> np.ndarray:
        """Analysis: image(s) -> packed coefficients.

        Parameters
        ----------
        x : ndarray, shape (..., rows, cols), float32 or float64

        Returns
        -------
        c : ndarray, same shape and dtype (float64 for other input dtypes)
        """
        c = self._prepare(x)
        _levels(c.reshape((-1,) + self.shape), *self._plans[c.dtype][0], self._scratch(c.dtype))
        return c

    def inverse(self, c: np.ndarray) -> np.ndarray:
        """Synthesis: packed coefficients -> image(s); the exact inverse (and transpose) of
        :meth:`forward`. Shapes and dtypes as for :meth:`forward`."""
        x = self._prepare(c)
        _levels(x.reshape((-1,) + self.shape), *self._plans[x.dtype][1], self._scratch(x.dtype))
        return x

    def _scratch(self, dtype) -> np.ndarray:
        # Per call, so one Wavelet2D can serve several threads.
        return np.empty((3,) + (max(self.shape),) * 2, dtype=dtype)

    def _prepare(self, a) -> np.ndarray:
        """A C-contiguous float32/float64 copy of ``a`` after checking its shape."""
        a = np.asarray(a)
        if a.ndim < 2 or a.shape[-2:] != self.shape:
            raise ValueError(f'expected shape (..., {self.shape[0]}, {self.shape[1]}), '
                             f'got {a.shape}')
        dtype = np.float32 if a.dtype == np.float32 else np.float64
        return np.array(a, dtype=dtype, order='C')


def _stack(steps, dtype):
    """Kernel arguments for :func:`_levels` from [(r, q, M_rows, M_cols), ...]: sizes (S,),
    (S,), zero-padded (S, s_max, width) column indices and weights of each banded matrix's rows,
    for every step."""
    smax = max(max(r, q) for r, q, _, _ in steps)
    mats = [m for _, _, mr, mc in steps for m in (mr, mc)]
    width = max(np.count_nonzero(m, axis=1).max() for m in mats)
    idx = np.zeros((len(mats), smax, width), dtype=np.int64)
    wts = np.zeros((len(mats), smax, width), dtype=dtype)
    for k, m in enumerate(mats):
        for row in range(m.shape[0]):
            cols = np.flatnonzero(m[row])
            idx[k, row, :cols.size] = cols
            wts[k, row, :cols.size] = m[row, cols]
    sizes_r = np.array([r for r, _, _, _ in steps], dtype=np.int64)
    sizes_c = np.array([q for _, q, _, _ in steps], dtype=np.int64)
    return sizes_r, sizes_c, idx[0::2], wts[0::2], idx[1::2], wts[1::2]


@numba.njit(cache=True)
def _levels(x, sizes_r, sizes_c, ir, wr, ic, wc, tmp):
    """For each step s in order, in place on every frame k:
    ``x[k, :r, :q] = M_r @ x[k, :r, :q] @ M_c.T`` (r, q = sizes_r[s], sizes_c[s]; banded M_r,
    M_c given by index/weight lists ir[s], wr[s] and ic[s], wc[s]). Both passes accumulate along
    contiguous rows (the column pass on a transposed copy) so the inner loops vectorise."""
    a, b, t = tmp[0], tmp[1], tmp[2]
    for s in range(sizes_r.shape[0]):
        r = sizes_r[s]
        q = sizes_c[s]
        for k in range(x.shape[0]):
            xk = x[k]
            for i in range(r):                       # a = M_r @ block
                for c in range(q):
                    a[i, c] = 0.0
                for tap in range(ir.shape[2]):
                    src = ir[s, i, tap]
                    w = wr[s, i, tap]
                    for c in range(q):
                        a[i, c] += w * xk[src, c]
            for c in range(q):                       # t = a.T
                for i in range(r):
                    t[c, i] = a[i, c]
            for j in range(q):                       # b = M_c @ t
                for i in range(r):
                    b[j, i] = 0.0
                for tap in range(ic.shape[2]):
                    src = ic[s, j, tap]
                    w = wc[s, j, tap]
                    for i in range(r):
                        b[j, i] += w * t[src, i]
            for i in range(r):                       # block = b.T
                for j in range(q):
                    xk[i, j] = b[j, i]
