"""Simulator speed: JIT warm-up, one 64 x 64 drill press, the full paper dataset, its bag.

Run:  .venv/bin/python benchmarks/bench_simulator.py [--mesh-dir ../shared/ycb] [--repeats 3]

Prints medians; the baseline (a plain vectorised-numpy press over all taxels x spheres) is measured
in the same run. Timings on a shared machine are noisy: compare ratios, rerun before quoting.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tactile_sim.core.contact import ARRAY_SIZE, press, press_batch
from tactile_sim.core.dataset import generate_dataset, perturbation_grid
from tactile_sim.core.objects import CLASS_NAMES, load_objects
from tactile_sim.io.dataset_bag import read_dataset_bag, write_dataset_bag

from benchlib import Recorder, add_out_argument

# the real YCB meshes where the project's shared folder has them (beside the checkout)
DEFAULT_MESH_DIR = str(Path(__file__).resolve().parents[2] / 'shared' / 'ycb')
WARMUP_SNIPPET = """
import time
t = time.perf_counter()
from tactile_sim.core.contact import press, press_batch
from tactile_sim.core.spheres import SphereObject
press([[0.0, 0.0, 0.0]], [0.01], 8)
press_batch(SphereObject('s', [[0.0, 0.0, 0.0]], [0.01]), [[0, 0, 0], [2, 0, 5]], 8)
print(time.perf_counter() - t)
"""


def numpy_press(centers, radii, n, depth, travel=0.020, chunk=256):
    """Baseline: the same rule as every taxel against every sphere, numpy-vectorised in chunks."""
    pitch = ARRAY_SIZE / n
    half = pitch / 2
    idx = np.arange(n) - (n - 1) / 2
    x = np.broadcast_to(idx[None, :] * pitch, (n, n)).ravel()
    y = np.broadcast_to(-idx[:, None] * pitch, (n, n)).ravel()
    g = np.full(n * n, -np.inf)
    for s in range(0, len(radii), chunk):
        c, a = centers[s:s + chunk], radii[s:s + chunk, None] + half
        rho2 = (x - c[:, :1]) ** 2 + (y - c[:, 1:2]) ** 2
        ok = rho2 < a * a
        h = np.where(ok, c[:, 2:3] + np.sqrt(np.where(ok, a * a - rho2, 0.0)), -np.inf)
        g = np.maximum(g, h.max(axis=0))
    top = np.max(centers[:, 2] + radii)
    return np.clip(depth - (top + half - g), 0.0, travel).reshape(n, n).astype(np.float32)


def warmup_seconds(cache_dir: str) -> float:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, '-c', WARMUP_SNIPPET], env=env, check=True,
                         capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


def timed(fn, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times)), times, result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--mesh-dir',
                    default=DEFAULT_MESH_DIR if Path(DEFAULT_MESH_DIR).is_dir() else None)
    ap.add_argument('--repeats', type=int, default=3, help='full-dataset runs (median reported)')
    ap.add_argument('--press-repeats', type=int, default=500)
    add_out_argument(ap, 'bench_simulator')
    args = ap.parse_args()
    rec = Recorder('bench_simulator', args)
    res = {}
    print(f'python {sys.version.split()[0]}, numpy {np.__version__}, cores {os.cpu_count()}, '
          f'mesh_dir {args.mesh_dir}')

    with tempfile.TemporaryDirectory() as cache:
        cold = warmup_seconds(cache)
        cached = warmup_seconds(cache)
    print(f'JIT warm-up (new process: import + first press + first batch): cold compile '
          f'{cold:.2f} s, with numba cache {cached:.2f} s')
    res['warmup_cold_s'], res['warmup_cached_s'] = cold, cached

    t = time.perf_counter()
    objects = load_objects(CLASS_NAMES, mesh_dir=args.mesh_dir)
    print(f'loading the 16 objects (meshes -> spheres): {time.perf_counter() - t:.2f} s')
    drill = objects[CLASS_NAMES.index('drill')]
    print(f'drill: {len(drill.radii)} spheres, source {drill.source}')
    press(drill.centers, drill.radii, 64)            # warm this process
    per_press, _, img = timed(lambda: press(drill.centers, drill.radii, 64), args.press_repeats)
    base_reps = 5
    per_base, _, ref = timed(lambda: numpy_press(drill.centers, drill.radii, 64, 0.010), base_reps)
    assert np.allclose(img, ref, atol=1e-8), 'kernel and baseline disagree'
    print(f'single 64x64 drill press: median {per_press * 1e3:.3f} ms over {args.press_repeats} '
          f'repeats; numpy baseline median {per_base * 1e3:.1f} ms over {base_reps} repeats; '
          f'speed-up x{per_base / per_press:.0f}')
    res['drill'] = {'spheres': int(len(drill.radii)), 'source': drill.source,
                    'press_ms': per_press * 1e3, 'press_repeats': args.press_repeats,
                    'numpy_baseline_ms': per_base * 1e3}
    # spheres that can touch at 10 mm
    keep = drill.centers[:, 2] + drill.radii > drill.top() - 0.010
    per_filt, _, ref2 = timed(lambda: numpy_press(drill.centers[keep], drill.radii[keep], 64,
                                                  0.010), base_reps)
    assert np.allclose(img, ref2, atol=1e-8), 'kernel and filtered baseline disagree'
    print(f'  numpy baseline on the {keep.sum()} reachable spheres only: median '
          f'{per_filt * 1e3:.1f} ms, speed-up x{per_filt / per_press:.0f}')
    poses = perturbation_grid()
    per_batch, _, _ = timed(lambda: press_batch(drill, poses, 64), 5)
    print(f'drill 360 poses at 64x64 (press_batch, parallel): median {per_batch:.3f} s '
          f'= {per_batch / 360 * 1e3:.3f} ms/press')

    def full(workers=None):
        return generate_dataset(objects, progress=False, workers=workers)

    med, runs, ds = timed(full, args.repeats)
    presses = len(ds) * len(ds.resolutions)
    print(f'full dataset ({len(ds.class_names)} objects x 360 poses x {len(ds.resolutions)} '
          f'resolutions = {presses} presses, simulation + noise): median {med:.2f} s of '
          f'{[round(t, 2) for t in runs]}, {presses / med:.0f} presses/s')
    one, _, _ = timed(lambda: full(workers=1), 1)
    print(f'full dataset with workers=1: {one:.2f} s (parallel speed-up x{one / med:.2f})')
    res['dataset'] = {'presses': presses, 'median_s': med, 'runs_s': runs, 'one_worker_s': one,
                      'press_batch_drill_360_s': per_batch}
    base_poses = 3
    t = time.perf_counter()
    for pose in poses[:base_poses]:
        moved = drill.transformed(pose[0] * 1e-3, pose[1] * 1e-3, np.deg2rad(pose[2]))
        numpy_press(moved.centers, moved.radii, 64, 0.010)
    base_per = (time.perf_counter() - t) / base_poses
    print(f'numpy baseline extrapolated to {presses} presses at the 64x64 drill cost: '
          f'{base_per * presses:.0f} s (x{base_per * presses / med:.0f} the measured dataset time)')

    out = Path(tempfile.mkdtemp(prefix='bench_bag_'))
    try:
        t = time.perf_counter()
        bag = write_dataset_bag(ds, out / 'icra17')
        write_s = time.perf_counter() - t
        size = sum(f.stat().st_size for f in bag.iterdir())
        load, loads, back = timed(lambda: read_dataset_bag(bag), 3)
        load64, _, _ = timed(lambda: read_dataset_bag(bag, resolutions=[64]), 3)
        assert back.raw[64].tobytes() == ds.raw[64].tobytes()
        print(f'bag: write {write_s:.2f} s, {size / 1e6:.1f} MB; full load median {load:.2f} s of '
              f'{[round(x, 2) for x in loads]}; load 64x64 only median {load64:.2f} s')
        res['bag'] = {'write_s': write_s, 'mb': size / 1e6, 'load_s': load, 'load_64_s': load64}
    finally:
        shutil.rmtree(out, ignore_errors=True)
    rec.save(res)


if __name__ == '__main__':
    main()
