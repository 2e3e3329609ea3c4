"""SBHE apply / adjoint time per frame and per batch, vs a dense matrix product, same run.

    .venv/bin/python benchmarks/bench_sbhe.py [--batch 256] [--repeat 5]
                                              [--out benchmarks/results/bench_sbhe.json]

Prints medians (microseconds) of ``--repeat`` timing runs on a shared machine (noisy), and the
dense/fast ratio. The dense baseline is ``Phi @ x`` / ``X @ Phi.T`` with ``Phi = op.to_dense()``
(float64, BLAS), built outside the timed region.
"""

from __future__ import annotations

import argparse
import timeit

import numpy as np

from tactile_cs.core.sbhe import make_operator

from benchlib import Recorder, add_out_argument

MS = (1024, 256, 64, 16, 4, 1, 1365)


def median_us(fn, number, repeat):
    return float(np.median(timeit.repeat(fn, number=number, repeat=repeat))) / number * 1e6


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--batch', type=int, default=256)
    ap.add_argument('--repeat', type=int, default=5)
    add_out_argument(ap, 'bench_sbhe')
    args = ap.parse_args()
    rec = Recorder('bench_sbhe', args)
    rows = {}
    rng = np.random.default_rng(0)
    x = rng.random(4096)
    xs = rng.random((args.batch, 4096))
    print('# n = 4096, B = 32, float64; microseconds, medians; shared 2-core machine (noisy)')
    print(f'| m | apply 1 frame | dense 1 frame | ratio | apply batch/frame (k={args.batch}) | '
          'dense batch/frame | ratio | adjoint 1 frame | dense adjoint 1 frame | ratio | '
          'adjoint batch/frame | dense adjoint batch/frame | ratio |')
    print('|---' * 13 + '|')
    for m in MS:
        op = make_operator('sbhe', m=m, seed=0)
        d = op.to_dense()
        y = op.apply(x)
        ys = op.apply(xs)
        cells = []
        for fast, dense, number in (
                (lambda: op.apply(x), lambda: d @ x, 200),
                (lambda: op.apply(xs), lambda: xs @ d.T, 3),
                (lambda: op.adjoint(y), lambda: d.T @ y, 200),
                (lambda: op.adjoint(ys), lambda: ys @ d, 3)):
            per = 1 if number > 3 else args.batch
            tf = median_us(fast, number, args.repeat) / per
            td = median_us(dense, number, args.repeat) / per
            cells += [f'{tf:.2f}', f'{td:.2f}', f'{td / tf:.1f}x']
            rows.setdefault(str(m), []).append({'fast_us': tf, 'dense_us': td})
        print(f'| {m} | ' + ' | '.join(cells) + ' |')
    rec.save({'unit': 'microseconds per frame, medians', 'columns': [
        'apply 1 frame', f'apply batch of {args.batch}', 'adjoint 1 frame',
        f'adjoint batch of {args.batch}'], 'by_m': rows})


if __name__ == '__main__':
    main()
