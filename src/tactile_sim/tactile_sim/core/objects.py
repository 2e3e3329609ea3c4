"""The 16 object classes of Hollis, Patterson & Trinkle (ICRA 2017) as union-of-spheres models.

Every object is returned in the **press frame**: world z up, the array presses from above, origin =
the centring point about which perturbations rotate (``SphereObject.transformed``).

YCB objects (banana, cup, drill, large clamp, mustard bottle lying and upright)
    With ``mesh_dir``: the real mesh ``<mesh_dir>/<YCB_MESH_FILES[name]>.{ply,obj,stl}`` (metres),
    one sphere per vertex, common radius = 2 x mean nearest-neighbour distance
    (:mod:`tactile_sim.core.meshes`), centred on the vertex centroid (all three axes, the ICRA-era
    ``centerObj.m``) and rotated by ``YCB_POSES[name]``: world point = R (vertex - centroid).
    The rotations are the final orientations of ``experiments/ICRA17.m`` (fact sheet 2.1).
    Without ``mesh_dir``: a built-in **stand-in** (source ``'ycb-standin (approximation)'``) made of
    tubes, rounded boxes, rings and elliptical sections whose dimensions were measured from the
    real meshes in that same pose, origin included, so they press roughly like the real ones. They
    are approximations: use the real meshes for a faithful reproduction.

Boxes (cracker, cereal, jello, granola bars)
    ``initBoxObject`` shells of 1.5 mm spheres, pressed face L x W (L along x), thin slab H = 6 mm
    (only the top is touched), as in ``ICRA17.m``. Names follow geometry, not the MATLAB strings
    (cases 8/9 are swapped there): cereal box 197 x 51 mm, jello box 85 x 50 mm.

Balls (racquetball, volleyball, basketball)
    One sphere each, radii 28.5, 103.5 and 119.4 mm (``press_sports.m``).

Cans (gravy, tuna, salmon)
    Upright ``initCylinderObject`` shells of 5 mm spheres (``press_cans.m``), 1/N-rad ring step
    quirk included. The repository does not record which of the nine ``press_cans.m`` sizes the
    three cans were, so they are chosen here from two facts of the paper:

    * the gravy can is confused with the volleyball because their contact radii are similar: a
      volleyball pressed 10 mm touches a disk of radius sqrt(2 * 103.5 * 10 - 10^2) = 44.8 mm, so
      the gravy can top should be about 80-90 mm across -> **307x113, 87.3 mm x 46.0 mm**;
    * the three cans are not confused with each other, so their tops must differ by several 4 mm
      taxels -> **tuna 211x109, 68.3 mm x 39.7 mm** and
      **salmon 404x307, 108.0 mm x 87.3 mm**; diameters step by 19-21 mm, about 5 taxels.

    All three are short (h <= 2R), so the ICRA-era ``initSmartCylinderObject`` end-disk bug of tall
    cans never applies.
"""

from __future__ import annotations

import functools
import math
import os
from pathlib import Path

import numpy as np

from tactile_common.core.exact import ordered_matmul
from tactile_sim.core import shapes
from tactile_sim.core.meshes import find_mesh_file, mesh_spheres
from tactile_sim.core.spheres import SphereObject

CLASS_NAMES: tuple[str, ...] = (
    'banana', 'cup', 'drill', 'large_clamp', 'mustard_side', 'mustard_up',
    'cracker_box', 'cereal_box', 'jello_box', 'granola_box',
    'racquetball', 'volleyball', 'basketball',
    'gravy_can', 'tuna_can', 'salmon_can',
)

DISPLAY_NAMES: dict[str, str] = {
    'banana': 'banana', 'cup': 'cup', 'drill': 'drill', 'large_clamp': 'large clamp',
    'mustard_side': 'mustard bottle - side', 'mustard_up': 'mustard bottle - up',
    'cracker_box': 'cracker box', 'cereal_box': 'cereal box', 'jello_box': 'jello box',
    'granola_box': 'granola bars box', 'racquetball': 'racquetball', 'volleyball': 'volleyball',
    'basketball': 'basketball', 'gravy_can': 'gravy can', 'tuna_can': 'tuna can',
    'salmon_can': 'salmon can',
}

YCB_MESH_FILES: dict[str, str] = {
    'banana': 'banana', 'cup': 'cup', 'drill': 'drill', 'large_clamp': 'largeclamp',
    'mustard_side': 'mustard', 'mustard_up': 'mustard',
}

PRIMITIVE_SOURCE = 'primitive'
STANDIN_SOURCE = 'ycb-standin (approximation)'


def _rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# Final ICRA17.m orientations (default pose pre-multiplied by R_y(pi) for the downward array, and
# once more by R_y(pi/2) for the upright mustard). ICRA17.m's case 5 is the lying bottle, case 6 the
# upright one, whatever its name strings say.
YCB_POSES: dict[str, np.ndarray] = {
    'banana': np.eye(3),
    'cup': np.eye(3),
    'drill': _rot_y(3 * math.pi / 2) @ _rot_z(5 * math.pi / 16),
    'large_clamp': _rot_y(3 * math.pi / 2),
    'mustard_side': _rot_y(3 * math.pi / 2) @ _rot_z(math.pi / 6),
    'mustard_up': _rot_z(math.pi / 6),
}
for _pose in YCB_POSES.values():
    _pose.setflags(write=False)

BOX_SPHERE_RADIUS = 0.0015     # m: ICRA17.m passes resolution 0.003, a diameter
BOX_SLAB_HEIGHT = 0.006        # m: ICRA17.m replaces the box height by 2 * 0.003
BOX_SIZES: dict[str, tuple[float, float]] = {   # pressed face L (x) x W (y), metres
    'cracker_box': (0.158, 0.060),
    'cereal_box': (0.197, 0.051),
    'jello_box': (0.085, 0.050),
    'granola_box': (0.141, 0.100),
}
BALL_RADII: dict[str, float] = {'racquetball': 0.0285, 'volleyball': 0.1035, 'basketball': 0.1194}
CAN_SPHERE_RADIUS = 0.005      # m: press_cans.m passes 0.005 as the sphere radius
CAN_SIZES: dict[str, tuple[str, float, float]] = {   # US can code, diameter, height (metres)
    'gravy_can': ('307x113', 0.0873, 0.0460),
    'tuna_can': ('211x109', 0.0683, 0.0397),
    'salmon_can': ('404x307', 0.1080, 0.0873),
}


def _mm(centers_and_radii: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    centers, radii = centers_and_radii
    return centers * 1e-3, radii * 1e-3


def _union(*parts: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


# --- YCB stand-ins. All numbers in mm (shapes.* are unit-agnostic; _mm converts at the end), in the
# ICRA17 press frame relative to the real mesh's vertex centroid, so perturbations rotate about the
# same point; read off slices of shared/ycb/*.ply (top heights, widths, section semi-axes).

def _banana_standin() -> tuple[np.ndarray, np.ndarray]:
    """Curved tube lying flat: a top and a bottom tube along the measured centre line.

    Columns: x, y of the centre line; tube radius (half the planar width); top and bottom heights.
    The two tubes together give the measured 47 mm height with the measured ~42 mm width.
    """
    stations = np.array([
        (-56.0, -72.0, 8.0, 0.0, -14.0), (-54.6, -66.1, 12.5, 3.0, -19.0),
        (-53.2, -56.2, 17.0, 6.6, -25.0),
        (-50.5, -46.6, 19.5, 9.7, -27.6), (-47.6, -37.0, 20.5, 10.9, -30.8),
        (-39.3, -18.8, 21.0, 13.7, -32.4),
        (-17.3, 1.1, 21.0, 14.8, -32.2), (8.9, 15.5, 21.0, 13.7, -32.0),
        (37.7, 23.4, 20.5, 11.3, -31.0),
        (57.5, 25.9, 19.4, 10.8, -29.0), (67.5, 26.5, 18.5, 8.9, -27.6),
        (77.5, 27.0, 16.0, 5.6, -24.7), (82.0, 27.5, 10.5, 0.0, -18.0),
    ])
    x, y, radius, top, bottom = stations.T
    upper = shapes.tube(np.column_stack([x, y, top - radius]), radius, spacing=1.0)
    lower = shapes.tube(np.column_stack([x, y, np.minimum(bottom + radius, top - radius)]), radius,
                        spacing=1.0)
    return _mm(_union(upper, lower))


def _cup_standin() -> tuple[np.ndarray, np.ndarray]:
    """Upright open cup: rounded rim (torus, crest at radius 44.5 mm), tapered wall, bottom disk."""
    center = (0.4, -0.3)
    rim_top, bottom = 36.8, -59.0
    rim = shapes.ring(44.5, 6.5, rim_top - 6.5, center, spacing=1.0)
    wall_heights = np.arange(rim_top - 6.5, bottom + 4.0, -3.0)
    wall_radii = np.interp(wall_heights, [bottom + 4.0, rim_top - 6.5], [42.0, 44.5])
    wall = [shapes.ring(rho, 4.0, z, center, spacing=2.0)
            for rho, z in zip(wall_radii, wall_heights, strict=True)]
    base = shapes.disk(42.0, 4.0, bottom + 4.0, center, spacing=4.0)
    return _mm(_union(rim, *wall, base))


def _drill_standin() -> tuple[np.ndarray, np.ndarray]:
    """Drill on its side: motor body + chuck along y, handle slab, battery block (the top).

    The body is two parallel tubes (its measured top is flatter than one tube); the battery is a
    rounded block with a gently curved ridge on top, peaking near x = 93 mm as measured.
    """
    body_y = np.array([-62.0, -48.0, -30.0, 0.0, 27.0, 42.0, 60.0, 78.0, 82.0])
    # ridge below the battery top
    body_depth = np.array([9.0, 7.0, 5.0, 4.0, 2.5, 3.9, 7.3, 8.7, 9.5])
    top, axis_z = 29.3, 0.4
    body = [shapes.tube(np.column_stack([np.full(len(body_y), axis_x), body_y,
                                         np.full(len(body_y), axis_z)]),
                        top - body_depth - axis_z, spacing=1.0) for axis_x in (-58.0, -49.0)]
    handle = shapes.rounded_box((-36.0, -50.0, -18.0), (66.0, 2.0, 18.5), 14.0, spacing=3.0)
    battery = shapes.rounded_box((70.5, -56.0, -28.4), (110.4, 50.0, top - 6.0), 14.0, spacing=3.0)
    ridge_y = np.linspace(-50.0, 46.0, 9)
    ridge_radius = 20.0
    ridge_z = top - ridge_radius - 4.5 * (ridge_y / 42.0) ** 2
    ridge = shapes.tube(np.column_stack([np.full(len(ridge_y), 93.0), ridge_y, ridge_z]),
                        np.full(len(ridge_y), ridge_radius), spacing=1.0)
    return _mm(_union(*body, handle, battery, ridge))


def _large_clamp_standin() -> tuple[np.ndarray, np.ndarray]:
    """Spring clamp lying flat: handle loop on -x, domed pivot (the top), two jaws towards +x.

    Each lever is a 14 mm tube (measured thickness about 28 mm); the lower jaw slopes down as in
    the real pose. A web fills the handle loop except for its small recess near x = -32 mm.
    """
    def lever(points_xy_top, radius=14.0):
        points = np.asarray(points_xy_top, dtype=np.float64)
        radii = np.full(len(points), radius)
        radii[-1] = 10.0     # the tips taper
        return shapes.tube(np.column_stack([points[:, :2], points[:, 2] - radii]), radii,
                           spacing=1.0)

    upper_handle = lever([(-4.0, 10.0, 19.0), (-24.0, 28.0, 17.0), (-64.0, 24.0, 16.0),
                          (-86.0, 4.0, 18.0)])
    lower_handle = lever([(-4.0, -10.0, 19.0), (-24.0, -34.0, 16.0), (-64.0, -30.0, 16.0),
                          (-86.0, -4.0, 18.0)])
    upper_jaw = lever([(10.0, 14.0, 18.0), (40.0, 44.0, 17.0), (64.0, 62.0, 16.5),
                       (88.0, 76.0, 13.0)])
    lower_jaw = lever([(10.0, -14.0, 15.0), (40.0, -42.0, 11.0), (64.0, -62.0, 8.0),
                       (88.0, -77.0, 5.0)])
    web = shapes.rounded_box((-92.0, -24.0, -13.0), (-44.0, 24.0, 16.0), 12.0, spacing=2.0)
    pivot = shapes.rounded_box((-12.0, -16.0, -10.0), (20.0, 16.0, 21.0), 12.0, spacing=2.0)
    return _mm(_union(upper_handle, lower_handle, upper_jaw, lower_jaw, web, pivot))


def _mustard_upright_standin() -> tuple[np.ndarray, np.ndarray]:
    """Upright mustard bottle: stacked elliptical sections (semi-axes along y and x), cap on top."""
    profile = np.array([   # height, semi-axis y, semi-axis x (mm), from 6 mm slices of mustard.ply
        (-95.0, 38.0, 22.8), (-89.0, 43.0, 27.0), (-83.0, 44.8, 28.0), (-71.0, 44.9, 27.5),
        (-59.0, 43.9, 26.1),
        (-47.0, 40.7, 26.4), (-35.0, 37.2, 26.4), (-29.0, 36.6, 26.2), (-17.0, 39.7, 26.0),
        (-5.0, 42.5, 25.8),
        (7.0, 44.5, 25.6), (19.0, 42.9, 25.1), (25.0, 41.2, 25.4), (31.0, 37.7, 25.8),
        (37.0, 33.1, 26.0),
        (43.0, 27.4, 25.3), (49.0, 22.9, 22.9), (55.0, 21.5, 21.4), (61.0, 19.4, 18.6),
        (67.0, 15.8, 14.6), (73.0, 11.6, 11.3), (79.0, 9.0, 8.5),
    ])
    heights, semi_y, semi_x = profile.T
    return _mm(shapes.elliptic_stack(heights, semi_y, semi_x, (0.0, 2.6), (-96.9, 81.9),
                                     spacing=1.5))


def _mustard_side_standin() -> tuple[np.ndarray, np.ndarray]:
    """The upright stand-in laid down: R_y(3 pi/2) takes the upright pose to the lying one."""
    centers, radii = _mustard_upright_standin()
    return ordered_matmul(centers, _rot_y(3 * math.pi / 2).T), radii


_STANDINS = {
    'banana': _banana_standin, 'cup': _cup_standin, 'drill': _drill_standin,
    'large_clamp': _large_clamp_standin, 'mustard_side': _mustard_side_standin,
    'mustard_up': _mustard_upright_standin,
}


def _check_name(name) -> str:
    if not isinstance(name, str) or name not in CLASS_NAMES:
        raise ValueError(f'unknown object {name!r}; valid ids: {", ".join(CLASS_NAMES)}')
    return name


@functools.lru_cache(maxsize=None)
def _builtin_object(name: str) -> SphereObject:
    """Primitives and stand-ins never change, so build each once (arrays are read-only)."""
    if name in _STANDINS:
        centers, radii = _STANDINS[name]()
        return SphereObject(name, centers, radii, STANDIN_SOURCE)
    if name in BOX_SIZES:
        length, width = BOX_SIZES[name]
        centers, radii = shapes.box_shell(length, width, BOX_SLAB_HEIGHT, BOX_SPHERE_RADIUS)
    elif name in BALL_RADII:
        centers, radii = shapes.ball(BALL_RADII[name])
    else:
        _, diameter, height = CAN_SIZES[name]
        centers, radii = shapes.cylinder_shell(diameter / 2, height, CAN_SPHERE_RADIUS)
    return SphereObject(name, centers, radii, PRIMITIVE_SOURCE)


def _mesh_object(name: str, mesh_dir: str | os.PathLike) -> SphereObject:
    path = find_mesh_file(mesh_dir, YCB_MESH_FILES[name])
    vertices, radius = mesh_spheres(path)
    centers = ordered_matmul(vertices - vertices.mean(axis=0), YCB_POSES[name].T)
    return SphereObject(name, centers, np.full(len(centers), radius),
                        f'ycb-mesh:{Path(path).resolve()}')


def load_object(name: str, mesh_dir: str | os.PathLike | None = None) -> SphereObject:
    """One catalogue object in the press frame.

    Parameters
    ----------
    name : str
        Class id, one of ``CLASS_NAMES``.
    mesh_dir : str or os.PathLike, optional
        Folder with the YCB meshes ``banana``, ``cup``, ``drill``, ``largeclamp``, ``mustard``
        (``.ply``, ``.obj`` or ``.stl``, metres). Used for the six YCB classes only; without it they
        are the built-in stand-ins.

    Returns
    -------
    SphereObject
        ``centers`` (K, 3) and ``radii`` (K,) float64 in metres, read-only; ``source`` is
        ``'primitive'``, ``'ycb-mesh:<resolved path>'`` or ``'ycb-standin (approximation)'``.

    Raises
    ------
    ValueError
        Unknown name (the message lists the valid ids).
    InvalidFileError
        ``mesh_dir`` problems: not a directory, mesh missing, unreadable, empty, non-finite, or not
        in metres.
    """
    name = _check_name(name)
    if mesh_dir is not None and name in YCB_MESH_FILES:
        return _mesh_object(name, mesh_dir)
    return _builtin_object(name)


def load_objects(names=CLASS_NAMES,
                 mesh_dir: str | os.PathLike | None = None) -> list[SphereObject]:
    """``[load_object(n, mesh_dir) for n in names]``; every name is checked before anything
    loads."""
    if isinstance(names, str):
        raise ValueError(f'names must be a sequence of class ids, got the string {names!r}')
    names = [_check_name(n) for n in names]
    return [load_object(n, mesh_dir) for n in names]
