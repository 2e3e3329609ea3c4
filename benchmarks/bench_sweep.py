"""Speed-up of the sweep engine on an embedded Dask LocalCluster against a serial run.

One chain-study sweep (the paper's 16 classes, the YCB meshes when ``--mesh-dir`` is given, else
the stand-ins; the dataset simulated once and cached) runs serially in this process
(``workers=0``) and on a LocalCluster of ``--workers`` worker processes, alternating, for
``--rounds`` rounds. Each run's results JSON must equal the serial run's byte for byte (the
benchmark fails otherwise); the wall time includes the cluster's start-up and the scatter of the
dataset, as a user of ``tactile chain-study --workers N`` sees it.

    .venv/bin/python benchmarks/bench_sweep.py --mesh-dir ../shared/ycb --rounds 2 \\
        --out benchmarks/results/sweep.json
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import Recorder, add_out_argument  # noqa: E402


def results_bytes(results: dict) -> bytes:
    return json.dumps(results, indent=1, allow_nan=False).encode()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--mesh-dir', default=None, help='YCB meshes (default: the stand-ins)')
    ap.add_argument('--cache-dir', default='results', help='dataset cache (as tactile reproduce)')
    ap.add_argument('--workers', type=int, default=2, help='LocalCluster worker processes')
    ap.add_argument('--rounds', type=int, default=2, help='serial / cluster pairs (default 2)')
    ap.add_argument('--m', type=int, nargs='+', default=[16, 64, 256], help='measurements')
    ap.add_argument('--bits', type=int, nargs='+', default=[4, 8], help='ADC bits')
    ap.add_argument('--sigma-y', type=float, nargs='+', default=[0.005], help='noise, N')
    ap.add_argument('--splits', type=int, default=5, help='splits per setting')
    add_out_argument(ap, 'sweep')
    args = ap.parse_args(argv)

    from tactile_experiments import chain_study as cs
    from tactile_experiments.cli import sweep_args

    rec = Recorder('bench_sweep', args)
    ds_args = argparse.Namespace(dataset=None, seed=0, mesh_dir=args.mesh_dir, catalogue=None,
                                 cache_dir=args.cache_dir, quiet=True)
    dataset, source = sweep_args.load_dataset(ds_args)
    data = cs.study_data(dataset)
    cfg = cs.StudyConfig(m_values=tuple(args.m), bits=tuple(args.bits), fit_bits=None,
                         full_scales=('fit',), sigma_y=tuple(args.sigma_y), n_splits=args.splits)
    n_tasks = len(cs.study_tasks(cfg))
    walls = {'serial': [], f'LocalCluster({args.workers})': []}
    task_sums = {k: [] for k in walls}
    want = None
    for r in range(args.rounds):
        for label, workers in (('serial', 0), (f'LocalCluster({args.workers})', args.workers)):
            t0 = time.perf_counter()
            results, run = cs.run_study(data, cfg, workers=workers, progress=False)
            walls[label].append(time.perf_counter() - t0)
            task_sums[label].append(float(sum(run.task_seconds)))
            got = results_bytes(results)
            if want is None:
                want = got
            elif got != want:
                raise SystemExit(f'bench_sweep: {label} results differ from the serial bytes')
            print(f'round {r + 1}: {label}: {walls[label][-1]:.1f} s wall, {n_tasks} tasks, '
                  f'{task_sums[label][-1]:.1f} task-s', file=sys.stderr)
    medians = {k: statistics.median(v) for k, v in walls.items()}
    cluster = f'LocalCluster({args.workers})'
    numbers = {'dataset': source, 'tasks': n_tasks, 'results_bytes': len(want),
               'byte_identical': True, 'wall_s': walls, 'task_seconds_sum': task_sums,
               'median_wall_s': medians,
               'speedup_median': medians['serial'] / medians[cluster]}
    rec.save(numbers)
    print(f'{n_tasks} tasks: serial {medians["serial"]:.1f} s, {cluster} {medians[cluster]:.1f} s '
          f'(medians of {args.rounds}), speed-up {numbers["speedup_median"]:.2f}x, '
          'results byte-identical')
    return 0


if __name__ == '__main__':
    sys.exit(main())
