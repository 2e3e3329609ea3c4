"""Fixtures for tactile_classify tests: a small synthetic TactileDataset (no contact simulation).

Sixteen "objects" are filled ellipses / rectangles of different sizes pressed at the paper's
perturbation grid (dx, dy in 0..10 mm, rotation 0..45 deg), 64 x 64 taxels of 4 mm, plus
Gaussian noise (sigma 1 mN) clipped to [0, 20] mN, as in the paper. Two near-identical discs
(classes 11 and 12) stand in for the volleyball/basketball confusion.
"""
from __future__ import annotations

import numpy as np
import pytest

from tactile_sim.core.dataset import TactileDataset
from tactile_sim.core.objects import CLASS_NAMES

# (semi-axis a, semi-axis b) in taxels and shape (0 ellipse, 1 rectangle)
_SHAPES = [(6, 2, 0), (4, 4, 0), (9, 3, 1), (8, 2, 1), (10, 4, 0), (3, 3, 0), (12, 6, 1),
           (14, 7, 1),
           (5, 4, 1), (9, 2.5, 1), (2, 2, 0), (7, 7, 0), (7.6, 7.6, 0), (4.5, 4.5, 0),
           (5.5, 5.5, 0), (5, 5, 0)]


def perturbation_grid_360() -> np.ndarray:
    dx, dy, rot = np.meshgrid(np.arange(0, 12, 2.0), np.arange(0, 12, 2.0), np.arange(0, 50, 5.0),
                              indexing='ij')
    return np.stack([dx.ravel(), dy.ravel(), rot.ravel()], axis=1)


def make_synth_dataset(perturbations=None, seed=0, resolutions=(64, 32, 16, 8, 4, 2, 1)):
    grid = perturbation_grid_360()
    perts = np.arange(360) if perturbations is None else np.asarray(perturbations)
    rng = np.random.default_rng(seed)
    n = 64
    c = (np.arange(n) - (n - 1) / 2)
    xx, yy = np.meshgrid(c, -c)
    labels, pidx, clean = [], [], []
    for cls, (a, b, kind) in enumerate(_SHAPES):
        for p in perts:
            dx, dy, rot = grid[p]
            th = np.deg2rad(rot)
            u = (xx - dx / 4.0) * np.cos(th) + (yy - dy / 4.0) * np.sin(th)
            v = -(xx - dx / 4.0) * np.sin(th) + (yy - dy / 4.0) * np.cos(th)
            if kind == 0:
                r2 = (u / a) ** 2 + (v / b) ** 2
                img = np.clip(1.2 - r2, 0, 1) * 0.01
            else:
                img = ((np.abs(u) < a) & (np.abs(v) < b)) * 0.01
            clean.append(img)
            labels.append(cls)
            pidx.append(p)
    clean64 = np.asarray(clean, dtype=np.float32)
    raw, clean_d = {}, {}
    for N in resolutions:
        f = 64 // N
        cl = clean64.reshape(-1, N, f, N, f).mean(axis=(2, 4)).astype(np.float32)
        clean_d[N] = cl
        raw[N] = np.clip(cl + rng.normal(0, 0.001, cl.shape), 0, 0.02).astype(np.float32)
    return TactileDataset(class_names=CLASS_NAMES, labels=np.asarray(labels, dtype=np.int64),
                        poses=grid[np.asarray(pidx)], perturbation=np.asarray(pidx, dtype=np.int64),
                        raw=raw, clean=clean_d, meta={'seed': seed, 'synthetic': True})


@pytest.fixture(scope='session')
def synth_small():
    """16 classes x 40 perturbations (every 9th of the grid) = 640 observations."""
    return make_synth_dataset(perturbations=np.arange(0, 360, 9), seed=1)
