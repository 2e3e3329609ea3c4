"""Pure image helpers shared by the simulator (coarse arrays) and the classifier (block-average
models)."""

from __future__ import annotations

import numbers

import numpy as np


def block_average(images_64: np.ndarray, n_side: int) -> np.ndarray:
    """Coarse signal by averaging blocks of a fine array (alternative to simulating a coarse array).

    Args:
        images_64: ``(K, S, S)`` forces (S = 64 for the paper), S divisible by ``n_side``.
        n_side: output side N.

    Returns:
        ``(K, N, N)`` float32, each entry the mean of its ``(S/N) x (S/N)`` block.
    """
    a = np.asarray(images_64)
    if a.ndim != 3 or a.shape[1] != a.shape[2]:
        raise ValueError(f'images must have shape (K, S, S), got {a.shape}')
    s = a.shape[1]
    if isinstance(n_side, bool) or not isinstance(n_side,
                                                  numbers.Integral) or n_side < 1 or s % n_side:
        raise ValueError(f'n_side must be an integer >= 1 dividing {s}, got {n_side!r}')
    b = s // n_side
    return a.reshape(a.shape[0], n_side, b, n_side, b).mean(axis=(2, 4),
                                                            dtype=np.float64).astype(np.float32)
