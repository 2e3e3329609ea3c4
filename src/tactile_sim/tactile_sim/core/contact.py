"""The BubbleTouch contact rule for a planar array pressed onto a static object from above.

Model (BubbleTouch ``sensor/updateTaxels.m`` in closed form, fact sheet 1.3): every taxel is a rigid
sphere of radius ``R = pitch / 2`` on a spring of stiffness ``k``; the array starts with the rest
taxels just tangent to the object's top ``T`` and moves down by the press depth ``p``. For taxel
``j`` at planar position ``(x_j, y_j)``,

    g_j     = max over spheres o with rho_jo < r_o + R (strict)
              of z_o + sqrt((r_o + R)^2 - rho_jo^2)
    delta_j = min(travel, max(0, p - (T + R - g_j)))          force_j = k * delta_j

(``g_j`` is the upper envelope of the spheres inflated by ``R``; no candidate -> no contact).
Taxel centres follow the image convention of ``docs/ARCHITECTURE.md``: ``image[row, col]`` with
``x = (col - (N-1)/2) * pitch`` and ``y = -(row - (N-1)/2) * pitch``.

The numba kernel scatters each sphere over only the taxel window it can reach and skips spheres
that cannot touch at this depth; batches of poses run in parallel (``prange``), one output image
per pose, so there are no write races. Timings: ``benchmarks/bench_simulator.py``.
"""

from __future__ import annotations

import math
import numbers

import numba
import numpy as np

from tactile_common.core.exact import cos_sin
from tactile_sim.core.spheres import SphereObject

ARRAY_SIZE = 0.256      # m, side of the square array (64 taxels of 4 mm in the paper)
TRAVEL = 0.020          # m, MAXZ - MINZ: the taxel range; deformations saturate here
PRESS_DEPTH = 0.010     # m, the ICRA 2017 press (100 frames x 0.1 mm)
# Spheres whose top is this far (m) below ``T - p`` are dropped; the rule gives them delta <= 0
# exactly, the margin only guards against rounding at the boundary.
_SKIP_MARGIN = 1e-9


def _check_n_side(n_side) -> int:
    if isinstance(n_side, bool) or not isinstance(n_side, numbers.Integral) or n_side < 1:
        raise ValueError(f'n_side must be an integer >= 1, got {n_side!r}')
    return int(n_side)


def _check_params(n_side, press_depth, array_size, travel, stiffness) -> tuple[int, float, float,
                                                                               float, float]:
    n = _check_n_side(n_side)
    values = {'press_depth': press_depth, 'array_size': array_size, 'travel': travel,
              'stiffness': stiffness}
    for name, v in values.items():
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
            raise ValueError(f'{name} must be a finite number, got {v!r}')
    if array_size <= 0:
        raise ValueError(f'array_size must be > 0 m, got {array_size!r}')
    if travel <= 0:
        raise ValueError(f'travel must be > 0 m, got {travel!r}')
    if stiffness <= 0:
        raise ValueError(f'stiffness must be > 0 N/m, got {stiffness!r}')
    if not 0.0 <= press_depth <= travel:
        raise ValueError(f'press_depth must satisfy 0 <= press_depth <= travel ({travel!r} m), '
                         f'got {press_depth!r} m')
    return n, float(press_depth), float(array_size), float(travel), float(stiffness)


def _check_spheres(centers, radii) -> tuple[np.ndarray, np.ndarray]:
    c = np.ascontiguousarray(centers, dtype=np.float64)
    r = np.ascontiguousarray(radii, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] != 3 or c.shape[0] == 0:
        raise ValueError(f'centers must have shape (K, 3) with K >= 1, got {c.shape}')
    if r.shape != (c.shape[0],):
        raise ValueError(f'radii must have shape ({c.shape[0]},), got {r.shape}')
    if not (np.isfinite(c).all() and np.isfinite(r).all()):
        raise ValueError('centers or radii contain NaN or Inf')
    if np.any(r <= 0):
        raise ValueError(f'radii must be > 0 m, got min {r.min()!r}')
    return c, r


def _reachable(c: np.ndarray, r: np.ndarray, depth: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Spheres that can touch at ``depth`` (top above ``T - depth``); the top ``T`` (m)."""
    top = float(np.max(c[:, 2] + r))
    keep = c[:, 2] + r > top - depth - _SKIP_MARGIN
    return np.ascontiguousarray(c[keep]), np.ascontiguousarray(r[keep]), top


@numba.njit(cache=True)
def _clearance_one(cx, cy, cz, rad, ct, st, dx, dy, n, pitch, half, top, g):
    """One pose: ``g[row, col] = T + R - g_j`` (m; +inf where no sphere is a candidate).

    cx, cy, cz, rad: ``(K,)`` float64 sphere centres/radii (m, unperturbed press frame).
    ct, st, dx, dy: pose rotation cos/sin (about the origin) and translation (m).
    g: ``(n, n)`` float64, overwritten.
    """
    c0 = 0.5 * (n - 1)
    eps = 1e-9      # index-space slack: boundary taxels are decided by the strict test below
    g[:, :] = -np.inf
    for s in range(cx.shape[0]):
        xs = ct * cx[s] - st * cy[s] + dx
        ys = st * cx[s] + ct * cy[s] + dy
        a = rad[s] + half
        a2 = a * a
        # Only the taxels within the inflated radius can be candidates.
        col_lo = max(0, int(math.ceil((xs - a) / pitch + c0 - eps)))
        col_hi = min(n - 1, int(math.floor((xs + a) / pitch + c0 + eps)))
        row_lo = max(0, int(math.ceil(c0 - (ys + a) / pitch - eps)))
        row_hi = min(n - 1, int(math.floor(c0 - (ys - a) / pitch + eps)))
        for row in range(row_lo, row_hi + 1):
            ey = -(row - c0) * pitch - ys
            for col in range(col_lo, col_hi + 1):
                ex = (col - c0) * pitch - xs
                rho2 = ex * ex + ey * ey
                if rho2 < a2:
                    h = cz[s] + math.sqrt(a2 - rho2)
                    if h > g[row, col]:
                        g[row, col] = h
    for row in range(n):
        for col in range(n):
            g[row, col] = top + half - g[row, col]


@numba.njit(cache=True, parallel=True)
def _clearance_many(cx, cy, cz, rad, cos_t, sin_t, dx, dy, n, pitch, half, top, out):
    """:func:`_clearance_one` for ``(P,)`` poses in parallel; ``out`` ``(P, n, n)``, one image per
    pose."""
    for p in numba.prange(out.shape[0]):
        _clearance_one(cx, cy, cz, rad, cos_t[p], sin_t[p], dx[p], dy[p], n, pitch, half, top,
                       out[p])


def _taxel_radius(n: int, array_size: float, taxel_radius) -> float:
    """R (m): ``pitch / 2`` by default (taxels touching their neighbours), else the given value."""
    if taxel_radius is None:
        return 0.5 * array_size / n
    if isinstance(taxel_radius, bool) or not isinstance(taxel_radius, numbers.Real) \
            or not math.isfinite(taxel_radius) or taxel_radius <= 0:
        raise ValueError('taxel_radius must be a positive number of metres or None, got '
                         f'{taxel_radius!r}')
    return float(taxel_radius)


def _clearance(c, r, top, poses_m_rad: np.ndarray, n: int, array_size: float,
               taxel_radius=None) -> np.ndarray:
    """``(P, n, n)`` float64 clearance ``T + R - g`` for poses ``(P, 3)`` = (dx m, dy m, rot
    rad)."""
    pitch = array_size / n
    half = _taxel_radius(n, array_size, taxel_radius)
    out = np.empty((poses_m_rad.shape[0], n, n), dtype=np.float64)
    cols = (np.ascontiguousarray(c[:, 0]), np.ascontiguousarray(c[:, 1]),
            np.ascontiguousarray(c[:, 2]), r)
    cos_t, sin_t = cos_sin(poses_m_rad[:, 2])          # libm: the same bits on any CPU
    dx, dy = np.ascontiguousarray(poses_m_rad[:, 0]), np.ascontiguousarray(poses_m_rad[:, 1])
    if poses_m_rad.shape[0] == 1:
        # One pose runs serially: with the other core busy, waking a second thread can cost a
        # scheduler time slice, more than the press itself.
        _clearance_one(*cols, cos_t[0], sin_t[0], dx[0], dy[0], n, pitch, half, top, out[0])
    else:
        _clearance_many(*cols, cos_t, sin_t, dx, dy, n, pitch, half, top, out)
    return out


def _forces(clearance: np.ndarray, depth: float, travel: float, stiffness: float) -> np.ndarray:
    """Clearance (m) -> float32 forces (N): ``k * clip(p - clearance, 0, travel)``."""
    delta = np.clip(depth - clearance, 0.0, travel)
    return (stiffness * delta).astype(np.float32)


def press(centers, radii, n_side: int, press_depth: float = PRESS_DEPTH, *,
          array_size: float = ARRAY_SIZE,
          travel: float = TRAVEL, stiffness: float = 1.0) -> np.ndarray:
    """One press of an ``n_side x n_side`` array onto spheres, as taxel forces.

    Args:
        centers: ``(K, 3)`` sphere centres, metres, press frame (z up, array above the object).
        radii: ``(K,)`` sphere radii, metres, > 0.
        n_side: taxels per side ``N`` (pitch ``array_size / N``, taxel radius ``R = pitch / 2``).
        press_depth: downward travel ``p`` past first tangency, metres, ``0 <= p <= travel``.
        array_size: array side, metres. travel: taxel range, metres (deformation cap).
        stiffness: spring constant ``k``, N/m (BubbleTouch default 1, so 1 N == 1 m).

    Returns:
        ``(N, N)`` float32 forces in newtons, ``image[row, col]`` with col along +x, row along -y.
    """
    n, depth, size, trav, k = _check_params(n_side, press_depth, array_size, travel, stiffness)
    c, r = _check_spheres(centers, radii)
    c, r, top = _reachable(c, r, depth)
    return _forces(_clearance(c, r, top, np.zeros((1, 3)), n, size), depth, trav, k)[0]


def poses_to_si(poses) -> np.ndarray:
    """Dataset poses ``(P, 3)`` (dx mm, dy mm, rot deg) -> float64 (dx m, dy m, rot rad)."""
    a = np.asarray(poses, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f'poses must have shape (P, 3) = (dx_mm, dy_mm, rot_deg), got {a.shape}')
    if not np.isfinite(a).all():
        raise ValueError('poses contain NaN or Inf')
    return np.column_stack([a[:, 0] * 1e-3, a[:, 1] * 1e-3, np.deg2rad(a[:, 2])])


def press_batch(obj: SphereObject, poses, n_side: int, press_depth: float = PRESS_DEPTH, *,
                array_size: float = ARRAY_SIZE, travel: float = TRAVEL, stiffness: float = 1.0,
                taxel_radius: float | None = None) -> np.ndarray:
    """Presses of one object under many pose perturbations, in parallel over poses.

    Each pose ``(dx_mm, dy_mm, rot_deg)`` applies ``R_z(rot)`` about the object origin, then the
    translation ``(dx, dy)`` — the same as ``press(*obj.transformed(dx, dy, rot))`` up to rounding.

    Args:
        obj: the object in its press frame.
        poses: ``(P, 3)`` float (dx mm, dy mm, rot degrees), e.g. ``perturbation_grid()``.
        n_side, press_depth, array_size, travel, stiffness: as in :func:`press`.
        taxel_radius: taxel sphere radius R, metres; ``None`` = pitch / 2 (an ablation option:
            e.g. 0.002 keeps the 64 x 64 array's 2 mm spheres on the coarse arrays).

    Returns:
        ``(P, N, N)`` float32 forces in newtons.
    """
    n, depth, size, trav, k = _check_params(n_side, press_depth, array_size, travel, stiffness)
    si = poses_to_si(poses)
    c, r, top = _reachable(obj.centers, obj.radii, depth)
    return _forces(_clearance(c, r, top, si, n, size, taxel_radius), depth, trav, k)


def press_sequence(obj: SphereObject, n_side: int, depths, *, pose=(0.0, 0.0, 0.0),
                   array_size: float = ARRAY_SIZE,
                   travel: float = TRAVEL, stiffness: float = 1.0) -> np.ndarray:
    """Frames of one press at increasing depths (ICRA17.m records 0.1 mm steps up to 10 mm).

    Args:
        obj: the object in its press frame.
        n_side: taxels per side.
        depths: ``(D,)`` press depths, metres, each in ``[0, travel]``.
        pose: one perturbation (dx mm, dy mm, rot deg).

    Returns:
        ``(D, N, N)`` float32 forces in newtons; frame ``i`` equals ``press(..., depths[i])``.
    """
    d = np.asarray(depths, dtype=np.float64)
    if d.ndim != 1 or d.size == 0:
        raise ValueError(f'depths must be a non-empty 1-D array of metres, got shape {d.shape}')
    for depth in d:
        _check_params(n_side, float(depth), array_size, travel, stiffness)
    n = int(n_side)
    si = poses_to_si([pose])
    # The envelope does not depend on depth: compute it once for the deepest frame's spheres.
    c, r, top = _reachable(obj.centers, obj.radii, float(d.max()))
    clear = _clearance(c, r, top, si, n, float(array_size))[0]
    return np.stack([_forces(clear, float(depth), float(travel), float(stiffness)) for depth in d])


def press_clearance(obj: SphereObject, n_side: int, poses, *, max_depth: float = TRAVEL,
                    array_size: float = ARRAY_SIZE,
                    taxel_radius: float | None = None) -> np.ndarray:
    """The depth at which each taxel starts to touch, for many poses: ``T + R - g_j``.

    A frame at press depth ``p`` is ``k * clip(p - clearance, 0, travel)`` (module docstring), so
    one clearance image serves every frame of a press; :func:`press_batch` at depth ``p`` gives
    the same float32 forces.

    Args:
        obj: the object in its press frame.
        n_side: taxels per side.
        poses: ``(P, 3)`` float (dx mm, dy mm, rot degrees).
        max_depth: the deepest press this clearance will serve, metres (spheres that cannot touch
            above it are skipped; taxels only they could reach get ``+inf``).
        array_size, taxel_radius: as in :func:`press_batch`.

    Returns:
        ``(P, N, N)`` float64 clearance in metres, ``>= 0``; ``+inf`` where no sphere is a
        candidate.
    """
    n, depth, size, _, _ = _check_params(n_side, max_depth, array_size, TRAVEL, 1.0)
    si = poses_to_si(poses)
    c, r, top = _reachable(obj.centers, obj.radii, depth)
    return _clearance(c, r, top, si, n, size, taxel_radius)


def contact_onset_depth(clearance: np.ndarray) -> np.ndarray:
    """Press depth at which the first taxel touches (the contact onset), metres.

    Args:
        clearance: ``(..., N, N)`` from :func:`press_clearance`.
    Returns:
        ``(...)`` float64: the minimum clearance of each image (``+inf`` if nothing can touch).
    """
    c = np.asarray(clearance, dtype=np.float64)
    if c.ndim < 2:
        raise ValueError(f'clearance must have shape (..., N, N), got {c.shape}')
    return c.min(axis=(-2, -1))


def forces_at_depths(clearance: np.ndarray, depths, *, travel: float = TRAVEL,
                     stiffness: float = 1.0) -> np.ndarray:
    """Frames of one press from its clearance: frame ``f`` is the press at ``depths[f]``.

    Args:
        clearance: ``(N, N)`` float64 from :func:`press_clearance` (one pose).
        depths: ``(F,)`` press depths, metres; negative depths (the array still above the object)
            give all-zero frames.
        travel, stiffness: as in :func:`press`.
    Returns:
        ``(F, N, N)`` float32 forces in newtons, byte-equal to :func:`press_batch` at each depth.
    """
    clear = np.asarray(clearance, dtype=np.float64)
    d = np.asarray(depths, dtype=np.float64)
    if clear.ndim != 2 or d.ndim != 1:
        raise ValueError(f'clearance must be (N, N) and depths (F,), got {clear.shape}, {d.shape}')
    if not np.isfinite(d).all() or (d.size and d.max() > travel):
        raise ValueError(f'depths must be finite and <= travel ({travel!r} m)')
    delta = np.clip(d[:, None, None] - clear[None], 0.0, travel)
    return (stiffness * delta).astype(np.float32)
