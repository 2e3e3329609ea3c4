"""The ICRA 2017 classification datasets: perturbation grid, noise, coarse arrays.

Each observation is one press (10 mm by default) of one object under one pose perturbation,
simulated separately for every array resolution (N x N taxels over the same 256 mm square, pitch
256/N mm, taxel radius pitch/2), kept noiseless (``clean``) and with the paper's sensor noise
(``raw``: + N(0, sigma) per taxel reading, then clipped to the taxel range).
"""

from __future__ import annotations

import contextlib
import numbers
from dataclasses import dataclass, field

import numba
import numpy as np
from tqdm import tqdm

from tactile_common.core.images import block_average  # noqa: F401  (re-exported: part of the dataset API)
from tactile_sim.core.contact import (
    ARRAY_SIZE,
    PRESS_DEPTH,
    TRAVEL,
    press_batch,
    press_sequence,
)
from tactile_sim.core.spheres import SphereObject

__all__ = ['RESOLUTIONS', 'DATASET_VERSION', 'ICRA17_DEPTHS', 'TactileDataset', 'perturbation_grid',
           'generate_dataset', 'add_noise', 'block_average', 'press_sequence',
           'scaled_press_depths']

RESOLUTIONS = (64, 32, 16, 8, 4, 2, 1)
DATASET_VERSION = 1
# ICRA17.m frames: 100 steps of 0.1 mm (dt 0.01 s at 0.01 m/s); the last one is the observation.
ICRA17_DEPTHS = np.arange(1, 101) / 10_000.0


def scaled_press_depths(resolutions=RESOLUTIONS, depth: float = PRESS_DEPTH,
                        reference_side: int = 64, travel: float = TRAVEL) -> dict[int, float]:
    """Press depth proportional to the taxel pitch (an ablation of the paper's single 10 mm).

    Args:
        resolutions: array sides N (pitch 0.256/N m).
        depth: the depth on the ``reference_side`` array, metres.
        travel: the taxel travel, metres: no press may exceed it, so depths are capped there.
    Returns:
        {N: min(depth * reference_side / N, travel)} in metres (64: 10 mm, 32 and coarser: 20 mm).
    """
    return {int(n): float(min(depth * reference_side / int(n), travel)) for n in resolutions}


def perturbation_grid() -> np.ndarray:
    """The paper's 360 pose perturbations.

    Returns:
        ``(360, 3)`` float64 ``(dx_mm, dy_mm, rot_deg)``: offsets 0..10 mm step 2 along x and y,
        rotations 0..45 deg step 5 about the array normal; order dx outer, dy, rot inner.
    """
    dx, dy, rot = np.meshgrid(np.arange(0.0, 11.0, 2.0), np.arange(0.0, 11.0, 2.0),
                              np.arange(0.0, 46.0, 5.0), indexing='ij')
    return np.column_stack([dx.ravel(), dy.ravel(), rot.ravel()])


@dataclass
class TactileDataset:
    """Observations in object-major order (label order), then perturbation order.

    Attributes:
        class_names: class ids; ``labels`` index into it.
        labels: ``(K,)`` int64.
        poses: ``(K, 3)`` float64 ``(dx_mm, dy_mm, rot_deg)``.
        perturbation: ``(K,)`` int64 index into ``perturbation_grid()`` (or into the custom pose
            list when ``meta['perturbation_grid']`` is false).
        raw: ``N -> (K, N, N)`` float32 newtons, noisy and clipped (the paper's "raw signal").
        clean: ``N -> (K, N, N)`` float32 newtons, noiseless.
        meta: JSON-serialisable settings (seed, press_depth, noise_sigma, force_range, mesh_dir,
            sources, version, ...).
    """

    class_names: tuple[str, ...]
    labels: np.ndarray
    poses: np.ndarray
    perturbation: np.ndarray
    raw: dict[int, np.ndarray]
    clean: dict[int, np.ndarray]
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.class_names = tuple(str(c) for c in self.class_names)
        self.labels = np.asarray(self.labels, dtype=np.int64)
        self.poses = np.asarray(self.poses, dtype=np.float64)
        self.perturbation = np.asarray(self.perturbation, dtype=np.int64)
        k = self.labels.shape[0]
        if (self.labels.shape != (k,) or self.poses.shape != (k, 3)
            or self.perturbation.shape != (k,)):
            raise ValueError(f'inconsistent observation arrays: labels {self.labels.shape}, '
                             f'poses {self.poses.shape}, perturbation {self.perturbation.shape}')
        if k and (self.labels.min() < 0 or self.labels.max() >= len(self.class_names)):
            raise ValueError(f'labels must lie in [0, {len(self.class_names)}), '
                             f'got range [{self.labels.min()}, {self.labels.max()}]')
        if set(self.raw) != set(self.clean):
            raise ValueError(f'raw and clean resolutions differ: {sorted(self.raw)} vs '
                             f'{sorted(self.clean)}')
        for images in (self.raw, self.clean):
            for n, a in images.items():
                if a.dtype != np.float32 or a.shape != (k, n, n):
                    raise ValueError(f'resolution {n}: images must be float32 ({k}, {n}, {n}), '
                                     f'got {a.dtype} {a.shape}')

    def __len__(self) -> int:
        return int(self.labels.shape[0])

    @property
    def resolutions(self) -> tuple[int, ...]:
        """Array sides present, finest first."""
        return tuple(sorted(self.raw, reverse=True))


def add_noise(clean: np.ndarray, sigma: float, force_range, rng: np.random.Generator) -> np.ndarray:
    """Sensor noise of the paper: ``clip(clean + N(0, sigma), lo, hi)`` per taxel reading.

    Args:
        clean: float array of forces, newtons (any shape).
        sigma: noise standard deviation, newtons, >= 0.
        force_range: ``(lo, hi)`` taxel range, newtons.
        rng: the generator to draw from (float64 normals, one per element, C order).

    Returns:
        float32 array of ``clean``'s shape.
    """
    lo, hi = _check_range(force_range)
    if (isinstance(sigma, bool) or not isinstance(sigma, numbers.Real) or not np.isfinite(sigma)
            or sigma < 0):
        raise ValueError(f'noise sigma must be a finite number >= 0 N, got {sigma!r}')
    c = np.asarray(clean, dtype=np.float64)
    return np.clip(c + rng.normal(0.0, float(sigma), size=c.shape), lo, hi).astype(np.float32)


def _check_range(force_range) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in force_range)
    except (TypeError, ValueError):
        raise ValueError(f'force_range must be (lo, hi) newtons, got {force_range!r}') from None
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise ValueError(f'force_range must be finite with lo < hi, got {force_range!r}')
    return lo, hi


def _check_resolutions(resolutions) -> tuple[int, ...]:
    res = tuple(resolutions)
    if not res:
        raise ValueError('resolutions must not be empty')
    for n in res:
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
            raise ValueError(f'resolutions must be integers >= 1, got {n!r}')
    if len(set(res)) != len(res):
        raise ValueError(f'resolutions contain duplicates: {res!r}')
    return tuple(int(n) for n in res)


def _resolve_perturbations(perturbations) -> tuple[np.ndarray, np.ndarray, bool]:
    """-> (poses (P, 3) mm/deg, perturbation indices (P,), indices refer to the grid?)."""
    grid = perturbation_grid()
    if perturbations is None:
        return grid, np.arange(len(grid), dtype=np.int64), True
    p = np.asarray(perturbations)
    if p.ndim == 1 and p.size and np.issubdtype(p.dtype, np.integer):
        if p.min() < 0 or p.max() >= len(grid):
            raise ValueError(f'perturbation indices must lie in [0, {len(grid)}), got '
                             f'{p.min()}..{p.max()}')
        return grid[p], p.astype(np.int64), True
    if p.ndim == 2 and p.shape[1] == 3 and p.shape[0] and np.isfinite(p.astype(np.float64)).all():
        return p.astype(np.float64), np.arange(p.shape[0], dtype=np.int64), False
    raise ValueError('perturbations must be None, a non-empty 1-D array of indices into '
                     'perturbation_grid(), or finite (P, 3) poses (dx_mm, dy_mm, rot_deg); got '
                     f'shape {p.shape} dtype {p.dtype}')


def _resolve_objects(objects, mesh_dir) -> list[SphereObject]:
    if objects is None or isinstance(objects, (str, SphereObject)):
        if objects is None:
            from tactile_sim.core.objects import CLASS_NAMES
            objects = CLASS_NAMES
        else:
            objects = [objects]
    resolved = []
    for o in objects:
        if isinstance(o, SphereObject):
            resolved.append(o)
        elif isinstance(o, str):
            # Imported here so this module works without the catalogue (custom SphereObjects).
            from tactile_sim.core.objects import load_object
            resolved.append(load_object(o, mesh_dir))
        else:
            raise ValueError(f'objects must be class ids or SphereObject instances, got {o!r}')
    if not resolved:
        raise ValueError('objects must not be empty')
    names = [o.name for o in resolved]
    if len(set(names)) != len(names):
        raise ValueError(f'object names must be unique, got {names!r}')
    return resolved


@contextlib.contextmanager
def _numba_threads(workers):
    if workers is None:
        yield
        return
    limit = numba.config.NUMBA_NUM_THREADS
    if isinstance(workers, bool) or not isinstance(workers,
                                                   numbers.Integral) or not 1 <= workers <= limit:
        raise ValueError(f'workers must be an integer in [1, {limit}], got {workers!r}')
    before = numba.get_num_threads()
    numba.set_num_threads(int(workers))
    try:
        yield
    finally:
        numba.set_num_threads(before)


def generate_dataset(objects=None, resolutions=RESOLUTIONS, *, press_depth=PRESS_DEPTH,
                     noise_sigma: float = 0.001, force_range=(0.0, TRAVEL), seed: int = 0,
                     mesh_dir=None,
                     perturbations=None, workers: int | None = None, progress: bool = True,
                     taxel_radius: float | None = None) -> TactileDataset:
    """Simulate every (object, perturbation) press at every resolution, noiseless and noisy.

    Args:
        objects: class ids (loaded with ``tactile_sim.core.objects.load_object(name, mesh_dir)``)
            and/or ``SphereObject`` instances; labels follow this order. ``None`` = ``CLASS_NAMES``.
        resolutions: array sides N, each simulated as its own array (pitch 0.256/N m, R = pitch/2).
        press_depth: metres (the paper: 10 mm), one for every array, or a mapping {N: metres} with
            an entry per resolution (an ablation, e.g. :func:`scaled_press_depths`; recorded in
            ``meta['press_depth']`` as {"N": metres}). noise_sigma: newtons per taxel reading.
        force_range: ``(lo, hi)`` newtons, the taxel range noisy readings are clipped to.
        seed: noise seed (int >= 0); resolution N draws from child ``N`` of ``SeedSequence(seed)``
            (``spawn_key=(N,)``), so the noise does not depend on worker count or on which other
            resolutions are generated.
        mesh_dir: directory with the YCB ``.ply`` meshes (``None``: the catalogue's default).
        perturbations: ``None`` (all 360 of :func:`perturbation_grid`), 1-D indices into it, or
            custom ``(P, 3)`` poses (dx_mm, dy_mm, rot_deg).
        workers: numba threads for the press kernel (``None``: numba's default, all cores).
        progress: show a tqdm bar on stderr.
        taxel_radius: taxel sphere radius for every resolution, metres (``None``: pitch / 2, the
            default reading of the paper; 0.002 = the 64 x 64 array's spheres on every array, an
            ablation recorded in ``meta['taxel_radius']``).

    Returns:
        :class:`TactileDataset` with ``K = len(objects) * P`` observations.
    """
    res = _check_resolutions(resolutions)
    lo, hi = _check_range(force_range)
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f'seed must be an integer >= 0, got {seed!r}')
    if isinstance(press_depth, dict):
        missing = [n for n in res if n not in press_depth]
        if missing:
            raise ValueError(f'press_depth mapping has no depth for resolution(s) {missing}')
        depths = {n: float(press_depth[n]) for n in res}
        depth_meta = {str(n): depths[n] for n in res}
    else:
        depths = {n: float(press_depth) for n in res}
        depth_meta = float(press_depth)
    poses, pert_index, on_grid = _resolve_perturbations(perturbations)
    objs = _resolve_objects(objects, mesh_dir)
    n_obj, n_pose = len(objs), len(poses)
    k = n_obj * n_pose
    clean = {n: np.empty((k, n, n), dtype=np.float32) for n in res}
    with _numba_threads(workers), tqdm(total=k * len(res), unit='press', disable=not progress,
                                       desc='simulating') as bar:
        for i, obj in enumerate(objs):
            for n in res:
                clean[n][i * n_pose:(i + 1) * n_pose] = press_batch(obj, poses, n, depths[n],
                                                                    taxel_radius=taxel_radius)
                bar.update(n_pose)
    raw = {n: add_noise(clean[n], noise_sigma, (lo, hi),
                        np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(n,))))
           for n in res}
    meta = {
        'version': DATASET_VERSION,
        'seed': int(seed),
        'press_depth': depth_meta,
        'noise_sigma': float(noise_sigma),
        'force_range': [lo, hi],
        'array_size': ARRAY_SIZE,
        'travel': TRAVEL,
        'stiffness': 1.0,
        'resolutions': list(res),
        'mesh_dir': None if mesh_dir is None else str(mesh_dir),
        'sources': {o.name: o.source for o in objs},
        'n_spheres': {o.name: int(o.radii.shape[0]) for o in objs},
        'perturbation_grid': on_grid,
    }
    if taxel_radius is not None:        # only when set: default datasets keep their meta (and hash)
        meta['taxel_radius'] = float(taxel_radius)
    return TactileDataset(
        class_names=tuple(o.name for o in objs),
        labels=np.repeat(np.arange(n_obj, dtype=np.int64), n_pose),
        poses=np.tile(poses, (n_obj, 1)),
        perturbation=np.tile(pert_index, n_obj),
        raw=raw,
        clean=clean,
        meta=meta,
    )
