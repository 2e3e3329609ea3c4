"""Triangle mesh -> union of spheres, the BubbleTouch / ICRA 2017 way.

Every mesh vertex becomes a sphere centre and all spheres share one radius, twice the mean distance
from a vertex to its nearest other vertex (BubbleTouch ``initPLYMeshObject``; fact sheet 2.1).
Faces are not used. Meshes are read with trimesh with ``process=False`` (and ``maintain_order``
for OBJ) so vertices are neither merged, dropped nor reordered. STL is the exception: it stores
every triangle's three corners separately, so each surface point appears several times and the
nearest-neighbour distance would be 0; exact duplicates are merged (first occurrence kept, file
order otherwise preserved).
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np

from tactile_common.core.errors import InvalidFileError

MESH_SUFFIXES = ('.ply', '.obj', '.stl')
# YCB objects are all well under 1 m; a larger extent almost always means millimetre units.
MAX_EXTENT_M = 1.0


def find_mesh_file(mesh_dir: str | os.PathLike, stem: str) -> Path:
    """The first existing ``<mesh_dir>/<stem><suffix>`` for suffix in ``MESH_SUFFIXES``.

    Raises
    ------
    InvalidFileError
        ``mesh_dir`` is not a directory, or holds none of the candidate files (the message names
        the directory and the expected file names).
    """
    directory = Path(mesh_dir)
    if not directory.is_dir():
        raise InvalidFileError(directory, 'mesh_dir is not a directory')
    candidates = [directory / f'{stem}{suffix}' for suffix in MESH_SUFFIXES]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    expected = ', '.join(c.name for c in candidates)
    raise InvalidFileError(directory / f'{stem}.{{ply,obj,stl}}',
                           f'mesh file not found; expected one of {expected}')


def vertex_sphere_radius(vertices: np.ndarray) -> float:
    """Twice the mean nearest-neighbour distance of ``vertices`` ((K, 3) float64, metres; K >=
    2)."""
    from scipy.spatial import cKDTree  # about 0.35 s to import: only mesh objects need it

    distances, _ = cKDTree(vertices).query(vertices, k=2)
    return float(2.0 * distances[:, 1].mean())


@functools.lru_cache(maxsize=32)
def _cached_mesh_spheres(resolved_path: str, mtime_ns: int, size: int) -> tuple[np.ndarray, float]:
    """Load and validate once per file version; the key includes mtime and size so edits reload."""
    import trimesh  # about 0.45 s: paid by the processes that load a mesh, not by every node

    try:
        mesh = trimesh.load(resolved_path, process=False, force='mesh', maintain_order=True)
    except Exception as error:  # trimesh raises many types (ValueError, KeyError, struct.error...)
        raise InvalidFileError(resolved_path, f'cannot be read as a mesh ({type(error).__name__}: '
                                              f'{error})') from error
    vertices = np.array(getattr(mesh, 'vertices', np.empty((0, 3))),
                        dtype=np.float64).reshape(-1, 3)
    if resolved_path.lower().endswith('.stl') and len(vertices):
        _, first = np.unique(vertices, axis=0, return_index=True)
        vertices = vertices[np.sort(first)]
    if len(vertices) < 2:
        raise InvalidFileError(resolved_path,
                               f'mesh has {len(vertices)} vertices; at least 2 are needed')
    bad = ~np.all(np.isfinite(vertices), axis=1)
    if bad.any():
        raise InvalidFileError(resolved_path, f'{int(bad.sum())} vertices are NaN or infinite '
                                              f'(first at index {int(np.argmax(bad))})')
    extent = float(np.max(np.ptp(vertices, axis=0)))
    if extent > MAX_EXTENT_M:
        raise InvalidFileError(resolved_path, f'extent {extent:g} exceeds {MAX_EXTENT_M:g} m; this '
                                              f'looks like millimetres; meshes must be in metres')
    radius = vertex_sphere_radius(vertices)
    if not radius > 0:
        raise InvalidFileError(resolved_path,
                               'all vertices coincide (mean nearest-neighbour distance is 0)')
    vertices.setflags(write=False)
    return vertices, radius


def mesh_spheres(path: str | os.PathLike) -> tuple[np.ndarray, float]:
    """Sphere centres and the common radius of a mesh file (PLY, OBJ or STL, in metres).

    Parameters
    ----------
    path : str or os.PathLike
        Mesh file; its units must be metres.

    Returns
    -------
    vertices : (K, 3) float64 ndarray, read-only
        The vertices in file order, metres, in the mesh's own frame (not centred).
    radius : float
        ``2 * mean nearest-neighbour distance``, metres.

    Raises
    ------
    InvalidFileError
        Missing or unreadable file, fewer than 2 vertices, NaN/Inf vertices, an extent over 1 m
        (millimetre units), or all vertices coincident.
    """
    resolved = Path(path).resolve()
    try:
        stat = resolved.stat()
    except OSError as error:
        raise InvalidFileError(path, f'cannot read mesh file ({error.strerror})') from error
    return _cached_mesh_spheres(str(resolved), stat.st_mtime_ns, stat.st_size)
