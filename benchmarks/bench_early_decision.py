"""Early decisions on presses in time: accuracy against time since contact onset, decision times.

    .venv/bin/python benchmarks/bench_early_decision.py [--mesh-dir ../shared/ycb] [--seed 0]
                                                        [--out docs/early] [--quick]

Runs ``tactile_experiments.early`` at the operating point of the early-decision issue: the
paper's 16 classes x 360 perturbations, 64 x 64 taxels, SBHE m = 64 (and its m = 16 prefix),
the paper's noise, 1 kHz frames, 10 mm presses over 100 ms (the training speed) and 30 ms,
60 % of the perturbations for training. Writes ``<out>/early.json`` (results + a ``run`` block:
commit, date, load average before / after, wall time, command) and the figures beside it, and
prints one line per configuration.

``results_sha256`` in the JSON hashes everything but the ``run`` block: two runs with the same
seeds (and the same mesh directory path) must print the same hash.
Accuracy numbers and hashes are the point; the wall time is measured on a shared machine.
"""

from __future__ import annotations

import argparse
import datetime
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _loadavg() -> str:
    try:
        return ' '.join(Path('/proc/loadavg').read_text().split()[:3])
    except OSError:
        return '?'


def _commit() -> str:
    try:
        rev = subprocess.run(['git', '-C', str(ROOT), 'rev-parse', '--short', 'HEAD'],
                             capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(['git', '-C', str(ROOT), 'status', '--porcelain', '--', 'src'],
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return '?'
    return rev + ('-dirty' if dirty else '')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--mesh-dir', default=str(ROOT.parent.parent / 'shared' / 'ycb'),
                    help='YCB meshes (default /work/shared/ycb; the built-in stand-ins if absent)')
    ap.add_argument('--seed', type=int, default=0, help='press noise seed')
    ap.add_argument('--split-seed', type=int, default=0)
    ap.add_argument('--phi-seed', type=int, default=0)
    ap.add_argument('--out', default=str(ROOT / 'results' / 'early'))
    ap.add_argument('--quick', action='store_true', help='the tiny test configuration')
    ap.add_argument('--quiet', action='store_true', help='no progress bars')
    args = ap.parse_args(argv)
    from tactile_experiments.early import (
        EarlyConfig,
        quick_config,
        run,
        summary_lines,
        write_outputs,
    )

    mesh = str(Path(args.mesh_dir).resolve()) if Path(args.mesh_dir).is_dir() else None
    over = dict(seed=args.seed, split_seed=args.split_seed, phi_seed=args.phi_seed, mesh_dir=mesh)
    cfg = quick_config(**over) if args.quick else EarlyConfig(**over)
    meta = {'commit': _commit(), 'date': datetime.datetime.now(datetime.timezone.utc).isoformat(
        timespec='seconds'), 'loadavg_start': _loadavg(),
        'command': 'benchmarks/bench_early_decision.py '
                   + ' '.join(sys.argv[1:] if argv is None else argv),
        'mesh_dir': mesh or 'built-in stand-ins'}
    print('loadavg before:', meta['loadavg_start'], '| meshes:', meta['mesh_dir'], flush=True)
    t0 = time.perf_counter()
    results = run(cfg, progress=not args.quiet)
    meta['wall_s'] = round(time.perf_counter() - t0, 1)
    meta['loadavg_end'] = _loadavg()
    results['run'] = meta
    paths = write_outputs(results, args.out)
    print('\n'.join(summary_lines(results)))
    print(f"results_sha256 {results['results_sha256']}; wall {meta['wall_s']} s "
          f"(load {meta['loadavg_start']} -> {meta['loadavg_end']})")
    print('wrote', ', '.join(str(p) for p in paths.values()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
