"""Command-line pieces shared by the sweep verbs (``chain-study``, ``design``, ``reproduce``):
the dataset options, the executor options and the provenance of a run."""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import time
from pathlib import Path


def add_dataset_args(p: argparse.ArgumentParser) -> None:
    p.add_argument('--dataset', default=None, metavar='BAG', help='dataset bag (tactile generate)')
    p.add_argument('--seed', type=int, default=0, help='dataset noise seed when generating')
    p.add_argument('--mesh-dir', default=None,
                   help='YCB meshes for generating (default: built-in stand-ins)')
    p.add_argument('--catalogue', default=None, metavar='YAML',
                   help="object catalogue to simulate (default: the paper's 16 classes)")
    p.add_argument('--cache-dir', default='results', metavar='DIR',
                   help='a simulated dataset is cached in DIR/cache/ (the same cache as '
                        'tactile reproduce --out DIR; default results)')


def add_executor_args(p: argparse.ArgumentParser, default_workers: int,
                      threads: bool = False) -> None:
    """--workers, --scheduler, --quiet; ``threads``: --workers are threads of this process
    (they share the dataset) unless --processes."""
    workers = ('worker threads of this process, which share the dataset; 0 = serial'
               if threads else
               'worker processes of an embedded Dask LocalCluster (scheduler on 127.0.0.1, no '
               'dashboard); 0 = serial in this process')
    p.add_argument('--workers', type=int, default=default_workers, metavar='N',
                   help=f'{workers} (default {default_workers})')
    if threads:
        p.add_argument('--processes', action='store_true',
                       help='--workers are the processes of an embedded Dask LocalCluster '
                            '(scheduler on 127.0.0.1, no dashboard), each with a copy of the '
                            'dataset')
    p.add_argument('--scheduler', default=None, metavar='ADDRESS',
                   help="run on an existing Dask cluster, e.g. tcp://127.0.0.1:8786 (its workers "
                        'need these packages installed); overrides --workers')
    p.add_argument('--quiet', action='store_true', help='no progress bar')


def check_executor_args(p: argparse.ArgumentParser, args) -> None:
    if args.workers < 0:
        p.error(f'--workers must be >= 0, got {args.workers}')
    if args.scheduler is not None and '://' not in args.scheduler:
        p.error(f"--scheduler must be an address like tcp://127.0.0.1:8786, got {args.scheduler!r}")


def load_dataset(args):
    """-> (dataset, description); simulates and caches like ``tactile reproduce``."""
    from tactile_experiments.cli.reproduce import load_or_generate

    ns = argparse.Namespace(dataset=args.dataset, seed=args.seed, mesh_dir=args.mesh_dir,
                            catalogue=args.catalogue, out=args.cache_dir, quiet=args.quiet,
                            taxel_radius_mm=None, press_depth_scaled=False)
    return load_or_generate(ns)


def loadavg() -> str:
    try:
        return ' '.join(Path('/proc/loadavg').read_text().split()[:3])
    except OSError:
        return '?'


def commit() -> str:
    """The code's git commit (+ '-dirty' if src/ has uncommitted changes), or '?'."""
    import subprocess
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(['git', '-C', str(here), 'rev-parse', '--short', 'HEAD'],
                             capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(['git', '-C', str(here), 'status', '--porcelain', '--',
                                str(here.parents[2])],
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return '?'
    return rev + ('-dirty' if dirty else '')


def start_meta() -> dict:
    """What a run records before it starts: the code's commit and the load average."""
    return {'commit': commit(), 'loadavg': loadavg()}


def run_meta(prog: str, argv, run, start: dict, source: str) -> dict:
    """Provenance of a sweep run (kept out of the byte-identical results file); ``start`` is
    :func:`start_meta` taken before the run."""
    secs = run.task_seconds
    return {'command': f'tactile {prog} ' + ' '.join(sys.argv[1:] if argv is None else argv),
            'commit': start['commit'],
            'date': datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%dT%H:%M:%SZ'),
            'loadavg': f"{start['loadavg']} → {loadavg()}", 'executor': run.executor,
            'n_workers': run.n_workers, 'tasks': len(secs), 'wall_s': run.wall_seconds,
            'task_seconds_sum': float(sum(secs)), 'task_seconds_max': float(max(secs or [0.0])),
            'dataset': source,
            'note': 'wall time on a shared machine (nice 10); noisy, re-measure before quoting'}


def write_json(obj, path: Path) -> Path:
    path.write_text(json.dumps(obj, indent=1, allow_nan=False) + '\n', encoding='utf-8')
    return path


def now() -> float:
    return time.perf_counter()
