"""Union-of-spheres generators for primitive shapes.

Two groups:

* The BubbleTouch generators used for the ICRA 2017 primitives (fact sheet 2.2-2.4), restated so
  the sphere sets match the MATLAB ones: :func:`box_shell` (``initBoxObject``), :func:`ball`
  (``initSphereObject``) and :func:`cylinder_shell` (``initCylinderObject``).
* Building blocks for the YCB stand-ins (:func:`tube`, :func:`rounded_box`,
  :func:`elliptic_stack`, :func:`ring`, :func:`disk`), which approximate a shape by its
  swept or inscribed spheres. They are not BubbleTouch code.

Every function returns ``(centers, radii)``: ``(K, 3)`` and ``(K,)`` float64 arrays. Lengths are
documented as metres; the stand-in builders are unit-agnostic (any consistent unit, including the
``spacing`` arguments) and the catalogue calls them in millimetres.
"""

from __future__ import annotations

import math

import numpy as np

from tactile_common.core.exact import cos_sin


def round_half_away(value: float) -> int:
    """MATLAB ``round``: nearest integer, halves away from zero (Python rounds halves to even)."""
    return int(math.copysign(math.floor(abs(value) + 0.5), value))


def matlab_colon(start: float, step: float, stop: float) -> np.ndarray:
    """MATLAB ``start:step:stop`` for ``step > 0``: ``start + k*step`` up to ``stop`` (inclusive).

    MATLAB keeps the end point when it is within rounding of ``stop``; the relative tolerance
    below plays that role.
    """
    count = math.floor((stop - start) / step * (1.0 + 1e-12) + 1e-10) + 1
    return start + step * np.arange(max(count, 0))


def _face_positions(length: float, sphere_radius: float, count: int) -> np.ndarray:
    """``count`` centres evenly spaced so the outer sphere surfaces reach ``+-length/2``."""
    if count == 1:
        return np.zeros(1)
    half = length / 2 - sphere_radius
    return np.linspace(-half, half, count)


def box_shell(length: float, width: float, height: float,
              sphere_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Hollow box shell of equal spheres, as BubbleTouch ``initBoxObject`` builds it.

    Parameters
    ----------
    length, width, height : float
        Box size along x, y, z, metres; the box is centred on the origin.
    sphere_radius : float
        Radius of every sphere, metres (``initBoxObject``'s "resolution" is the diameter).

    Returns
    -------
    centers : (K, 3) float64 ndarray
        Top and bottom faces (all ``n_L x n_W`` centres at ``z = +-(H/2 - r)``), then the two x
        faces and the two y faces. ``n_L = round_half_away(L/r) - 1`` (at least 1) and likewise for
        W, H. Edge spheres appear on several faces, exactly as in MATLAB.
    radii : (K,) float64 ndarray
    """
    for label, value in (('length', length), ('width', width), ('height', height),
                         ('sphere_radius', sphere_radius)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f'box {label} must be a positive finite length in metres, got '
                             f'{value!r}')
    counts = [max(round_half_away(d / sphere_radius) - 1, 1) for d in (length, width, height)]
    xs, ys, zs = (_face_positions(d, sphere_radius, n)
                  for d, n in zip((length, width, height), counts, strict=True))
    faces = []
    for z in (zs[0], zs[-1]):
        gx, gy = np.meshgrid(xs, ys, indexing='ij')
        faces.append(np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)]))
    for x in (xs[0], xs[-1]):
        gy, gz = np.meshgrid(ys, zs, indexing='ij')
        faces.append(np.column_stack([np.full(gy.size, x), gy.ravel(), gz.ravel()]))
    for y in (ys[0], ys[-1]):
        gx, gz = np.meshgrid(xs, zs, indexing='ij')
        faces.append(np.column_stack([gx.ravel(), np.full(gx.size, y), gz.ravel()]))
    centers = np.concatenate(faces)
    return centers, np.full(len(centers), float(sphere_radius))


def ball(radius: float) -> tuple[np.ndarray, np.ndarray]:
    """A ball as BubbleTouch ``initSphereObject`` makes it: one sphere of ``radius`` at the
    origin."""
    if not (math.isfinite(radius) and radius > 0):
        raise ValueError(f'ball radius must be a positive finite length in metres, got {radius!r}')
    return np.zeros((1, 3)), np.array([float(radius)])


def _quirky_ring(ring_radius: float, sphere_radius: float, z: float) -> np.ndarray:
    """One ring of ``initCylinderObject``: angles ``0 : 1/N : 2*pi`` **radians**, N =
    ceil(2*pi*rho/r).

    The 1/N-rad step (not 2*pi/N) is the MATLAB code's quirk, reproduced on purpose: it puts about
    2*pi*N spheres on the ring (arc spacing about r / (2*pi)). For ``ring_radius == 0`` MATLAB's
    ``0:Inf:2*pi`` yields the start value only, a single centre sphere.
    """
    if ring_radius == 0:
        return np.array([[0.0, 0.0, z]])
    n = math.ceil(2 * math.pi * ring_radius / sphere_radius)
    angles = matlab_colon(0.0, 1.0 / n, 2 * math.pi)
    cos, sin = cos_sin(angles)
    return np.column_stack([ring_radius * cos, ring_radius * sin, np.full(len(angles), z)])


def cylinder_shell(can_radius: float, height: float, sphere_radius: float, solid: bool = False
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Upright closed cylinder as BubbleTouch ``initCylinderObject`` builds it (axis along z here).

    MATLAB builds the axis along body x and the can scripts rotate it upright by ``R_y(pi/2)``; this
    function emits the upright result directly (rings in the xy plane, angle measured from +x).
    Valid for short cans, ``height <= 2 * can_radius`` (taller ones used
    ``initSmartCylinderObject``).

    Parameters
    ----------
    can_radius : float
        Outer radius of the can, metres.
    height : float
        Can height, metres; the can is centred on the origin.
    sphere_radius : float
        Radius of every sphere, metres (5 mm in ``press_cans.m``).
    solid : bool
        Not in BubbleTouch (an ablation): also fill every side station with the end disk's inner
        rings, a stack of filled disks instead of a closed shell.

    Returns
    -------
    centers : (K, 3) float64 ndarray
        Side: rings of radius ``R - r`` at ``round_half_away(h/r)`` heights evenly spaced between
        ``+-(h/2 - r)``. Each end disk (at ``+-(h/2 - r)``): the outer ring plus concentric rings of
        radius ``0, r, 2r, ... <= R - 2r``. All rings use the 1/N-rad angular step. With ``solid``
        the inner rings are added at the stations between the end disks too (after the shell, so
        the shell's spheres keep their order).
    radii : (K,) float64 ndarray
    """
    for label, value in (('radius', can_radius), ('height', height),
                         ('sphere_radius', sphere_radius)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f'can {label} must be a positive finite length in metres, got '
                             f'{value!r}')
    if height > 2 * can_radius:
        raise ValueError('cylinder_shell builds short cans only (height <= 2 * radius), got '
                         f'height {height!r} m and radius {can_radius!r} m')
    if can_radius < 2 * sphere_radius:
        raise ValueError(f'can radius {can_radius!r} m is below two sphere radii '
                         f'({2 * sphere_radius!r} m)')
    outer = can_radius - sphere_radius
    stations = _face_positions(height, sphere_radius,
                               max(round_half_away(height / sphere_radius), 1))
    parts = [_quirky_ring(outer, sphere_radius, z) for z in stations]
    inner_radii = matlab_colon(0.0, sphere_radius, can_radius - 2 * sphere_radius)
    for z in (stations[0], stations[-1]):
        parts.append(_quirky_ring(outer, sphere_radius, z))
        parts.extend(_quirky_ring(rho, sphere_radius, z) for rho in inner_radii)
    if solid:
        for z in stations[1:-1]:
            parts.extend(_quirky_ring(rho, sphere_radius, z) for rho in inner_radii)
    centers = np.concatenate(parts)
    return centers, np.full(len(centers), float(sphere_radius))


def tube(points, radii, spacing: float = 0.001) -> tuple[np.ndarray, np.ndarray]:
    """Spheres swept along a polyline: a tube whose radius varies linearly between control points.

    Parameters
    ----------
    points : (P, 3) array_like
        Control points of the centre line, metres (P >= 2).
    radii : (P,) array_like
        Tube radius at each control point, metres.
    spacing : float
        Arc-length step between sphere centres, metres; the surface ripple is about
        ``spacing**2 / (8 * radius)``.

    Returns
    -------
    centers : (K, 3) float64 ndarray
    radii : (K,) float64 ndarray
    """
    points = np.asarray(points, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    samples = np.linspace(0.0, arc[-1], max(math.ceil(arc[-1] / spacing), 1) + 1)
    centers = np.column_stack([np.interp(samples, arc, points[:, k]) for k in range(3)])
    return centers, np.interp(samples, arc, radii)


def rounded_box(lower, upper, rounding: float,
                spacing: float = 0.003) -> tuple[np.ndarray, np.ndarray]:
    """A box with rounded edges: spheres of radius ``rounding`` on the surface of the inner box.

    Parameters
    ----------
    lower, upper : (3,) array_like
        Opposite corners of the outer box, metres.
    rounding : float
        Edge radius, metres; at most half the smallest box side.
    spacing : float
        Largest step between neighbouring centres on the inner box surface, metres.

    Returns
    -------
    centers : (K, 3) float64 ndarray
    radii : (K,) float64 ndarray
    """
    lower = np.asarray(lower, dtype=np.float64) + rounding
    upper = np.asarray(upper, dtype=np.float64) - rounding
    if np.any(upper < lower):
        raise ValueError(f'rounding {rounding!r} exceeds half the smallest box side')
    axes = [np.linspace(lo, hi, max(math.ceil((hi - lo) / spacing), 0) + 1)
            for lo, hi in zip(lower, upper, strict=True)]
    grid = np.stack(np.meshgrid(*axes, indexing='ij'), axis=-1).reshape(-1, 3)
    on_surface = np.any(np.isclose(grid, lower) | np.isclose(grid, upper), axis=1)
    centers = grid[on_surface]
    return centers, np.full(len(centers), float(rounding))


def _axis_to_ellipse(offsets: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points on an ellipse's major axis (``offsets``, (M,)) to the ellipse.

    ``a`` (major, along the axis) and ``b`` have shape (L,); the result is (L, M). Inside the medial
    segment ``|c| <= (a^2 - b^2) / a`` the nearest point is off-axis at ``b sqrt(1 - c^2/(a^2 -
    b^2))``; beyond it the nearest point is the vertex, ``a - |c|`` (0 outside the ellipse).
    """
    a, b = a[:, None], b[:, None]
    c = np.abs(offsets)[None, :]
    focal_sq = a * a - b * b
    reach = focal_sq / a
    safe_focal = np.where(focal_sq > 0, focal_sq, 1.0)
    inside = b * np.sqrt(np.clip(1.0 - c * c / safe_focal, 0.0, 1.0))
    return np.where(c <= reach, inside, np.maximum(a - c, 0.0))


def elliptic_stack(heights, semi_y, semi_x, center_xy, z_limits,
                   spacing: float = 0.0015) -> tuple[np.ndarray, np.ndarray]:
    """A closed body of elliptical cross-sections stacked along z, filled with inscribed spheres.

    An ellipse with semi-axes ``A >= B`` is exactly the union of its maximal inscribed disks,
    centred on the segment ``|c| <= (A^2 - B^2) / A`` of the major axis. Each layer places spheres
    on that segment; every radius is the centre's distance to the body surface (the sections
    interpolated between control heights, plus flat ends at ``z_limits``), so spheres never poke out
    where the sections shrink quickly (a shoulder, a cap) and the body closes with rounded ends.

    Parameters
    ----------
    heights : (P,) array_like
        Increasing control heights, metres.
    semi_y, semi_x : (P,) array_like
        Section semi-axes along y and x, metres, at each control height (the x one is capped at the
        y one: the major axis is along y).
    center_xy : (2,) array_like
        Section centre, metres.
    z_limits : (2,) array_like
        Bottom and top of the body, metres.
    spacing : float
        Step between layers and between spheres of one layer, metres.

    Returns
    -------
    centers : (K, 3) float64 ndarray
    radii : (K,) float64 ndarray
    """
    heights = np.asarray(heights, dtype=np.float64)
    bottom, top = z_limits
    layers = np.arange(bottom, top + spacing / 2, spacing)
    semi_major = np.interp(layers, heights, semi_y)
    semi_minor = np.minimum(np.interp(layers, heights, semi_x), semi_major)
    all_centers, all_radii = [], []
    for z, a, b in zip(layers, semi_major, semi_minor, strict=True):
        reach = (a * a - b * b) / a
        offsets = np.linspace(-reach, reach, max(math.ceil(2 * reach / spacing), 0) + 1)
        to_sections = _axis_to_ellipse(offsets, semi_major, semi_minor)          # (layers, offsets)
        radii = np.sqrt(to_sections ** 2 + (layers[:, None] - z) ** 2).min(axis=0)
        radii = np.minimum(radii, min(z - bottom, top - z))
        keep = radii > 0
        all_centers.append(np.column_stack([np.full(keep.sum(), center_xy[0]),
                                            center_xy[1] + offsets[keep], np.full(keep.sum(), z)]))
        all_radii.append(radii[keep])
    return np.concatenate(all_centers), np.concatenate(all_radii)


def ring(ring_radius: float, sphere_radius: float, z: float, center_xy=(0.0, 0.0),
         spacing: float = 0.002) -> tuple[np.ndarray, np.ndarray]:
    """Spheres of one radius evenly on a horizontal circle (a torus when spacing <<
    sphere_radius)."""
    count = max(math.ceil(2 * math.pi * ring_radius / spacing), 1)
    angles = 2 * math.pi * np.arange(count) / count
    cos, sin = cos_sin(angles)
    centers = np.column_stack([center_xy[0] + ring_radius * cos,
                               center_xy[1] + ring_radius * sin, np.full(count, z)])
    return centers, np.full(count, float(sphere_radius))


def disk(disk_radius: float, sphere_radius: float, z: float, center_xy=(0.0, 0.0),
         spacing: float = 0.003) -> tuple[np.ndarray, np.ndarray]:
    """Concentric rings filling a horizontal disk of centres out to ``disk_radius``."""
    parts = [ring(rho, sphere_radius, z, center_xy, spacing) if rho > 0
             else (np.array([[center_xy[0], center_xy[1], z]]), np.array([float(sphere_radius)]))
             for rho in np.linspace(0.0, disk_radius, max(math.ceil(disk_radius / spacing), 1) + 1)]
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
