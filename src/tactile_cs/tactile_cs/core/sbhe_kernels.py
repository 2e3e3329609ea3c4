"""The numba kernels of the matrix-free SBHE operators (:mod:`tactile_cs.core.sbhe`).

Imported on first use: numba takes about a quarter of a second to import, which a node pays only
when it applies a matrix-free operator.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def fwht_blocks(v, size):
    """In place: unnormalised Sylvester Walsh-Hadamard transform of every consecutive block of
    ``size`` entries of ``v`` (all blocks per butterfly stage, for long inner loops)."""
    h = 1
    while h < size:
        for i in range(0, v.shape[0], 2 * h):
            for j in range(i, i + h):
                a = v[j]
                c = v[j + h]
                v[j] = a + c
                v[j + h] = a - c
        h *= 2


@numba.njit(cache=True)
def sbhe_normal_residual(x, y, hit_taxels, rows_local, scale, out):
    """``out[f] = Phi.T @ (Phi @ x[f] - y[f])``; ``out`` must be zero outside the touched
    blocks."""
    nh, b = hit_taxels.shape
    u = np.empty(nh * b)
    r = np.empty(nh * b)
    for f in range(x.shape[0]):
        for h in range(nh):
            for c in range(b):
                u[h * b + c] = x[f, hit_taxels[h, c]]
        fwht_blocks(u, b)
        r[:] = 0.0
        for i in range(rows_local.shape[0]):
            r[rows_local[i]] = scale * u[rows_local[i]] - y[f, i]
        fwht_blocks(r, b)
        for h in range(nh):
            for c in range(b):
                out[f, hit_taxels[h, c]] = scale * r[h * b + c]


@numba.njit(cache=True)
def sbhe_rows(x, row_taxels, row_signs, out):
    """Only the kept rows: ``out[f, i] = sum_c row_signs[i, c] * x[f, row_taxels[i, c]]``."""
    for f in range(x.shape[0]):
        for i in range(row_taxels.shape[0]):
            acc = 0.0
            for c in range(row_taxels.shape[1]):
                acc += row_signs[i, c] * x[f, row_taxels[i, c]]
            out[f, i] = acc


@numba.njit(cache=True)
def sbhe_forward(x, hit_taxels, rows_local, scale, u, out):
    """``out[f] = (scale * H_B applied per touched block of x[f, hit_taxels])[rows_local]``."""
    nh, b = hit_taxels.shape
    for f in range(x.shape[0]):
        for h in range(nh):
            for c in range(b):
                u[h * b + c] = x[f, hit_taxels[h, c]]
        fwht_blocks(u, b)
        for i in range(rows_local.shape[0]):
            out[f, i] = scale * u[rows_local[i]]


@numba.njit(cache=True)
def sbhe_adjoint(y, hit_taxels, rows_local, scale, u, out):
    """``out[f, hit_taxels] = scale * H_B per block of (y[f] zero-filled at rows_local)``;
    ``out`` must be zero outside the touched blocks."""
    nh, b = hit_taxels.shape
    for f in range(y.shape[0]):
        u[:] = 0.0
        for i in range(rows_local.shape[0]):
            u[rows_local[i]] = y[f, i]
        fwht_blocks(u, b)
        for h in range(nh):
            for c in range(b):
                out[f, hit_taxels[h, c]] = scale * u[h * b + c]
