"""What every benchmark records beside its numbers, and where: benchmarks/results/<name>.json.

Each run of a benchmark with ``--out`` appends one run to its results file (commit, date, CPU,
load average before and after, versions, the arguments and the numbers), so a file holds the
runs the docs quote (two, on a quiet machine). ``scripts/update_speed_docs.py`` writes the
README's speed table from these files; nothing there is typed by hand.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / 'results'
#: runs kept per results file (the newest last)
KEEP_RUNS = 2


def _commit() -> str:
    root = Path(__file__).resolve().parents[1]
    try:
        rev = subprocess.run(['git', 'rev-parse', '--short=12', 'HEAD'], cwd=root,
                             capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no', '--',
                                'src'], cwd=root, capture_output=True, text=True,
                               timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return 'unknown'
    return rev + ('+dirty-src' if dirty else '') if rev else 'unknown'


def _cpu_model() -> str:
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or 'unknown'


def machine() -> dict:
    """Commit, date, CPU, cores, load average and versions, for a run's record."""
    import numpy as np
    return {'commit': _commit(),
            'date': _dt.datetime.now(_dt.timezone.utc).isoformat(timespec='seconds'),
            'cpu': _cpu_model(), 'cores': os.cpu_count(),
            'python': sys.version.split()[0], 'numpy': np.__version__,
            'loadavg_before': [round(x, 2) for x in os.getloadavg()]}


class Recorder:
    """``rec = Recorder('bench_sbhe', args)`` at the start; ``rec.save(numbers)`` at the end
    appends the run to ``--out`` (no-op without it) and returns the record."""

    def __init__(self, name: str, args=None, out: str | os.PathLike | None = None):
        self.name = name
        self.out = Path(out) if out else (Path(args.out) if getattr(args, 'out', None) else None)
        self.args = {k: v for k, v in vars(args).items() if k != 'out'} if args else {}
        self.run = machine()

    def save(self, numbers: dict) -> dict:
        run = dict(self.run, loadavg_after=[round(x, 2) for x in os.getloadavg()],
                   args=_jsonable(self.args), results=_jsonable(numbers))
        if self.out is not None:
            old = json.loads(self.out.read_text()) if self.out.exists() else {}
            runs = (old.get('runs', []) + [run])[-KEEP_RUNS:]
            self.out.parent.mkdir(parents=True, exist_ok=True)
            self.out.write_text(json.dumps({'benchmark': self.name, 'runs': runs}, indent=1,
                                           sort_keys=False) + '\n')
            print(f'# results appended to {self.out}', file=sys.stderr)
        return run


def add_out_argument(parser, name: str) -> None:
    """``--out FILE`` (default: none; the committed file is benchmarks/results/<name>.json)."""
    parser.add_argument('--out', default=None, metavar='JSON',
                        help=f'append this run to a results file (the docs quote '
                             f'benchmarks/results/{name}.json)')


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if hasattr(value, 'item') and callable(value.item):     # numpy scalar
        return value.item()
    return value
