"""``chain-study``: accuracy through the skin's measurement chain, vs ADC bits and vs measurement
noise, on the paper's protocol (10 splits by perturbation, 60 % training, linear DAGSVM).

    tactile chain-study [--dataset BAG | --mesh-dir DIR] [--out results/chain_study]
                        [--m 16,64,256] [--bits 1-16] [--sigma-y 1e-4,...] [--splits 10]
                        [--workers 2 | --scheduler tcp://host:8786] [--quick]

Writes ``chain_study.json`` (the results; byte-identical for any --workers / --scheduler),
``chain_study_run.json`` (command, commit, date, load, executor, wall time), ``chain_study.md``,
``chain_bits.png`` and ``chain_sigma_y.png`` into --out.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tactile_experiments.cli import sweep_args


def parse_int_list(text: str) -> tuple:
    """``'1-4,8'`` -> (1, 2, 3, 4, 8)."""
    out = []
    for part in text.split(','):
        part = part.strip()
        lo, sep, hi = part.partition('-')
        try:
            out += list(range(int(lo), int(hi) + 1)) if sep else [int(part)]
        except ValueError:
            raise argparse.ArgumentTypeError(f'not a list of integers: {text!r}') from None
    if not out:
        raise argparse.ArgumentTypeError('empty list')
    return tuple(out)


def parse_float_list(text: str) -> tuple:
    try:
        out = tuple(float(v) for v in text.split(','))
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a list of numbers: {text!r}') from None
    if any(not v >= 0 or v == float('inf') for v in out):
        raise argparse.ArgumentTypeError(f'values must be finite and >= 0: {text!r}')
    return out


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='tactile chain-study', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sweep_args.add_dataset_args(p)
    p.add_argument('--out', default='results/chain_study', help='output directory')
    p.add_argument('--m', type=parse_int_list, default=None, help='measurements (16,64,256)')
    p.add_argument('--bits', type=parse_int_list, default=None, help='ADC bits (1-16)')
    p.add_argument('--fit-bits', type=parse_int_list, default=None,
                   help="ADC bits of the 'fit' full scale policy (default 2,4,6,8,12)")
    p.add_argument('--full-scale', default=None,
                   help="full scale policies, comma separated: worst, fit or a number in N "
                        "(default worst,fit)")
    p.add_argument('--sigma-y', type=parse_float_list, default=None,
                   help='measurement noise values, N of the analog sum (default 1e-4 .. 2e-2)')
    p.add_argument('--splits', type=int, default=None, help='number of splits (default 10)')
    p.add_argument('--quick', action='store_true', help='a few tasks on a coarse C grid (tests)')
    p.add_argument('--report-only', metavar='DIR', default=None,
                   help='rewrite the Markdown, the figures and the summaries of chain_study.json '
                        'in DIR from its records (no training)')
    sweep_args.add_executor_args(p, default_workers=2)
    return p


DEFAULT_SIGMA_Y = (1e-4, 5e-4, 2e-3, 5e-3, 1e-2, 2e-2)


def _full_scales(p, text):
    if text is None:
        return None
    out = []
    for v in text.split(','):
        v = v.strip()
        if v in ('worst', 'fit'):
            out.append(v)
            continue
        try:
            f = float(v)
        except ValueError:
            p.error(f"--full-scale: {v!r} is not worst, fit or a number")
        if not 0 < f < float('inf'):
            p.error(f'--full-scale: {v} must be > 0 N')
        out.append(f)
    return tuple(out)


def main(argv=None) -> int:
    p = _parser()
    args = p.parse_args(argv)
    sweep_args.check_executor_args(p, args)
    full_scales = _full_scales(p, args.full_scale)
    from tactile_experiments import chain_study as cs

    if args.report_only:
        return _report_only(Path(args.report_only))
    over = {}
    for name, value in (('m_values', args.m), ('bits', args.bits), ('fit_bits', args.fit_bits),
                        ('sigma_y', args.sigma_y),
                        ('full_scales', full_scales), ('n_splits', args.splits)):
        if value is not None:
            over[name] = value
    try:
        cfg = cs.quick_study_config(**over) if args.quick else \
            cs.StudyConfig(**{'sigma_y': DEFAULT_SIGMA_Y, **over})
        cs.study_tasks(cfg)   # validate every setting before simulating anything
        start = sweep_args.start_meta()
        ds, source = sweep_args.load_dataset(args)
        data = cs.study_data(ds)
        results, run = cs.run_study(data, cfg, workers=args.workers, scheduler=args.scheduler,
                                    progress=not args.quiet)
        meta = sweep_args.run_meta('chain-study', argv, run, start, source)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        paths = [sweep_args.write_json(results, out / 'chain_study.json'),
                 sweep_args.write_json(meta, out / 'chain_study_run.json')]
        paths += cs.plot_study(results, out)
        (out / 'chain_study.md').write_text(cs.study_markdown(results, meta), encoding='utf-8')
        paths.append(out / 'chain_study.md')
    except (ValueError, OSError) as exc:
        print(f'chain-study: error: {exc}', file=sys.stderr)
        return 2
    print(f'chain-study: {meta["tasks"]} tasks in {meta["wall_s"]:.0f} s on {meta["executor"]} '
          f'(load {meta["loadavg"]}); wrote {", ".join(str(p) for p in paths)}')
    print_findings(results)
    return 0


def print_findings(results) -> None:
    for f in results['findings']:
        parts = [f"chain-study: m = {f['m']}: ideal float {100 * f['ideal']['mean']:.1f} %"]
        for fs, v in f['bits_reached'].items():
            parts.append(f"{fs} full scale: reached from {v['bits']} bits" if v['bits'] else
                         f'{fs} full scale: not reached')
        if f['sigma_y_reached'] is not None:
            parts.append(f"sigma_y up to {f['sigma_y_reached']:g} N")
        print('; '.join(parts))


def _report_only(out: Path) -> int:
    import json

    from tactile_experiments import chain_study as cs
    try:
        old = json.loads((out / 'chain_study.json').read_text(encoding='utf-8'))
        meta_path = out / 'chain_study_run.json'
        meta = json.loads(meta_path.read_text(encoding='utf-8')) if meta_path.exists() else None
        cfg = cs.StudyConfig(**old['settings'])
        results = cs.assemble(cfg, old['dataset'], old['records'])
        sweep_args.write_json(results, out / 'chain_study.json')
        cs.plot_study(results, out)
        (out / 'chain_study.md').write_text(cs.study_markdown(results, meta), encoding='utf-8')
    except (ValueError, OSError, KeyError, TypeError) as exc:
        print(f'chain-study: error: {exc}', file=sys.stderr)
        return 2
    print_findings(results)
    return 0


if __name__ == '__main__':
    sys.exit(main())
