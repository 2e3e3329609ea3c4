"""Recovery speed and error: our FISTA vs PyLops ``fista`` and ``spgl1.spg_bpdn``, same frames.

Frames: simulator press sequences (``tactile_sim.core.contact.press_sequence``), 64 x 64, depths
0.1 .. 10 mm in 0.1 mm steps, raw = clip(clean + N(0, 0.001^2), 0, 0.02) (the paper's noise).
Objects come from ``tactile_sim.core.objects.load_object``; if that module is not available the
script presses a single-sphere ball (volleyball-sized, R = 0.105 m) through the same contact rule
and says so. y = Phi @ raw with SBHE (B = 32), m = 1024 and 1365.

Printed per object and m: frames/s of our solver cold (one frame at a time), batched and
warm-started over the press sequence; median relative L2 error vs the clean image; the raw
read-out's error; the fraction of frames where the recovery is closer to the truth than raw; the
same for the baselines on a subset of frames, and time ratios measured in this run. Timings on a
shared machine are noisy: they are medians of ``--repeat`` runs.

    .venv/bin/python benchmarks/bench_recovery.py [--sweep] [--objects drill volleyball]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import time

import numpy as np
import pylops
import spgl1
from pylops.optimization.sparsity import fista as pylops_fista

from tactile_cs.core.recovery import DEFAULT_LAM_SCALE, WaveletRecovery
from tactile_cs.core.sbhe import make_operator
from tactile_sim.core.contact import press_sequence
from tactile_sim.core.dataset import add_noise
from tactile_sim.core.spheres import SphereObject

from benchlib import Recorder, add_out_argument

SIGMA = 0.001
FORCE_RANGE = (0.0, 0.02)
DEPTHS = np.round(np.arange(1, 101) * 1e-4, 6)           # 0.1 .. 10 mm


def load_frames(names, seed):
    """{label: (clean (100, 4096), raw (100, 4096))} float64, plus a note on the source."""
    try:
        from tactile_sim.core.objects import load_object
        objects = [(name, load_object(name)) for name in names]
        note = 'simulator: tactile_sim objects + contact.press_sequence'
    except ImportError:
        ball = SphereObject('ball_r105mm', np.zeros((1, 3)), np.array([0.105]))
        objects = [(ball.name, ball)]
        note = ('FALLBACK: tactile_sim.core.objects not available; single-sphere ball through '
                'contact.press_sequence')
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    frames = {}
    for label, obj in objects:
        clean = press_sequence(obj, 64, DEPTHS).astype(np.float64)
        raw = add_noise(clean, SIGMA, FORCE_RANGE, rng).astype(np.float64)
        frames[f'{label} ({getattr(obj, "source", "")})'] = (clean.reshape(len(DEPTHS), -1),
                                                             raw.reshape(len(DEPTHS), -1))
    return frames, note


def rel_errors(x, clean):
    x = x.reshape(clean.shape)
    return np.linalg.norm(x - clean, axis=1) / np.linalg.norm(clean, axis=1)


def timed(fn, repeat):
    """(median seconds, last result) over ``repeat`` calls."""
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--objects', nargs='+', default=['drill', 'volleyball'])
    ap.add_argument('--ms', nargs='+', type=int, default=[1365, 1024])
    ap.add_argument('--repeat', type=int, default=3)
    ap.add_argument('--baseline-frames', type=int, default=20,
                    help='evenly spaced frames solved by the (slow) baselines')
    ap.add_argument('--sweep', action='store_true', help='lambda / band / clip sweep only')
    ap.add_argument('--warm-tol', type=float, default=3e-3,
                    help='looser stopping tolerance for an extra warm-started row')
    ap.add_argument('--seed', type=int, default=0)
    add_out_argument(ap, 'bench_recovery')
    args = ap.parse_args()
    recorder = Recorder('bench_recovery', args)
    table = []

    frames, note = load_frames(args.objects, args.seed)
    print(f'# frames: {note}; {len(DEPTHS)} depths 0.1..10 mm; noise sigma {SIGMA} N clipped to '
          f'{FORCE_RANGE}; Phi = SBHE B=32 seed {args.seed}')
    print('# timings: medians over repeats on a shared 2-core machine (noisy)')
    if args.sweep:
        sweep(frames, args)
        return
    for label, (clean, raw) in frames.items():
        keep = np.linalg.norm(clean, axis=1) > 0
        clean, raw = clean[keep], raw[keep]
        raw_err = rel_errors(raw, clean)
        sub = np.unique(np.linspace(0, len(clean) - 1, args.baseline_frames).round().astype(int))
        print(f'\n## {label}: {len(clean)} frames with contact; raw read-out median rel. error '
              f'{np.median(raw_err):.4f}')
        print(f'raw read-out rel. error at 10 mm: {raw_err[-1]:.4f}')
        print('| m | method | frames/s | median iters | median rel err vs clean | '
              'rel err at 10 mm | closer to clean than raw | time ratio vs ours (cold) |')
        print('|---|---|---|---|---|---|---|---|')
        for m in args.ms:
            op = make_operator('sbhe', m=m, seed=args.seed)
            ys = op.apply(raw)
            rec = WaveletRecovery(op)
            t_cold, x_cold = timed(lambda: np.stack([rec.recover(y) for y in ys]), args.repeat)
            t_batch, x_batch = timed(lambda: rec.recover_batch(ys), args.repeat)
            it_cold = np.median(rec.n_iter_)      # per-frame iterations: same as cold singles
            t_warm, x_warm = timed(lambda: rec.recover_sequence(ys), args.repeat)
            it_warm = np.median(rec.n_iter_)
            loose = WaveletRecovery(op, tol=args.warm_tol)
            t_loose, x_loose = timed(lambda: loose.recover_sequence(ys), args.repeat)
            it_loose = np.median(loose.n_iter_)
            per_cold = t_cold / len(ys)
            e_cold = rel_errors(x_cold, clean)
            rows = [('ours FISTA cold (1 frame/call)', t_cold / len(ys), it_cold, e_cold),
                    ('ours FISTA batched', t_batch / len(ys), it_cold, rel_errors(x_batch, clean)),
                    ('ours FISTA warm-started sequence', t_warm / len(ys), it_warm,
                     rel_errors(x_warm, clean)),
                    (f'ours FISTA warm-started sequence, tol={args.warm_tol:g}',
                     t_loose / len(ys), it_loose, rel_errors(x_loose, clean))]
            bp = op.adjoint(ys)
            rows.append(('back-projection Phi^T y', float('nan'), 0, rel_errors(bp, clean)))
            # Baselines on the subset; ours on the same subset for a like-for-like error.
            t_pl, x_pl = timed(lambda: pylops_baseline(op, ys[sub], rec.lam, rec.tol), 1)
            t_sp, x_sp = timed(lambda: spgl1_baseline(op, ys[sub]), 1)
            rows.append((f'ours cold, errors on the baselines\' {len(sub)} frames', per_cold,
                         it_cold, e_cold[sub]))
            rows.append(('PyLops fista (FunctionOperator * DWT2D.H, alpha=1, same lambda)',
                         t_pl / len(sub), 'n/a', rel_errors(x_pl, clean[sub])))
            rows.append(('spgl1.spg_bpdn (same operator, sigma = sqrt(m/2) * 0.001)',
                         t_sp / len(sub), 'n/a', rel_errors(x_sp, clean[sub])))
            raw_sub = {len(e_cold): raw_err, len(sub): raw_err[sub]}
            for name, per_frame, iters, err in rows:
                fps = f'{1 / per_frame:.0f}' if np.isfinite(per_frame) else '-'
                ratio = f'{per_frame / per_cold:.1f}x' if np.isfinite(per_frame) else '-'
                closer = np.mean(err < raw_sub[len(err)])
                print(f'| {m} | {name} | {fps} | {iters} | {np.median(err):.4f} | '
                      f'{err[-1]:.4f} | {100 * closer:.0f}% | {ratio} |')
                table.append({'object': label, 'm': m, 'method': name,
                              'frames_per_s': 1 / per_frame if np.isfinite(per_frame) else None,
                              'median_iters': iters if isinstance(iters, str) else float(iters),
                              'median_rel_err': float(np.median(err)),
                              'closer_than_raw': float(closer)})
    recorder.save({'raw_median_rel_err': {k: float(np.median(rel_errors(r[1], r[0])))
                                          for k, r in frames.items()}, 'rows': table})


def pylops_baseline(op, ys, lam, tol_rel):
    """PyLops FISTA on Phi W^T with the same lambda, threshold convention and final clip."""
    dwt = pylops.signalprocessing.DWT2D((64, 64), wavelet='db2', level=4)
    phi = pylops.FunctionOperator(op.apply, op.adjoint, op.m, op.n, dtype='float64')
    A = phi * dwt.H
    out = []
    for y in ys:
        # PyLops thresholds at eps * alpha / 2 and its tol is absolute on the update: scale
        # our relative tol by the size of the back-projected coefficients.
        tol = tol_rel * np.linalg.norm(A.rmatvec(y))
        c = pylops_fista(A, y, niter=300, eps=2 * lam, alpha=1.0, tol=tol)[0]
        out.append(np.clip(dwt.H @ c, *FORCE_RANGE))
    return np.array(out)


def spgl1_baseline(op, ys):
    """SPGL1 basis-pursuit denoising, ||Phi W^T c - y|| <= sqrt(m / 2) sigma, then the same clip.

    Clipping at 0 halves the noise energy on unloaded taxels (E[max(0, e)^2] = sigma^2 / 2), so
    sqrt(m) * sigma would exceed ||y|| on shallow frames and return x = 0.
    """
    dwt = pylops.signalprocessing.DWT2D((64, 64), wavelet='db2', level=4)
    phi = pylops.FunctionOperator(op.apply, op.adjoint, op.m, op.n, dtype='float64')
    A = phi * dwt.H
    out = []
    for y in ys:
        with contextlib.redirect_stdout(io.StringIO()), \
                contextlib.redirect_stderr(io.StringIO()):   # spgl1 prints 'sigma >= ||b||'
            c = spgl1.spg_bpdn(A, y, np.sqrt(op.m / 2) * SIGMA, iter_lim=1000, verbosity=0)[0]
        out.append(np.clip(dwt.H @ c, *FORCE_RANGE))
    return np.array(out)


def sweep(frames, args):
    print('| object | m | lam_scale | penalize_approx | clip | median rel err | median iters |')
    print('|---|---|---|---|---|---|---|')
    for label, (clean, raw) in frames.items():
        keep = np.linalg.norm(clean, axis=1) > 0
        clean, raw = clean[keep], raw[keep]
        for m in args.ms:
            op = make_operator('sbhe', m=m, seed=args.seed)
            ys = op.apply(raw)
            for pen in (True, False):
                for clip in ((0.0, 0.02), None):
                    for c in (0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.5, 0.75, 1.0):
                        rec = WaveletRecovery(op, lam_scale=c, penalize_approx=pen,
                                              force_range=clip)
                        err = rel_errors(rec.recover_batch(ys), clean)
                        print(f'| {label} | {m} | {c} | {pen} | {clip is not None} | '
                              f'{np.median(err):.4f} | {np.median(rec.n_iter_):.0f} |')
    print(f'# default lam_scale = {DEFAULT_LAM_SCALE}')


if __name__ == '__main__':
    main()
