"""End-to-end ``reproduce`` time per stage, and libsvm against the former in-house SMO, same run.

    .venv/bin/python benchmarks/bench_reproduce.py [--mesh-dir ../shared/ycb]
                                                   [--full [--comparisons]]
                                                   [--solvers libsvm smo] [--splits 3]

Simulates the paper's dataset once (timed: the simulation stage), then runs ``reproduce``'s
experiments with each solver and prints the stage times (Gram matrices, C search, final fits, test
predictions, comparisons, figures) and the wall time, with /proc/loadavg before and after.

``smo`` swaps ``fit_with_validation`` for the previous implementation (numba SMO, warm-started
along the C grid; taken from git commit BEFORE) on the same relative C grid, the same early
stopping and no standardisation, so only the solver differs. The in-house SMO would stay only if
it made the whole run >= 1.5x faster.

Without ``--full`` a representative subset is run (the training-size figure's five features at
60 / 3 / 1 % and the signal-size cells at 60 / 3 %, ``--splits`` splits, no comparisons): the
cells that dominate the full run's time.
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchlib import Recorder, add_out_argument

ROOT = Path(__file__).resolve().parents[1]
BEFORE = 'd5e37bd'
OLD_PATH = 'src/tactile_classify/tactile_classify/core/dagsvm.py'


def load_old_dagsvm():
    src = subprocess.run(['git', '-C', str(ROOT), 'show', f'{BEFORE}:{OLD_PATH}'],
                         capture_output=True, text=True, check=True).stdout
    path = Path(tempfile.mkdtemp()) / 'old_dagsvm.py'
    path.write_text(src)
    spec = importlib.util.spec_from_file_location('old_dagsvm', path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def smo_fit_with_validation(old):
    """The old fit_with_validation behind the new signature (relative C grid, stage timings)."""

    def fit(X_dev, y_dev, X_val, y_val, C_grid, *, standardize=False, tol=1e-3, max_iter=-1,
            patience=None, gram=None, timings=None, relative_C=True, info=None):
        t0 = time.perf_counter()
        Xd = np.asarray(X_dev, float)
        unit = 1.0 / float(np.mean(np.einsum('ij,ij->i', Xd, Xd))) if relative_C else 1.0
        model, best_C, val = old.fit_with_validation(
            X_dev, y_dev, X_val, y_val, np.asarray(C_grid) * unit, standardize=standardize,
            tol=tol, max_iter=5_000, patience=patience)      # 5,000: the old reproduce's cap
        if timings is not None:       # the old code does not split search / final: all 'search'
            timings['search'] = timings.get('search', 0.0) + time.perf_counter() - t0
        if info is not None:
            Ca = np.asarray(C_grid) * unit
            info.update(C_unit=unit, C_values=Ca.tolist(), saturation_C=0.0, saturated=False,
                        best_on_edge='low' if best_C == Ca.min() else
                        'high' if best_C == Ca.max() else None)
        return model, best_C, val
    return fit


def subset_config(n_splits):
    from tactile_experiments.reproduce import Config
    return Config(n_splits=n_splits, training_sizes=(60, 3, 1), extra_features=(),
                  method_features=(), methods=(), std_cells=())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--mesh-dir', default=str(ROOT.parent / 'shared' / 'ycb'),
                    help='YCB meshes (default ../shared/ycb; the built-in stand-ins if absent)')
    ap.add_argument('--full', action='store_true', help='the full default reproduce')
    ap.add_argument('--comparisons', action='store_true',
                    help='with --full: also the ovr / rbf / std comparisons (reproduce '
                         '--comparisons)')
    ap.add_argument('--solvers', nargs='+', default=['libsvm', 'smo'], choices=['libsvm', 'smo'])
    ap.add_argument('--splits', type=int, default=3, help='splits of the subset run')
    ap.add_argument('--outputs', default=None, help='write the outputs (figures, results) here')
    ap.add_argument('--workers', type=int, default=2,
                    help="worker threads, as tactile reproduce's default (0 = serial)")
    add_out_argument(ap, 'bench_reproduce')
    args = ap.parse_args()
    rec = Recorder('bench_reproduce', args)
    numbers = {}
    from tactile_experiments import reproduce
    from tactile_experiments.report import write_outputs
    from tactile_sim.core.dataset import generate_dataset

    mesh = args.mesh_dir if Path(args.mesh_dir).is_dir() else None
    print('loadavg before:', Path('/proc/loadavg').read_text().strip())
    t0 = time.perf_counter()
    ds = generate_dataset(seed=0, mesh_dir=mesh, progress=False)
    t_sim = time.perf_counter() - t0
    print(f'simulation: {t_sim:.1f} s ({len(ds)} observations, meshes: {mesh or "stand-ins"})')
    from dataclasses import replace
    cfg = (reproduce.Config(comparisons=args.comparisons) if args.full
           else subset_config(args.splits))
    original = reproduce.fit_with_validation
    walls = {}
    for solver in args.solvers:
        reproduce.fit_with_validation = (smo_fit_with_validation(load_old_dagsvm())
                                         if solver == 'smo' else original)
        try:
            t0 = time.perf_counter()
            res = reproduce.run(ds, replace(cfg, workers=args.workers), progress=False)
            t_run = time.perf_counter() - t0
        finally:
            reproduce.fit_with_validation = original
        t0 = time.perf_counter()
        out = Path(args.outputs or tempfile.mkdtemp()) / solver
        write_outputs(res, out)
        t_fig = time.perf_counter() - t0
        walls[solver] = t_sim + t_run + t_fig
        st = res['stage_seconds']
        what = ('full' + (' with comparisons' if args.comparisons else '')) if args.full else \
            f'subset, {cfg.n_splits} splits'
        print(f'\n## {solver} ({what})')
        print('| stage | seconds |\n|---|---|')
        print(f'| simulation | {t_sim:.1f} |')
        for k in ('features', 'gram', 'search', 'final', 'test', 'baselines'):
            if k in st:
                print(f'| {k} (summed over the feature jobs) | {st[k]:.1f} |')
        print(f'| figures + tables | {t_fig:.1f} |')
        print(f'| experiments, wall | {t_run:.1f} |')
        print(f'| **end to end, wall** | **{walls[solver]:.1f}** |')
        acc = {(c['feature'], c['train_pct']): c['accuracy']['mean'] for c in res['cells']
               if c['method'] == 'dagsvm'}
        print('accuracy raw:64 / sbhe:16 / raw:4 at 3%: ' + ' / '.join(
            f"{100 * acc.get((k, 3), float('nan')):.1f}" for k in ('raw:64', 'sbhe:16', 'raw:4')))
        print('loadavg:', Path('/proc/loadavg').read_text().strip())
        numbers[solver] = {'run': what, 'simulation_s': t_sim, 'experiments_wall_s': t_run,
                           'figures_s': t_fig, 'end_to_end_s': walls[solver],
                           'stage_seconds': {k: st[k] for k in st}, 'executor': res['executor']}
    rec.save(numbers)
    if {'libsvm', 'smo'} <= set(walls):
        print(f"\nend to end: smo {walls['smo']:.1f} s, libsvm {walls['libsvm']:.1f} s: "
              f"libsvm / smo = {walls['libsvm'] / walls['smo']:.2f} (SMO kept only if this is >= "
              "1.5)")
    return 0


if __name__ == '__main__':
    sys.exit(main())
