"""``reproduce``: re-run the paper's classification experiments and write figures + tables.

    tactile reproduce [--dataset BAG | --seed 0 --mesh-dir DIR] [--out results] [--quick]
                      [--comparisons] [--workers 2 [--processes] | --scheduler tcp://host:8786]

Without --dataset the dataset is simulated (``generate_dataset(seed, mesh_dir)``) and cached as a
dataset bag in ``<out>/cache/`` (reused by the next run with the same seed and mesh dir).
Writes ``<out>/results.json``, ``<out>/results.md``, ``signal_size.png``, ``training_size.png``,
``confusion.png``. The feature jobs run on the sweep engine: two threads of this process by
default (they share the dataset), a LocalCluster of processes (--processes) or an existing Dask
cluster (--scheduler); the numbers are the same for all of them, and ``results.json`` records the
executor.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import time
from pathlib import Path

from tactile_experiments.cli import sweep_args


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='tactile reproduce', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--dataset', default=None, metavar='BAG', help='dataset bag (tactile generate)')
    p.add_argument('--seed', type=int, default=0, help='dataset noise seed when generating')
    p.add_argument('--mesh-dir', default=None,
                   help='YCB meshes for generating (default: built-in stand-ins)')
    p.add_argument('--catalogue', default=None, metavar='YAML',
                   help="object catalogue to simulate (default: the paper's 16 classes); the "
                        "paper's claims are checked only for the classes they name")
    p.add_argument('--out', default='results', help='output directory')
    p.add_argument('--quick', action='store_true',
                   help='2 splits, coarse C grid, a subset of settings, comparisons included '
                        '(for tests)')
    p.add_argument('--splits', type=int, default=None,
                   help='number of splits (default 10; quick 2)')
    p.add_argument('--split-seed', type=int, default=0, help='seed of the perturbation splits')
    p.add_argument('--phi-seed', type=int, default=0, help='SBHE seed of split 0 (split s: + s)')
    sweep_args.add_executor_args(p, default_workers=2, threads=True)
    p.add_argument('--taxel-radius-mm', type=float, default=None,
                   help='simulation ablation: taxel sphere radius on every array (default: '
                        'pitch/2; 2 = the 64x64 array\'s spheres on the coarse arrays too)')
    p.add_argument('--press-depth-scaled', action='store_true',
                   help='simulation ablation: press depth proportional to the taxel pitch, 10 mm '
                        'on the 64x64 array, capped at the 20 mm travel (20 mm on 32x32 and '
                        'coarser); default: 10 mm on every array')
    p.add_argument('--comparisons', action='store_true',
                   help='also run the comparisons that are not the paper\'s protocol: one-vs-rest '
                        'and RBF-kernel classifiers and the standardisation ablation ("std" '
                        'cells); about 1.7x the default run. The default cells are the same either '
                        'way')
    p.add_argument('--standardize', action='store_true',
                   help='ablation: standardise every feature for every DAGSVM (the paper, and the '
                        'default, train on the measured values; the default run already reports '
                        'standardisation for a set of cells as the "std" method)')
    p.add_argument('--chain', type=chain_arg, default=None, metavar='SPEC',
                   help='measure every compressed feature through a skin measurement chain '
                        '(chain seed + split for split s): comma-separated fields bits, '
                        'full_scale (N of the analog sum), sigma_x, sigma_y (N), gain_sigma, '
                        'seed, e.g. "bits=8,full_scale=0.64"; or a JSON / YAML file of them '
                        '(default: the ideal chain y = Phi x, the paper)')
    p.add_argument('--report-only', metavar='RESULTS_JSON', default=None,
                   help='rewrite results.md and the figures from an existing results.json')
    return p


def chain_arg(text: str):
    """argparse type of ``--chain``: a tactile_cs ChainSpec, or a clear usage error."""
    from tactile_cs.core.chain import parse_chain
    try:
        return parse_chain(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def load_or_generate(args):
    """-> (dataset, description string)."""
    from tactile_sim.io.dataset_bag import read_dataset_bag, write_dataset_bag

    if args.dataset:
        return read_dataset_bag(args.dataset), f'bag {args.dataset}'
    mesh = str(Path(args.mesh_dir).resolve()) if args.mesh_dir else 'standin'
    radius = getattr(args, 'taxel_radius_mm', None)
    objects = None
    catalogue_path = getattr(args, 'catalogue', None)
    if catalogue_path:  # validated before anything is simulated or written
        from tactile_sim.core.catalogue import load_catalogue
        objects = load_catalogue(catalogue_path).objects(args.mesh_dir)
        mesh += '|catalogue:' + hashlib.sha256(Path(catalogue_path).read_bytes()).hexdigest()
    depth_kw = {}
    if getattr(args, 'press_depth_scaled', False):
        from tactile_sim.core.dataset import scaled_press_depths
        depth_kw['press_depth'] = scaled_press_depths()
    tag = hashlib.sha256(mesh.encode()).hexdigest()[:8] + (f'_r{radius:g}mm' if radius else '') + \
        ('_depthscaled' if depth_kw else '')
    cache = Path(args.out) / 'cache' / f'dataset_seed{args.seed}_{tag}'
    if cache.exists():
        try:
            ds = read_dataset_bag(cache)
            want_depth = ({str(n): d for n, d in depth_kw['press_depth'].items()}
                          if depth_kw else None)
            if ds.meta.get('seed') == args.seed and ds.meta.get('taxel_radius') == \
                    (None if radius is None else radius * 1e-3) and \
                    (want_depth is None or ds.meta.get('press_depth') == want_depth):
                return ds, f'cached bag {cache}'
        except ValueError as exc:  # an older format or a damaged cache: simulate again
            print(f'reproduce: cached dataset unusable ({exc}); regenerating', file=sys.stderr)
    from tactile_sim.core.dataset import generate_dataset
    ds = generate_dataset(objects, seed=args.seed, mesh_dir=args.mesh_dir, progress=not args.quiet,
                          taxel_radius=None if radius is None else radius * 1e-3, **depth_kw)
    write_dataset_bag(ds, cache, overwrite=True)
    what = f', catalogue {catalogue_path}' if catalogue_path else ''
    return ds, f'generated (seed {args.seed}, mesh_dir {args.mesh_dir}{what}), cached at {cache}'


def main(argv=None) -> int:
    p = _parser()
    args = p.parse_args(argv)
    sweep_args.check_executor_args(p, args)
    from tactile_experiments.report import markdown, write_json, write_outputs
    from tactile_experiments.reproduce import Config, quick_config, run

    if args.report_only:
        import json
        try:
            results = json.loads(Path(args.report_only).read_text(encoding='utf-8'))
            paths = write_outputs(results, args.out)
        except (ValueError, OSError, KeyError) as exc:
            print(f'reproduce: error: {exc}', file=sys.stderr)
            return 2
        print(f'reproduce: wrote {", ".join(str(p) for p in paths.values())}')
        return 0
    run_meta = {'command': 'tactile reproduce ' + ' '.join(sys.argv[1:] if argv is None else argv),
                'commit': sweep_args.commit(), 'loadavg_start': sweep_args.loadavg()}
    try:
        t0 = time.perf_counter()
        ds, source = load_or_generate(args)
        t_data = time.perf_counter() - t0
        over = dict(seed=args.split_seed, phi_seed=args.phi_seed, workers=args.workers,
                    scheduler=args.scheduler, processes=args.processes,
                    standardize=args.standardize)
        if args.comparisons or not args.quick:   # --quick runs them anyway: it is the test subset
            over['comparisons'] = args.comparisons
        if args.splits is not None:
            over['n_splits'] = args.splits
        if args.chain is not None and not args.chain.is_ideal:
            over['chain'] = args.chain.to_dict()
        cfg = quick_config(**over) if args.quick else Config(**over)
        results = run(ds, cfg, progress=not args.quiet)
        results['dataset']['source'] = source
        results['dataset_seconds'] = t_data
        run_meta['loadavg'] = run_meta['loadavg_start'] + ' → ' + sweep_args.loadavg()
        results['run'] = run_meta
        t0 = time.perf_counter()
        paths = write_outputs(results, args.out)
        t_out = time.perf_counter() - t0
        # the figures are written after results.json is first saved: store their time and resave
        results['figures_seconds'] = t_out
        write_json(results, args.out)
        paths['md'].write_text(markdown(results), encoding='utf-8')
    except (ValueError, OSError) as exc:
        print(f'reproduce: error: {exc}', file=sys.stderr)
        return 2
    print(f'reproduce: dataset {source}; wrote {", ".join(str(p) for p in paths.values())}')
    print(stage_table(results))
    return 0


def stage_table(results) -> str:
    """The time of each stage (simulation, Gram matrices, C search, final fits, figures)."""
    st = results.get('stage_seconds', {})
    rows = [('simulation / dataset load', results.get('dataset_seconds')),
            ('features (X)', st.get('features')), ('Gram matrices', st.get('gram')),
            ('C search', st.get('search')), ('final fits', st.get('final')),
            ('test predictions', st.get('test')), ('ovr / rbf comparisons', st.get('baselines')),
            ('figures + tables', results.get('figures_seconds'))]
    lines = ['reproduce: time per stage (model stages summed over the feature jobs):']
    lines += [f'  {name:28s} {v:8.1f} s' for name, v in rows if v is not None]
    total = sum(v for k, v in (('d', results.get('dataset_seconds')), ('w', results['wall_time_s']),
                                ('f', results.get('figures_seconds'))) if v is not None)
    lines += [f'  {"experiments, wall":28s} {results["wall_time_s"]:8.1f} s',
              f'  {"total, wall":28s} {total:8.1f} s']
    return '\n'.join(lines)


if __name__ == '__main__':
    sys.exit(main())
