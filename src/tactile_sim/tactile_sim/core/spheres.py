"""Union-of-spheres rigid objects, the geometry BubbleTouch presses taxels against."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tactile_common.core.exact import ordered_matmul


@dataclass(frozen=True)
class SphereObject:
    """A rigid object approximated as a union of spheres.

    Attributes:
        name: class id (one of ``tactile_sim.core.objects.CLASS_NAMES`` for catalogue objects).
        centers: ``(K, 3)`` float64 sphere centres in metres, in the press frame: z up, the pressed
            face on top, origin at the centring point (vertex centroid for meshes, geometric centre
            for primitives). Perturbations rotate about this origin's z axis.
        radii: ``(K,)`` float64 sphere radii in metres.
        source: where the geometry came from, e.g. ``'primitive'``, ``'ycb-mesh:/path/drill.ply'``,
            ``'ycb-standin (approximation)'``.
    """

    name: str
    centers: np.ndarray
    radii: np.ndarray
    source: str = 'primitive'

    def __post_init__(self):
        centers = np.ascontiguousarray(self.centers, dtype=np.float64)
        radii = np.ascontiguousarray(self.radii, dtype=np.float64)
        if centers.ndim != 2 or centers.shape[1] != 3:
            raise ValueError(f'{self.name}: sphere centres must have shape (K, 3), got '
                             f'{centers.shape}')
        if radii.shape != (centers.shape[0],):
            raise ValueError(f'{self.name}: radii must have shape ({centers.shape[0]},), got '
                             f'{radii.shape}')
        if centers.shape[0] == 0:
            raise ValueError(f'{self.name}: object has no spheres')
        if not (np.all(np.isfinite(centers)) and np.all(np.isfinite(radii))):
            raise ValueError(f'{self.name}: sphere centres or radii contain NaN or Inf')
        if np.any(radii <= 0):
            raise ValueError(f'{self.name}: sphere radii must be positive')
        centers.setflags(write=False)
        radii.setflags(write=False)
        object.__setattr__(self, 'centers', centers)
        object.__setattr__(self, 'radii', radii)

    def top(self) -> float:
        """Height of the highest sphere surface, metres."""
        return float(np.max(self.centers[:, 2] + self.radii))

    def transformed(self, dx_m: float, dy_m: float, rot_rad: float) -> 'SphereObject':
        """The object rotated by ``rot_rad`` about its origin's z axis, then moved by (dx, dy)
        metres."""
        c, s = math.cos(rot_rad), math.sin(rot_rad)
        xy = ordered_matmul(self.centers[:, :2], np.array([[c, s], [-s, c]]))
        moved = np.column_stack([xy[:, 0] + dx_m, xy[:, 1] + dy_m, self.centers[:, 2]])
        return SphereObject(self.name, moved, self.radii, self.source)
