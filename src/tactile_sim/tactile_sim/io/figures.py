"""The paper's object figure: one noiseless tactile image per class, shared colour scale."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402

from tactile_sim.core.dataset import TactileDataset  # noqa: E402

PAPER_VMAX = 0.01   # N: the paper's colour scale tops out at the 10 mm press


def _display_name(name: str) -> str:
    try:
        from tactile_sim.core.objects import DISPLAY_NAMES
    except ImportError:
        return name.replace('_', ' ')
    return DISPLAY_NAMES.get(name, name.replace('_', ' '))


def first_pose_images(dataset: TactileDataset, n_side: int = 64) -> np.ndarray:
    """``(C, N, N)`` float32 noiseless image of each class at its first perturbation (pose 0)."""
    if n_side not in dataset.clean:
        raise ValueError(f'dataset has no {n_side} x {n_side} images (has {dataset.resolutions})')
    rows = []
    for label in range(len(dataset.class_names)):
        idx = np.flatnonzero(dataset.labels == label)
        if idx.size == 0:
            raise ValueError(f'dataset has no observation of class {dataset.class_names[label]!r}')
        rows.append(idx[np.argmin(dataset.perturbation[idx])])
    return dataset.clean[n_side][np.asarray(rows)]


def object_figure(dataset_or_images, class_names=None, path='objects.png', *,
                  ncols: int = 4) -> Path:
    """Save the object figure as PNG: a grid of noiseless images, titles = display names.

    Args:
        dataset_or_images: a :class:`TactileDataset` (its 64 x 64 clean images at pose 0 are used)
            or a ``(C, N, N)`` array of forces in newtons.
        class_names: ``C`` class ids for the titles (default: the dataset's).
        path: PNG file to write (parent directories are created).
        ncols: images per row (4 gives the paper's 4 x 4 grid for 16 classes).

    Returns:
        The PNG path. The colour scale is 0 .. 0.01 N (the paper's), or 0 .. data max if larger.
    """
    if isinstance(dataset_or_images, TactileDataset):
        images = first_pose_images(dataset_or_images)
        names = dataset_or_images.class_names if class_names is None else tuple(class_names)
    else:
        images = np.asarray(dataset_or_images, dtype=np.float32)
        names = None if class_names is None else tuple(class_names)
    if images.ndim != 3 or images.shape[0] == 0 or images.shape[1] != images.shape[2]:
        raise ValueError(f'images must have shape (C, N, N) with C >= 1, got {images.shape}')
    if names is None or len(names) != images.shape[0]:
        raise ValueError(f'need one class name per image ({images.shape[0]}), got {names!r}')
    vmax = max(PAPER_VMAX, float(images.max()))
    nrows = math.ceil(images.shape[0] / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(2.2 * ncols + 1.2, 2.35 * nrows), squeeze=False,
                             layout='constrained')
    half = 128.0    # mm: the 256 mm array spans +-128 mm in x and y
    for ax in axes.ravel()[images.shape[0]:]:
        ax.set_axis_off()
    for ax, img, name in zip(axes.ravel(), images, names, strict=False):
        im = ax.imshow(img, origin='upper', cmap='viridis', vmin=0.0, vmax=vmax,
                       extent=(-half, half, -half, half), interpolation='nearest')
        ax.set_title(_display_name(name), fontsize=10)
        ax.set_xticks([])
        ax.set_yticks([])
    cbar = fig.colorbar(im, ax=axes, shrink=0.8, pad=0.02)
    cbar.set_label('taxel force (N)')
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100, metadata={'Software': None})
    plt.close(fig)
    return out
