"""One-frame DAGSVM prediction (what classifier_node does per message), against baselines, same run.

    .venv/bin/python benchmarks/bench_classifier.py [--repeat 7] [--number 20000]

Rows: ``DAGSVM.predict`` on one (1, m) float64 / float32 frame (the one evaluator, folded weights
cached at fit); the bare ``W @ x + b`` matrix-vector product it cannot beat (floor); and, when git
can show it, the previous ``DAGSVM.predict`` (commit BEFORE, numba DAG loop, folded weights and the
pair table rebuilt on every call). 16 classes (120 pairs), m = 16, 64, 1024. Medians of
``--repeat`` runs, microseconds per frame; prints /proc/loadavg (the machine is shared).
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tempfile
import timeit
from pathlib import Path

import numpy as np

from tactile_classify.core.dagsvm import DAGSVM

from benchlib import Recorder, add_out_argument

ROOT = Path(__file__).resolve().parents[1]
BEFORE = 'd5e37bd'         # the last commit with the numba SMO / old evaluator
OLD_PATH = 'src/tactile_classify/tactile_classify/core/dagsvm.py'


def load_old_module():
    """The previous dagsvm.py from git history, as a module (None if git cannot show it)."""
    try:
        src = subprocess.run(['git', '-C', str(ROOT), 'show', f'{BEFORE}:{OLD_PATH}'],
                             capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    path = Path(tempfile.mkdtemp()) / 'old_dagsvm.py'
    path.write_text(src)
    spec = importlib.util.spec_from_file_location('old_dagsvm', path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def median_us(fn, number, repeat):
    return float(np.median(timeit.repeat(fn, number=number, repeat=repeat))) / number * 1e6


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeat', type=int, default=7)
    ap.add_argument('--number', type=int, default=20000)
    add_out_argument(ap, 'bench_classifier')
    args = ap.parse_args()
    rec = Recorder('bench_classifier', args)
    rows = {}
    print('loadavg:', Path('/proc/loadavg').read_text().strip())
    old = load_old_module()
    rng = np.random.default_rng(0)
    print('| m | DAGSVM.predict, 1 frame f64 | f32 | W @ x + b floor | previous predict (git '
          f'{BEFORE}) | previous / now |')
    print('|---|---|---|---|---|---|')
    for m in (16, 64, 1024):
        X = rng.random((640, m)) * 0.01
        y = np.repeat(np.arange(16), 40)
        model = DAGSVM(C=1e4).fit(X, y)
        x64 = X[:1].copy()
        x32 = x64.astype(np.float32)
        W, b, x = model._W, model._b, x64[0]
        now = median_us(lambda: model.predict(x64), args.number, args.repeat)
        now32 = median_us(lambda: model.predict(x32), args.number, args.repeat)
        floor = median_us(lambda: W @ x + b, args.number, args.repeat)
        if old is not None:
            om = old.DAGSVM(C=1.0, standardize=False)
            om.classes_, om.pairs_ = model.classes_, model.pairs_
            om.coef_, om.intercept_ = model.coef_, model.intercept_
            om.mean_, om.scale_, om.n_features_in_ = model.mean_, model.scale_, m
            assert om.predict(X).tolist() == model.predict(X).tolist()
            om.predict(x64)                           # numba compile outside the timing
            prev = median_us(lambda: om.predict(x64), args.number // 4, args.repeat)
            prev_s, ratio = f'{prev:.2f}', f'{prev / now:.1f}x'
        else:
            prev_s = ratio = 'n/a (no git history)'
        print(f'| {m} | {now:.2f} | {now32:.2f} | {floor:.2f} | {prev_s} | {ratio} |')
        rows[str(m)] = {'predict_us': now, 'predict_f32_us': now32, 'gemv_floor_us': floor,
                        'previous_predict_us': prev if old is not None else None}
    print('loadavg:', Path('/proc/loadavg').read_text().strip())
    rec.save({'unit': 'microseconds per one-frame predict, medians', 'previous_commit': BEFORE,
              'by_m': rows})
    return 0


if __name__ == '__main__':
    sys.exit(main())
