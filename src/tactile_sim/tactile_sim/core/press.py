"""Presses in time: approach, contact onset, deepening, hold, release, frame by frame.

A :class:`PressProfile` says how the array moves: it comes down at the press speed, its rest
taxels reach the object's top ``T`` at ``t = 0`` (press depth ``p = 0``), it presses on to the
final ``depth`` over ``press_s`` seconds, holds, and goes back up over ``release_s``. Sampled at a
frame rate it gives a :class:`PressSchedule`: per-frame time, depth and phase.

The first taxel touches when ``p`` reaches the pose's **contact-onset depth**, the smallest
clearance ``T + R - g_j`` over the taxels (``contact.contact_onset_depth``; 0 only when a taxel
centre lies right above the object's highest point). Its time is the **contact onset**; frame
times since contact onset are what an early decision is measured in. Every frame is the BubbleTouch
rule at that instant's depth (``contact.forces_at_depths``, byte-equal to ``press_batch`` at that
depth), plus the paper's sensor noise (``dataset.add_noise``).

Within a frame the depth is taken as constant: the measurements of one frame see the same
instant (at 1 kHz and 10 mm / 100 ms the array moves 0.1 mm per frame, a tenth of the noise sigma).

:func:`generate_press_dataset` simulates objects x perturbations as such sequences; a
``transform`` (e.g. a measurement operator's ``apply``) stores each frame as features instead of
images, which keeps 5,760 presses x 200 frames in memory (m = 64: 300 MB as float32).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from tactile_sim.core.contact import (
    PRESS_DEPTH,
    TRAVEL,
    contact_onset_depth,
    forces_at_depths,
    press_clearance,
)

__all__ = ['PHASES', 'PressProfile', 'PressSchedule', 'PressDataset', 'press_schedule',
           'generate_press_dataset', 'press_noise_rng']

#: phase codes of :attr:`PressSchedule.phases` (int8): index into this tuple
PHASES = ('approach', 'press', 'hold', 'release')
APPROACH, PRESS, HOLD, RELEASE = range(4)
SHAPES = ('linear', 'smooth')
# frame boundaries are compared with this slack (s): 100 frames of 1 ms end at 0.1 s exactly
_T_EPS = 1e-12


def _check_duration(name: str, value, positive: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) \
            or value < 0 or (positive and value == 0):
        bound = '> 0' if positive else '>= 0'
        raise ValueError(f'{name} must be a finite number of seconds {bound}, got {value!r}')
    return float(value)


@dataclass(frozen=True)
class PressProfile:
    """How the array moves through one press.

    Attributes:
        depth: final press depth past the object's top, metres, ``0 < depth <= travel``
            (the paper: 10 mm).
        press_s: seconds from ``p = 0`` to ``depth``.
        hold_s: seconds at ``depth``.
        release_s: seconds from ``depth`` back to ``p = 0``.
        approach_s: seconds before ``p = 0`` (the array above the object, frames of noise only).
        shape: ``'linear'`` (constant speed, as the paper's 0.01 m/s) or ``'smooth'`` (minimum
            jerk, ``p = depth (10 s^3 - 15 s^4 + 6 s^5)``, ``s = t / press_s``; release mirrored).
    """

    depth: float = PRESS_DEPTH
    press_s: float = 0.100
    hold_s: float = 0.020
    release_s: float = 0.020
    approach_s: float = 0.010
    shape: str = 'linear'

    def __post_init__(self):
        d = self.depth
        if isinstance(d, bool) or not isinstance(d, numbers.Real) or not math.isfinite(d) \
                or not 0 < d <= TRAVEL:
            raise ValueError(f'depth must be in (0, {TRAVEL}] m, got {d!r}')
        _check_duration('press_s', self.press_s, True)
        for name in ('hold_s', 'release_s', 'approach_s'):
            _check_duration(name, getattr(self, name), False)
        if self.shape not in SHAPES:
            raise ValueError(f'shape must be one of {SHAPES}, got {self.shape!r}')

    @property
    def duration(self) -> float:
        """Seconds from the first approach frame to the end of the release."""
        return self.approach_s + self.press_s + self.hold_s + self.release_s

    def _ramp(self, s: np.ndarray) -> np.ndarray:
        s = np.clip(s, 0.0, 1.0)
        if self.shape == 'linear':
            return s
        return s ** 3 * (10.0 + s * (-15.0 + 6.0 * s))

    def depth_at(self, t) -> np.ndarray:
        """Press depth (m) at times ``t`` (s, 0 = the rest layer at the object's top).

        Before 0 the array is above the object at the mean press speed (negative depth); after
        the release it stays at 0.
        """
        t = np.asarray(t, dtype=np.float64)
        speed = self.depth / self.press_s
        t_hold, t_rel = self.press_s, self.press_s + self.hold_s
        p = np.where(t < 0, speed * t, self.depth * self._ramp(t / self.press_s))
        if self.release_s > 0:
            back = self.depth * (1.0 - self._ramp((t - t_rel) / self.release_s))
        else:
            back = np.zeros_like(t)
        return np.where(t >= t_rel + _T_EPS, back, np.where(t >= t_hold, self.depth, p))

    def phase_at(self, t) -> np.ndarray:
        """Phase codes (int8, index into :data:`PHASES`) at times ``t`` (s)."""
        t = np.asarray(t, dtype=np.float64)
        edges = np.array([0.0, self.press_s, self.press_s + self.hold_s]) - _T_EPS
        return np.searchsorted(edges, t, side='right').astype(np.int8)

    def time_at_depth(self, depth) -> np.ndarray:
        """First time (s) the press reaches ``depth`` (m) while deepening.

        Args:
            depth: array of depths; ``<= 0`` -> 0 (touching from the start), ``> self.depth`` ->
                ``+inf`` (never reached).
        Returns:
            float64 array of ``depth``'s shape.
        """
        d = np.asarray(depth, dtype=np.float64)
        s = np.clip(d / self.depth, 0.0, 1.0)
        if self.shape == 'smooth':
            # the minimum-jerk ramp is monotone on [0, 1]: bisection to double precision
            lo, hi = np.zeros_like(s), np.ones_like(s)
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                below = self._ramp(mid) < s
                lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
            s = hi
        t = s * self.press_s
        return np.where(d > self.depth, np.inf, np.where(d <= 0, 0.0, t))


@dataclass(frozen=True)
class PressSchedule:
    """A profile sampled at a frame rate.

    Attributes:
        profile: the :class:`PressProfile`.
        rate_hz: frames per second.
        times: ``(F,)`` float64 frame times, s (0 = the rest layer at the object's top).
        depths: ``(F,)`` float64 press depth at each frame, m (negative while approaching).
        phases: ``(F,)`` int8 phase codes (:data:`PHASES`).
    """

    profile: PressProfile
    rate_hz: float
    times: np.ndarray = field(repr=False)
    depths: np.ndarray = field(repr=False)
    phases: np.ndarray = field(repr=False)

    def __len__(self) -> int:
        return int(self.times.shape[0])

    def onset_time(self, onset_depth) -> np.ndarray:
        """Contact-onset time(s), s, for contact-onset depth(s) in metres (``+inf``: no contact)."""
        return self.profile.time_at_depth(onset_depth)


def press_schedule(profile: PressProfile, rate_hz: float = 1000.0) -> PressSchedule:
    """Sample a press profile: frame ``f`` at ``t_f = f / rate_hz - approach_s``.

    Frames run from ``-approach_s`` up to (not including) the end of the release; at 1 kHz and
    the default profile that is 150 frames, frame 10 at ``t = 0``.

    Args:
        profile: the :class:`PressProfile`.
        rate_hz: frames per second, > 0.
    Returns:
        :class:`PressSchedule`.
    """
    if not isinstance(profile, PressProfile):
        raise ValueError(f'profile must be a PressProfile, got {type(profile).__name__}')
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, numbers.Real) \
            or not math.isfinite(rate_hz) or rate_hz <= 0:
        raise ValueError(f'rate_hz must be a positive number, got {rate_hz!r}')
    n = max(1, int(math.ceil(profile.duration * rate_hz - 1e-9)))
    times = np.arange(n, dtype=np.float64) / float(rate_hz) - profile.approach_s
    for a in (times,):
        a.setflags(write=False)
    depths = profile.depth_at(times)
    phases = profile.phase_at(times)
    depths.setflags(write=False)
    phases.setflags(write=False)
    return PressSchedule(profile, float(rate_hz), times, depths, phases)


def press_noise_rng(seed: int, object_index: int, perturbation_index: int) -> np.random.Generator:
    """The noise generator of one press: ``SeedSequence(seed, spawn_key=(object, perturbation))``,
    so a press's noise does not depend on which other presses are simulated or in what order."""
    key = (int(object_index), int(perturbation_index))
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=key))


@dataclass
class PressDataset:
    """Press sequences, press-major: press ``s`` is object ``labels[s]`` under ``poses[s]``.

    Attributes:
        class_names: class ids; ``labels`` index into it.
        labels: ``(S,)`` int64.
        poses: ``(S, 3)`` float64 (dx mm, dy mm, rot deg).
        perturbation: ``(S,)`` int64 index into the perturbation list (``meta['perturbation_grid']``
            says whether that is ``dataset.perturbation_grid()``).
        onset_depth: ``(S,)`` float64 contact-onset depth, m (``+inf``: the press never touches).
        schedule: the shared :class:`PressSchedule` (F frames).
        frames: ``(S, F, D)`` noisy frames: flattened ``N x N`` images (row-major, newtons) or the
            ``transform``'s features.
        meta: JSON-ready settings (seed, noise, profile, rate, n_side, transform, ...).
    """

    class_names: tuple[str, ...]
    labels: np.ndarray
    poses: np.ndarray
    perturbation: np.ndarray
    onset_depth: np.ndarray
    schedule: PressSchedule
    frames: np.ndarray
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.class_names = tuple(str(c) for c in self.class_names)
        self.labels = np.asarray(self.labels, dtype=np.int64)
        self.poses = np.asarray(self.poses, dtype=np.float64)
        self.perturbation = np.asarray(self.perturbation, dtype=np.int64)
        self.onset_depth = np.asarray(self.onset_depth, dtype=np.float64)
        s, f = self.labels.shape[0], len(self.schedule)
        if self.poses.shape != (s, 3) or self.perturbation.shape != (s,) \
                or self.onset_depth.shape != (s,):
            raise ValueError(f'inconsistent press arrays: labels {self.labels.shape}, poses '
                             f'{self.poses.shape}, perturbation {self.perturbation.shape}, '
                             f'onset_depth {self.onset_depth.shape}')
        if self.frames.ndim != 3 or self.frames.shape[:2] != (s, f):
            raise ValueError(f'frames must have shape ({s}, {f}, D), got {self.frames.shape}')

    def __len__(self) -> int:
        return int(self.labels.shape[0])

    @property
    def onset_time(self) -> np.ndarray:
        """``(S,)`` float64 contact-onset time of each press, s (schedule time)."""
        return self.schedule.onset_time(self.onset_depth)

    @property
    def time_since_onset(self) -> np.ndarray:
        """``(S, F)`` float64 frame time since the press's contact onset, s (negative before)."""
        return self.schedule.times[None, :] - self.onset_time[:, None]

    @property
    def depth_since_onset(self) -> np.ndarray:
        """``(S, F)`` float64 press depth past the contact onset, m (the deepest taxel's
        deformation; negative before the onset)."""
        return self.schedule.depths[None, :] - self.onset_depth[:, None]

    def subset(self, presses) -> 'PressDataset':
        """The presses at ``presses`` (indices or a boolean mask), same schedule and meta."""
        idx = np.arange(len(self))[presses]
        return PressDataset(self.class_names, self.labels[idx], self.poses[idx],
                            self.perturbation[idx], self.onset_depth[idx], self.schedule,
                            self.frames[idx], dict(self.meta))


def generate_press_dataset(objects=None, schedule: PressSchedule | None = None, *, n_side: int = 64,
                           perturbations=None, noise_sigma: float = 0.001,
                           force_range=(0.0, TRAVEL), seed: int = 0, mesh_dir=None,
                           transform=None, transform_name: str | None = None,
                           workers: int | None = None, progress: bool = True) -> PressDataset:
    """Simulate every (object, perturbation) as a press sequence with the paper's noise.

    Args:
        objects: class ids and/or ``SphereObject`` instances (as ``generate_dataset``); ``None`` =
            the 16 classes.
        schedule: the frames to simulate (default ``press_schedule(PressProfile(), 1000.0)``).
        n_side: taxels per side (pitch 0.256/N m).
        perturbations: ``None`` (the 360 of ``perturbation_grid()``), indices into it, or
            ``(P, 3)`` poses.
        noise_sigma: newtons per taxel reading; force_range: ``(lo, hi)`` newtons (clip).
        seed: noise seed (int >= 0); press (object i, perturbation j) draws from
            :func:`press_noise_rng` ``(seed, i, j)``: float64 normals for its ``(F, N, N)``
            frames in C order, through ``dataset.add_noise``.
        mesh_dir: YCB meshes (``None``: the built-in stand-ins).
        transform: optional ``callable((F, N*N) float32 newtons) -> (F, D)`` applied to the
            noisy frames of each press (e.g. a measurement operator's ``apply``); ``None`` keeps
            the flattened images (D = N * N).
        transform_name: recorded in ``meta['transform']`` (e.g. the operator's fingerprint).
        workers: numba threads for the contact kernel. progress: tqdm bar on stderr.

    Returns:
        :class:`PressDataset` with ``S = len(objects) * P`` presses of ``len(schedule)`` frames.
    """
    from tactile_sim.core.dataset import (
        _check_range,
        _numba_threads,
        _resolve_objects,
        _resolve_perturbations,
        add_noise,
    )

    schedule = press_schedule(PressProfile(), 1000.0) if schedule is None else schedule
    if not isinstance(schedule, PressSchedule):
        raise ValueError(f'schedule must be a PressSchedule, got {type(schedule).__name__}')
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f'seed must be an integer >= 0, got {seed!r}')
    lo, hi = _check_range(force_range)
    poses, pert_index, on_grid = _resolve_perturbations(perturbations)
    objs = _resolve_objects(objects, mesh_dir)
    n_obj, n_pose, n_frames = len(objs), len(poses), len(schedule)
    max_depth = float(max(0.0, schedule.depths.max()))
    frames = None
    onset = np.empty(n_obj * n_pose)
    with _numba_threads(workers), tqdm(total=n_obj * n_pose, unit='press', disable=not progress,
                                       desc='simulating presses') as bar:
        for i, obj in enumerate(objs):
            clear = press_clearance(obj, n_side, poses, max_depth=max(max_depth, 1e-9))
            onset[i * n_pose:(i + 1) * n_pose] = contact_onset_depth(clear)
            for j in range(n_pose):
                clean = forces_at_depths(clear[j], schedule.depths)
                noisy = add_noise(clean, noise_sigma, (lo, hi),
                                  press_noise_rng(seed, i, int(pert_index[j])))
                flat = noisy.reshape(n_frames, -1)
                out = flat if transform is None else np.asarray(transform(flat))
                if out.ndim != 2 or out.shape[0] != n_frames:
                    raise ValueError(f'transform must return ({n_frames}, D) features, '
                                     f'got {out.shape}')
                if frames is None:
                    frames = np.empty((n_obj * n_pose, n_frames, out.shape[1]), dtype=out.dtype)
                frames[i * n_pose + j] = out
                bar.update(1)
    prof = schedule.profile
    meta = {
        'kind': 'press_sequences',
        'seed': int(seed),
        'noise_sigma': float(noise_sigma),
        'force_range': [lo, hi],
        'n_side': int(n_side),
        'rate_hz': schedule.rate_hz,
        'profile': {'depth': prof.depth, 'press_s': prof.press_s, 'hold_s': prof.hold_s,
                    'release_s': prof.release_s, 'approach_s': prof.approach_s,
                    'shape': prof.shape},
        'n_frames': n_frames,
        'transform': transform_name if transform is not None else 'image',
        'mesh_dir': None if mesh_dir is None else str(mesh_dir),
        'sources': {o.name: o.source for o in objs},
        'perturbation_grid': on_grid,
    }
    return PressDataset(
        class_names=tuple(o.name for o in objs),
        labels=np.repeat(np.arange(n_obj, dtype=np.int64), n_pose),
        poses=np.tile(poses, (n_obj, 1)),
        perturbation=np.tile(pert_index, n_obj),
        onset_depth=onset,
        schedule=schedule,
        frames=frames,
        meta=meta,
    )
