"""Render a 2-D force image as terminal text: ANSI 256-colour half blocks or plain characters.

One character cell shows two image rows (upper half block ``▀``: foreground = upper pixel,
background = lower pixel); terminal cells are about twice as tall as wide, so pixels stay square.
Images larger than the allowed size are block-averaged by one integer factor on both axes.
"""

from __future__ import annotations

import math

import numpy as np

#: "hot" ramp of xterm 256-colour cube entries: black, dark red, red, orange, yellow, white.
PALETTE = (16, 52, 88, 124, 160, 196, 202, 208, 214, 220, 226, 227, 228, 229, 230, 231)
#: Plain-text ramp (``colour=False``), dark to bright.
CHARS = ' .:-=+*#%@'
HALF_BLOCK = '\u2580'
RESET = '\x1b[0m'


def downsample_factor(shape: tuple[int, int], max_cols: int, max_rows: int,
                      colour: bool = True) -> int:
    """Smallest integer block size so that an image of ``shape`` fits ``max_cols`` x ``max_rows``
    character cells (two image rows per cell when ``colour``, one otherwise)."""
    if max_cols < 1 or max_rows < 1:
        raise ValueError(f'terminal area must be at least 1 x 1, got {max_cols} x {max_rows}')
    rows_per_cell = 2 if colour else 1
    h, w = shape
    return max(1, math.ceil(w / max_cols), math.ceil(h / (rows_per_cell * max_rows)))


def block_mean(image: np.ndarray, factor: int) -> np.ndarray:
    """``(H, W)`` -> ``(ceil(H/f), ceil(W/f))`` means over ``f x f`` blocks (partial edge blocks
    average only the pixels they contain)."""
    if factor == 1:
        return image
    h, w = image.shape
    hh, ww = -(-h // factor) * factor, -(-w // factor) * factor
    padded = np.full((hh, ww), np.nan)
    padded[:h, :w] = image
    blocks = padded.reshape(hh // factor, factor, ww // factor, factor)
    return np.nanmean(blocks, axis=(1, 3))


def levels(image: np.ndarray, n_levels: int, vmin: float | None = None,
           vmax: float | None = None) -> np.ndarray:
    """Map values linearly to integer levels ``0..n_levels-1`` (clipped); ``vmin``/``vmax``
    default to the image's min/max; a flat image maps to level 0."""
    lo = float(np.min(image)) if vmin is None else float(vmin)
    hi = float(np.max(image)) if vmax is None else float(vmax)
    if not hi > lo:
        return np.zeros(image.shape, dtype=np.int64)
    t = (np.asarray(image, dtype=np.float64) - lo) / (hi - lo)
    return np.clip(np.floor(t * n_levels), 0, n_levels - 1).astype(np.int64)


def render_heatmap(image: np.ndarray, *, max_cols: int = 64, max_rows: int = 32,
                   vmin: float | None = None, vmax: float | None = None,
                   colour: bool = True) -> list[str]:
    """A heat map of ``image`` as lines of text, at most ``max_cols`` x ``max_rows`` cells.

    Args:
        image: ``(H, W)`` finite values (forces in newtons for taxel images).
        vmin, vmax: colour scale limits; default: the (downsampled) image's min and max.
        colour: ANSI 256-colour half blocks (each line ends with a colour reset) if True,
            else one character of :data:`CHARS` per pixel.

    Returns:
        ``ceil(H'/2)`` (colour) or ``H'`` lines of ``W'`` cells, where ``(H', W')`` is the shape
        after block averaging by :func:`downsample_factor`.
    """
    a = np.asarray(image, dtype=np.float64)
    if a.ndim != 2 or a.size == 0:
        raise ValueError(f'image must be a non-empty 2-D array, got shape {a.shape}')
    if not np.isfinite(a).all():
        raise ValueError('image contains NaN or Inf')
    a = block_mean(a, downsample_factor(a.shape, max_cols, max_rows, colour))
    if not colour:
        idx = levels(a, len(CHARS), vmin, vmax)
        return [''.join(CHARS[i] for i in row) for row in idx]
    idx = levels(a, len(PALETTE), vmin, vmax)
    lines = []
    for r in range(0, idx.shape[0], 2):
        top = idx[r]
        if r + 1 < idx.shape[0]:
            cells = (f'\x1b[38;5;{PALETTE[t]}m\x1b[48;5;{PALETTE[b]}m{HALF_BLOCK}'
                     for t, b in zip(top, idx[r + 1], strict=True))
        else:  # odd height: the last row's lower half stays the terminal's background
            cells = (f'\x1b[38;5;{PALETTE[t]}m\x1b[49m{HALF_BLOCK}' for t in top)
        lines.append(''.join(cells) + RESET)
    return lines
