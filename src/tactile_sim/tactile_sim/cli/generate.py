"""``generate``: simulate the ICRA 2017 dataset and write it as a rosbag2 (MCAP) directory + figure.

Example::

    tactile generate --out data/icra17_dataset     # 16 objects x 360 poses x 7 resolutions
    tactile generate --objects banana cup --resolutions 64 8 --out /tmp/small --overwrite
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from tactile_sim.core.dataset import RESOLUTIONS, generate_dataset


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='tactile generate',
                                description=__doc__.splitlines()[0].split(': ', 1)[1])
    p.add_argument('--out', default='data/icra17_dataset',
                   help='bag directory to create (default: %(default)s)')
    p.add_argument('--objects', nargs='+', default=None, metavar='ID',
                   help='class ids (default: all 16 of tactile_sim.core.objects.CLASS_NAMES)')
    p.add_argument('--resolutions', nargs='+', type=int, default=list(RESOLUTIONS), metavar='N',
                   help='array sides N, each simulated as its own N x N array (default: 64 32 16 8 '
                        '4 2 1)')
    p.add_argument('--press-depth', type=float, default=0.010,
                   help='press depth, metres (default: %(default)s)')
    p.add_argument('--noise-sigma', type=float, default=0.001,
                   help='Gaussian noise sigma per taxel, newtons (default: %(default)s)')
    p.add_argument('--seed', type=int, default=0, help='noise seed (default: %(default)s)')
    p.add_argument('--catalogue', default=None, metavar='YAML',
                   help='object catalogue (default: the paper\'s 16 classes); --objects then picks '
                        'classes of it by name')
    p.add_argument('--mesh-dir', default=None,
                   help='directory with the YCB .ply meshes (default: built-in stand-ins)')
    p.add_argument('--workers', type=int, default=None,
                   help='simulation threads (default: all cores)')
    p.add_argument('--figure', default=None, metavar='PATH',
                   help='object figure PNG (default: <out>_objects.png beside the bag; "none" to '
                        'skip)')
    p.add_argument('--overwrite', action='store_true', help='replace an existing bag at --out')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    return p


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    # Imported after argument parsing so --help stays fast.
    from tactile_sim.io.dataset_bag import write_dataset_bag
    from tactile_sim.io.figures import object_figure

    out = Path(args.out)
    if args.figure is None:
        figure = out.parent / f'{out.name}_objects.png'
    else:
        figure = None if args.figure.lower() == 'none' else Path(args.figure)
    try:
        if out.exists() and not args.overwrite:
            raise ValueError(f'{out}: already exists (pass --overwrite to replace it)')
        start = time.perf_counter()
        objects = args.objects
        if args.catalogue is not None:
            # every entry is validated and built before anything is simulated or written
            from tactile_sim.core.catalogue import load_catalogue
            catalogue = load_catalogue(args.catalogue)
            built = {o.name: o for o in catalogue.objects(args.mesh_dir)}
            unknown = [n for n in (objects or []) if n not in built]
            if unknown:
                raise ValueError(f'{args.catalogue}: no class {", ".join(unknown)} (classes: '
                                 f'{", ".join(catalogue.class_names)})')
            objects = [built[n] for n in (objects or catalogue.class_names)]
        ds = generate_dataset(objects, args.resolutions, press_depth=args.press_depth,
                              noise_sigma=args.noise_sigma, seed=args.seed, mesh_dir=args.mesh_dir,
                              workers=args.workers, progress=not args.quiet)
        sim_seconds = time.perf_counter() - start
        standins = sorted(n for n, src in ds.meta['sources'].items() if 'standin' in src)
        if standins:
            print(f'generate: note: {", ".join(standins)} use built-in stand-in geometry; pass '
                  '--mesh-dir with the YCB meshes for the real objects', file=sys.stderr)
        write_dataset_bag(ds, out, overwrite=args.overwrite)
        if figure is not None and 64 in ds.clean:
            object_figure(ds, path=figure)
    except (ValueError, OSError) as e:
        print(f'generate: error: {e}', file=sys.stderr)
        return 2
    total = time.perf_counter() - start
    presses = len(ds) * len(ds.resolutions)
    print(f'{len(ds)} observations ({len(ds.class_names)} objects) x {len(ds.resolutions)} '
          f'resolutions {list(ds.resolutions)} -> {out} in {total:.1f} s (simulation '
          f'{sim_seconds:.1f} s, {presses / sim_seconds:.0f} presses/s)'
          + (f'; figure {figure}' if figure and 64 in ds.clean else ''))
    return 0


if __name__ == '__main__':
    sys.exit(main())
