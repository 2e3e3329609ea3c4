"""``design``: which measurements, ADC bits, noise and read-out a skin needs for a catalogue.

    tactile design [--catalogue YAML] [--dataset BAG | --mesh-dir DIR] [--out results/design]
                   [--kinds sbhe,sbhe_stratified] [--m 16,32,64] [--bits 2,3,4,6,8]
                   [--sigma-y 0,0.002,0.005] [--channels 1,2,4] [--rates 1e5,1e6]
                   [--target-accuracy 0.95] [--frame-rate 1000] [--splits 3]
                   [--workers 2 | --workers 0 | --scheduler tcp://host:8786]

Trains and tests the paper's classifier (splits by perturbation, 60 % training, linear DAGSVM)
through the measurement chain for every (Phi kind, m, bits, sigma_y), combines each with every
read-out (channels x measurement rate: frame time ceil(m / C) / R, wire bytes/s), and prints the
fewest measurements x bits that keep the target accuracy at the target frame rate, and for which
noise. Writes ``design.json`` (byte-identical for any --workers / --scheduler),
``design_run.json`` (command, commit, date, load, executor, wall time), ``design.md`` and
``design.png`` (the Pareto fronts) into --out. Runs on an embedded Dask LocalCluster by default.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tactile_experiments.cli import sweep_args
from tactile_experiments.cli.chain_study import parse_float_list, parse_int_list


def _kinds(text: str) -> tuple:
    from tactile_cs.core.spec import KINDS
    out = tuple(k.strip() for k in text.split(','))
    bad = [k for k in out if k not in KINDS]
    if bad or not out:
        raise argparse.ArgumentTypeError(f'unknown measurement kind(s) {bad}; expected some of '
                                         f'{", ".join(KINDS)}')
    return out


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='tactile design', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sweep_args.add_dataset_args(p)
    p.add_argument('--out', default='results/design', help='output directory')
    p.add_argument('--kinds', type=_kinds, default=None,
                   help='measurement kinds (default sbhe,sbhe_stratified)')
    p.add_argument('--m', type=parse_int_list, default=None, help='measurements (16,32,64)')
    p.add_argument('--bits', type=parse_int_list, default=None, help='ADC bits (2,3,4,6,8)')
    p.add_argument('--sigma-y', type=parse_float_list, default=None,
                   help='measurement noise after the sum, N (default 0,0.002,0.005)')
    p.add_argument('--full-scale', default='fit',
                   help="ADC full scale: worst (no press saturates), fit (the training sums' "
                        'maximum; default) or a number in N of the analog sum')
    p.add_argument('--channels', type=parse_int_list, default=None, help='channels (1,2,4)')
    p.add_argument('--rates', type=parse_float_list, default=None,
                   help='measurement rates per channel, /s (default 1e5,1e6)')
    p.add_argument('--target-accuracy', type=float, default=0.95,
                   help='accuracy to keep, 0..1 (default 0.95)')
    p.add_argument('--frame-rate', type=float, default=1000.0,
                   help='frames per second to reach (default 1000)')
    p.add_argument('--splits', type=int, default=3, help='splits per setting (default 3)')
    p.add_argument('--quick', action='store_true', help='a handful of tasks (tests)')
    sweep_args.add_executor_args(p, default_workers=2)
    return p


DEFAULTS = dict(m_values=(16, 32, 64), bits=(2, 3, 4, 6, 8))


def main(argv=None) -> int:
    p = _parser()
    args = p.parse_args(argv)
    sweep_args.check_executor_args(p, args)
    fs = args.full_scale
    if fs not in ('worst', 'fit'):
        try:
            fs = float(fs)
        except ValueError:
            p.error(f'--full-scale must be worst, fit or a number in N, got {fs!r}')
        if not 0 < fs < float('inf'):
            p.error(f'--full-scale must be > 0 N, got {fs}')
    from tactile_experiments import design

    over = {'full_scale': fs, 'target_accuracy': args.target_accuracy,
            'target_frame_hz': args.frame_rate, 'n_splits': args.splits}
    for name, value in (('kinds', args.kinds), ('m_values', args.m), ('bits', args.bits),
                        ('sigma_y', args.sigma_y), ('channels', args.channels),
                        ('rates_hz', args.rates)):
        if value is not None:
            over[name] = value
    try:
        cfg = design.quick_design_config(**over) if args.quick else \
            design.DesignConfig(**{**DEFAULTS, **over})
        design.design_tasks(cfg)   # validate every setting before simulating anything
        start = sweep_args.start_meta()
        ds, source = sweep_args.load_dataset(args)
        from tactile_experiments.chain_study import study_data
        data = study_data(ds)
        results, run = design.run_design(data, cfg, workers=args.workers,
                                         scheduler=args.scheduler, progress=not args.quiet)
        meta = sweep_args.run_meta('design', argv, run, start, source)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        paths = [sweep_args.write_json(results, out / 'design.json'),
                 sweep_args.write_json(meta, out / 'design_run.json')]
        paths += design.plot_design(results, out)
        (out / 'design.md').write_text(design.design_markdown(results, meta), encoding='utf-8')
        paths.append(out / 'design.md')
    except (ValueError, OSError) as exc:
        print(f'design: error: {exc}', file=sys.stderr)
        return 2
    print(f'design: {meta["tasks"]} tasks in {meta["wall_s"]:.0f} s on {meta["executor"]} '
          f'(load {meta["loadavg"]}); wrote {", ".join(str(p) for p in paths)}')
    print(design.answer_text(results))
    return 0


if __name__ == '__main__':
    sys.exit(main())
