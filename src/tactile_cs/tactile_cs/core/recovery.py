"""Recover tactile images from compressed measurements: FISTA in operator form, wavelet prior.

Solves, per frame, the synthesis LASSO

    min_c  1/2 ||Phi W^T c - y||^2 + lam * ||c||_1,     x = W^T c,

with W the orthogonal L-level 2-D db2 transform (periodization, :class:`Wavelet2D`). The coarsest
approximation band can be left unpenalised (``penalize_approx=False``), but by default it is
thresholded too: on simulated presses that gave clearly lower errors (``--sweep``), because the
paper's clipped noise ``clip(x + N(0, sigma^2), 0, 0.02)`` has mean ``sigma / sqrt(2 pi)`` on
every unloaded taxel, and an unpenalised approximation band passes that bias straight into the
image. FISTA (Beck & Teboulle 2009) runs with step 1/L, L = ||Phi||^2: for SBHE L = 1 exactly
(orthonormal rows, orthogonal W), so no eigenvalue estimate is needed.

The default ``lam = lam_scale * noise_sigma * sqrt(2 ln n)``: with orthonormal rows the
measurement noise of taxel noise N(0, sigma^2) is again N(0, sigma^2) per measurement, and
sigma * sqrt(2 ln n) is the universal (VisuShrink) threshold; ``lam_scale`` (default
:data:`DEFAULT_LAM_SCALE`) was picked by a sweep on simulated press frames
(``benchmarks/bench_recovery.py --sweep``).

Forces are non-negative and bounded, so the result is projected onto ``force_range``
(default [0, 0.02] N). A projection onto a convex set that contains the true image never moves
the estimate away from it, so the final clip can only lower the error.
"""

from __future__ import annotations

import numba
import numpy as np

from tactile_cs.core.sbhe import MeasurementOperator, as_signal_batch
from tactile_cs.core.wavelets import Wavelet2D

__all__ = ['DEFAULT_LAM_SCALE', 'WaveletRecovery']

DEFAULT_LAM_SCALE = 0.3


class WaveletRecovery:
    """Sparse-in-wavelets recovery of (rows, cols) images from ``y = Phi @ image.reshape(-1)``.

    Parameters
    ----------
    operator : MeasurementOperator
        Phi, with ``operator.n == rows * cols``.
    shape : (int, int)
        Image shape (64, 64).
    wavelet : str
        Orthogonal sparsity basis, 'db2' as in the paper.
    level : int or None
        Wavelet levels (None: maximum, 4 for db2 on 64 x 64).
    noise_sigma : float
        Taxel noise standard deviation, newtons (0.001 in the paper).
    lam : float or None
        Soft threshold weight; None -> ``lam_scale * noise_sigma * sqrt(2 ln n)``.
    lam_scale : float
        Multiplier of the universal threshold when ``lam`` is None.
    max_iter : int
        FISTA iteration cap per frame.
    tol : float
        Stop a frame when ``||c_k+1 - c_k|| <= tol * ||c_k+1||`` (wavelet coefficients).
    force_range : (float, float) or None
        Clip the recovered image to this range (newtons); None disables.
    penalize_approx : bool
        Soft-threshold the coarsest approximation band too (default; see the module docstring).

    Attributes
    ----------
    lam : float
        The threshold weight in use.
    n_iter_ : ndarray of int64, shape (k,)
        FISTA iterations per frame of the last call.
    """

    def __init__(self, operator: MeasurementOperator, shape=(64, 64), wavelet: str = 'db2',
                 level: int | None = None, noise_sigma: float = 0.001, lam: float | None = None,
                 lam_scale: float = DEFAULT_LAM_SCALE, max_iter: int = 300, tol: float = 1e-3,
                 force_range=(0.0, 0.02), penalize_approx: bool = True):
        if not isinstance(operator, MeasurementOperator):
            raise ValueError('operator must be a MeasurementOperator, got '
                             f'{type(operator).__name__}')
        self.wavelet = Wavelet2D(shape, wavelet, level)
        self.shape = self.wavelet.shape
        if operator.n != self.shape[0] * self.shape[1]:
            raise ValueError(f'operator has n={operator.n} but shape {self.shape} has '
                             f'{self.shape[0] * self.shape[1]} pixels')
        self.operator = operator
        for name, value in (('noise_sigma', noise_sigma), ('lam_scale', lam_scale)):
            if not np.isfinite(value) or value < 0:
                raise ValueError(f'{name} must be finite and >= 0, got {value!r}')
        if lam is None:
            lam = lam_scale * noise_sigma * np.sqrt(2.0 * np.log(operator.n))
        if not np.isfinite(lam) or lam < 0:
            raise ValueError(f'lam must be finite and >= 0, got {lam!r}')
        if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) \
                or max_iter < 1:
            raise ValueError(f'max_iter must be a positive integer, got {max_iter!r}')
        if not np.isfinite(tol) or tol < 0:
            raise ValueError(f'tol must be finite and >= 0, got {tol!r}')
        if force_range is not None:
            lo, hi = (float(v) for v in force_range)
            if not lo < hi:
                raise ValueError(f'force_range must be (low, high) with low < high, '
                                 f'got {force_range!r}')
            force_range = (lo, hi)
        self.noise_sigma = float(noise_sigma)
        self.lam = float(lam)
        self.max_iter = int(max_iter)
        self.tol = float(tol)
        self.force_range = force_range
        self.penalize_approx = bool(penalize_approx)
        self._step = 1.0 / operator.lipschitz
        # Per-coefficient threshold lam / L: zero on the unpenalised approximation band, so the
        # clip-based soft threshold below leaves it untouched.
        thr = np.full(self.shape, self.lam * self._step)
        if not self.penalize_approx:
            thr[:self.wavelet.approx_shape[0], :self.wavelet.approx_shape[1]] = 0.0
        self._thr = thr
        self.n_iter_ = np.zeros(0, dtype=np.int64)

    # -- public ------------------------------------------------------------------------------
    def recover(self, y, x0=None) -> np.ndarray:
        """Recover one image.

        Parameters
        ----------
        y : array_like, shape (m,)
            Measurements of one frame.
        x0 : array_like, shape (rows, cols), optional
            Starting image (warm start); default zeros.

        Returns
        -------
        image : ndarray, shape (rows, cols), float64, newtons
        """
        y2, single = as_signal_batch(y, self.operator.m, 'y')
        if not single:
            raise ValueError(f'recover takes one frame of shape ({self.operator.m},), got '
                             f'{np.shape(y)}; use recover_batch')
        return self._solve(y2, self._start(x0, 1))[0]

    def recover_batch(self, ys, x0=None) -> np.ndarray:
        """Recover k independent frames at once (vectorised; each frame stops on its own).

        Parameters
        ----------
        ys : array_like, shape (k, m)
        x0 : array_like, shape (k, rows, cols), optional

        Returns
        -------
        images : ndarray, shape (k, rows, cols), float64
        """
        y2, _ = as_signal_batch(np.atleast_2d(ys), self.operator.m, 'ys')
        return self._solve(y2, self._start(x0, y2.shape[0]))

    def recover_sequence(self, ys, x0=None) -> np.ndarray:
        """Recover a time sequence, starting each frame from the previous frame's solution.

        Parameters
        ----------
        ys : array_like, shape (k, m)
            Consecutive frames of one stream.
        x0 : array_like, shape (rows, cols), optional
            Start for the first frame (e.g. the last image of the previous call).

        Returns
        -------
        images : ndarray, shape (k, rows, cols), float64
        """
        y2, _ = as_signal_batch(np.atleast_2d(ys), self.operator.m, 'ys')
        out = np.empty((y2.shape[0],) + self.shape)
        iters = np.empty(y2.shape[0], dtype=np.int64)
        c = self._start(x0, 1)
        for i in range(y2.shape[0]):
            out[i] = self._solve(y2[i:i + 1], c)[0]
            iters[i] = self.n_iter_[0]
            # Warm start from the unclipped coefficients of the previous frame.
            c = self._last_coeffs
        self.n_iter_ = iters
        return out

    # -- internal ----------------------------------------------------------------------------
    def _start(self, x0, k: int) -> np.ndarray:
        """Initial wavelet coefficients, shape (k, rows, cols)."""
        if x0 is None:
            return np.zeros((k,) + self.shape)
        x0 = np.asarray(x0, dtype=np.float64)
        want = self.shape if k == 1 and x0.ndim == 2 else (k,) + self.shape
        if x0.shape != want:
            raise ValueError(f'x0 must have shape {want}, got {x0.shape}')
        if not np.isfinite(x0).all():
            raise ValueError('x0 contains NaN or Inf')
        return self.wavelet.forward(x0.reshape((k,) + self.shape))

    def _solve(self, y: np.ndarray, c0: np.ndarray) -> np.ndarray:
        """FISTA on (k, m) float measurements from (k, rows, cols) start coefficients."""
        op, wt, thr, step = self.operator, self.wavelet, self._thr, self._step
        k, n = y.shape[0], op.n
        ya = y.astype(np.float64, copy=False)
        c = c0.copy()                      # iterate, then the result once a frame stops
        ca = c.copy()                      # still-running frames only (compacted)
        z = c.copy()
        t = np.ones(k)
        ids = np.arange(k)
        iters = np.zeros(k, dtype=np.int64)
        done = np.zeros(k, dtype=np.bool_)
        for it in range(1, self.max_iter + 1):
            ka = ids.size
            xz = wt.inverse(z)
            grad = op._normal_residual(xz.reshape(ka, n), ya).reshape(xz.shape)
            if step == 1.0:              # SBHE: skip a multiply per coefficient
                xz -= grad
            else:
                xz -= step * grad
            n_done = _fista_update(wt.forward(xz), thr, ca, z, t, self.tol, done[:ka])
            if it == self.max_iter:
                done[:ka] = True
            elif not n_done:
                continue
            fin = done[:ka]
            c[ids[fin]] = ca[fin]
            iters[ids[fin]] = it
            keep = ~fin
            ids, ca, z, t, ya = ids[keep], ca[keep], z[keep], t[keep], ya[keep]
            if ids.size == 0:
                break
        self.n_iter_ = iters
        self._last_coeffs = c
        x = wt.inverse(c)
        if self.force_range is not None:
            np.clip(x, *self.force_range, out=x)
        return x


@numba.njit(cache=True)
def _fista_update(v, thr, c, z, t, tol, done):
    """One FISTA update per frame f, in place: ``c_new = soft(v[f], thr)``,
    ``t_new = (1 + sqrt(1 + 4 t^2)) / 2``, ``z[f] = c_new + (t - 1) / t_new * (c_new - c[f])``,
    ``c[f] = c_new``, ``t[f] = t_new``; ``done[f] = ||c_new - c|| <= tol * ||c_new||``.
    Returns the number of frames done."""
    n_done = 0
    for f in range(v.shape[0]):
        t_new = 0.5 * (1.0 + np.sqrt(1.0 + 4.0 * t[f] * t[f]))
        beta = (t[f] - 1.0) / t_new
        t[f] = t_new
        d2 = 0.0
        s2 = 0.0
        for i in range(v.shape[1]):
            for j in range(v.shape[2]):
                a = v[f, i, j]
                h = thr[i, j]
                cn = a - h if a > h else (a + h if a < -h else 0.0)
                d = cn - c[f, i, j]
                z[f, i, j] = cn + beta * d
                c[f, i, j] = cn
                d2 += d * d
                s2 += cn * cn
        done[f] = np.sqrt(d2) <= tol * np.sqrt(s2)
        n_done += done[f]
    return n_done
