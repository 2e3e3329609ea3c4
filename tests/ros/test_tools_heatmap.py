"""Terminal heat map rendering (pure, no ROS)."""

import re

import numpy as np
import pytest

from tactile_tools.io.heatmap import (
    CHARS,
    HALF_BLOCK,
    PALETTE,
    RESET,
    block_mean,
    downsample_factor,
    render_heatmap,
)

pytestmark = pytest.mark.pure

CELL = re.compile(r'\x1b\[38;5;(\d+)m\x1b\[(?:48;5;(\d+)|49)m' + HALF_BLOCK)


def cells(line):
    """(fg, bg) colour indices of each half-block cell of a rendered line."""
    assert line.endswith(RESET)
    found = CELL.findall(line)
    assert CELL.sub('', line) == RESET, 'unexpected text between cells'
    return [(int(fg), int(bg) if bg else None) for fg, bg in found]


def test_colour_shape_and_extremes():
    img = np.zeros((64, 64), dtype=np.float32)
    img[0, 0] = 0.02                      # the single maximum: top half of the first cell
    lines = render_heatmap(img, max_cols=64, max_rows=32)
    assert len(lines) == 32
    rows = [cells(ln) for ln in lines]
    assert all(len(r) == 64 for r in rows)
    assert rows[0][0] == (PALETTE[-1], PALETTE[0])
    assert {c for r in rows for cell in r for c in cell} == {PALETTE[0], PALETTE[-1]}


def test_colour_scale_is_monotonic_and_clipped_with_fixed_limits():
    ramp = np.linspace(0, 1, 32, dtype=np.float32).reshape(1, 32).repeat(2, axis=0)
    (line,) = render_heatmap(ramp, max_cols=32, max_rows=1)
    fg = [PALETTE.index(f) for f, _ in cells(line)]
    assert fg == sorted(fg) and fg[0] == 0 and fg[-1] == len(PALETTE) - 1
    (clipped,) = render_heatmap(ramp, max_cols=32, max_rows=1, vmin=0.25, vmax=0.5)
    fg = [PALETTE.index(f) for f, _ in cells(clipped)]
    assert fg[:8] == [0] * 8 and fg[-8:] == [len(PALETTE) - 1] * 8


def test_downsampling_fits_the_area_and_averages_blocks():
    img = np.zeros((64, 64))
    img[:8, :8] = 1.0
    assert downsample_factor((64, 64), 20, 100) == 4
    assert downsample_factor((64, 64), 100, 8) == 4         # 64 rows / (2 per cell * 8)
    lines = render_heatmap(img, max_cols=20, max_rows=100, colour=False)
    assert len(lines) == 16 and all(len(ln) == 16 for ln in lines)
    assert lines[0][:2] == CHARS[-1] * 2 and lines[2][0] == CHARS[0]
    np.testing.assert_allclose(block_mean(np.arange(9.0).reshape(3, 3), 2),
                               [[2.0, 3.5], [6.5, 8.0]])   # partial edge blocks: own pixels only


def test_plain_mode_odd_height_and_flat_images():
    odd = render_heatmap(np.arange(12.0).reshape(3, 4), max_cols=10, max_rows=10)
    assert len(odd) == 2 and cells(odd[-1])[0][1] is None   # last row: lower half empty
    flat = render_heatmap(np.full((4, 4), 0.5), colour=False)
    assert flat == [CHARS[0] * 4] * 4
    ramp = render_heatmap(np.arange(10.0).reshape(1, 10), colour=False)
    assert ramp == [CHARS]


@pytest.mark.parametrize('bad, match', [
    (np.zeros(5), 'non-empty 2-D'), (np.zeros((0, 3)), 'non-empty 2-D'),
    (np.array([[np.nan, 0.0]]), 'NaN or Inf')])
def test_rejects_bad_images(bad, match):
    with pytest.raises(ValueError, match=match):
        render_heatmap(bad)


def test_rejects_empty_area():
    with pytest.raises(ValueError, match='at least 1 x 1'):
        render_heatmap(np.zeros((4, 4)), max_cols=0)
