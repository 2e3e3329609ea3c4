"""``train``: train one DAGSVM and save it (``<out>.npz`` + ``<out>.json``) for the classifier node.

    tactile train --dataset BAG --out models/sbhe64 [--features compressed --m 64 --phi-seed 0]

BAG is either a dataset bag (``tactile generate``; has ``/dataset/info``; split by
perturbation as in the paper) or a bag recorded from the live graph (``/tactile/image`` +
``/tactile/true_label``; no perturbation indices, so observations are split at random).
With ``--chain`` the compressed features are measured through a skin's measurement chain
(``bits=8,full_scale=0.64,sigma_y=0.001,...`` or a JSON / YAML file; see tactile_cs.core.chain),
recorded in the model's training summary and named by its measurement spec (so a classifier
refuses measurements through another chain); the default is the ideal chain ``y = Phi x``.
C is chosen on the validation split (grid C = 2^k / mean ||x||^2, k = -15..15; features are not
standardised unless --standardize), the model retrained on dev + val, and the
accuracy on the held-out rest is printed and stored in the model's training summary.
With ``--calibrate pairwise_coupling`` (or ``softmax``) the model also carries a calibrator of
class probabilities (fitted on validation scores; its calibration error on the held-out rest is
printed): the classifier node then publishes class probabilities and one decision per press.

With ``--depth-binned`` no bag is read: presses in time are simulated (``tactile_sim.core.press``,
as the early-decision experiment: 10 mm over ``--press-duration-ms`` at ``--rate``, every
``--poses-step``-th pose of the paper's grid, noise seed ``--seed``) and one calibrated DAGSVM per
bin of the arm's travel past the object's top is trained (``partial.DepthBinnedClassifier``,
saved by ``save_depth_binned_model``); the classifier node picks a frame's bin by the travel the
simulator publishes on ``tactile/press_travel``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def chain_arg(text: str):
    """argparse type of ``--chain``: a tactile_cs ChainSpec, or a clear usage error."""
    from tactile_cs.core.chain import parse_chain
    try:
        return parse_chain(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='tactile train', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--dataset', metavar='BAG',
                   help='dataset bag or recorded bag (required unless --depth-binned)')
    p.add_argument('--out', required=True, metavar='STEM', help='output path without suffix')
    p.add_argument('--features', choices=('compressed', 'raw', 'block_average'),
                   default='compressed')
    p.add_argument('--kind', default='sbhe', help="measurement kind for compressed features "
                                                  "(sbhe, sbhe_stratified, gaussian, bernoulli)")
    p.add_argument('--m', type=int, default=64, help='measurements (compressed)')
    p.add_argument('--block-size', type=int, default=32, help='SBHE block size B')
    p.add_argument('--phi-seed', type=int, default=0, help='measurement matrix seed')
    p.add_argument('--n-side', type=int, default=8, help='array side N for raw / block_average')
    p.add_argument('--dev-frac', type=float, default=0.40)
    p.add_argument('--val-frac', type=float, default=0.20)
    p.add_argument('--split-seed', type=int, default=0)
    p.add_argument('--c-step', type=int, default=2,
                   help='log2 step of the C grid (C = 2^k / mean ||x||^2, k = -15..15)')
    p.add_argument('--standardize', action='store_true',
                   help='standardise each feature with training statistics (an ablation; the '
                        'paper, and the default, train on the measured values)')
    p.add_argument('--chain', type=chain_arg, default=None, metavar='SPEC',
                   help='measure the compressed features through a skin measurement chain: '
                        'comma-separated fields bits, full_scale (N of the analog sum), sigma_x, '
                        'sigma_y (N), gain_sigma, seed, channels, rate_hz, e.g. '
                        '"bits=8,full_scale=0.64,sigma_y=0.001"; or a JSON / YAML file of them '
                        '(default: the ideal chain y = Phi x)')
    p.add_argument('--namespace', default='/', metavar='NS',
                   help="recorded bags: the skin's namespace (e.g. /left reads /left/tactile/image "
                        "and /left/tactile/true_label of a multi-skin recording; default /)")
    p.add_argument('--catalogue', default=None, metavar='YAML',
                   help="the classes (a catalogue YAML, as for tactile generate): a recorded "
                        "bag's labels must be among them, a dataset bag's classes exactly them")
    p.add_argument('--calibrate', choices=('none', 'pairwise_coupling', 'softmax'),
                   default='none',
                   help='also fit and store a calibrator of class probabilities '
                        '(tactile_classify.core.calibration; default none)')
    g = p.add_argument_group('presses in time (--depth-binned)')
    g.add_argument('--depth-binned', action='store_true',
                   help='simulate presses in time and train one calibrated DAGSVM per bin of the '
                        "arm's travel past the object's top (compressed features only)")
    g.add_argument('--press-duration-ms', type=float, default=100.0,
                   help='milliseconds from the top to the full 10 mm depth (default 100)')
    g.add_argument('--rate', type=float, default=1000.0, help='frames per second (default 1000)')
    g.add_argument('--poses-step', type=int, default=3,
                   help="every k-th pose of the paper's 360 (default 3: 120 poses per object)")
    g.add_argument('--mesh-dir', default=None, help='YCB meshes (default: built-in stand-ins)')
    g.add_argument('--seed', type=int, default=0, help='seed of the press noise (default 0)')
    return p


def train_depth_binned_cli(args) -> int:
    """``--depth-binned``: simulate the presses, train, save, print the held-out numbers."""
    import numpy as np

    from tactile_classify.core.features import FeatureSpec
    from tactile_classify.core.model_io import save_depth_binned_model
    from tactile_classify.core.training import train_depth_binned
    from tactile_cs.core.sbhe import make_operator
    from tactile_sim.core.press import PressProfile, generate_press_dataset, press_schedule

    op = make_operator(args.kind, 4096, args.m, args.block_size, args.phi_seed)
    profile = PressProfile(depth=0.010, press_s=args.press_duration_ms / 1000.0)
    objects = None
    if args.catalogue is not None:
        from tactile_sim.core.catalogue import load_catalogue
        objects = load_catalogue(args.catalogue).objects(args.mesh_dir)
    ds = generate_press_dataset(objects, press_schedule(profile, args.rate),
                                perturbations=np.arange(0, 360, args.poses_step),
                                seed=args.seed, mesh_dir=args.mesh_dir, transform=op.apply,
                                transform_name=op.spec.fingerprint)
    trained = train_depth_binned(ds, FeatureSpec.compressed(op.spec), split_seed=args.split_seed,
                                 dev_frac=args.dev_frac, val_frac=args.val_frac,
                                 c_step=args.c_step, seed=args.seed)
    npz, js = save_depth_binned_model(trained.model, trained.spec, args.out,
                                      class_names=ds.class_names, training=trained.summary)
    t = trained.summary.get('test')
    held = ('' if t is None else
            f"; held-out presses: one frame at full depth {t['frame_accuracy_at_full_depth']:.1%}"
            f", sequential rule (w = {trained.summary['evidence_weight']:.2f}, threshold "
            f"{t['sequential_threshold']:g}) decides {t['presses_correct']:.1%} correctly")
    print(f'train: depth-binned {trained.spec.name}, {len(trained.model.models_)} bins, '
          f'{len(ds)} presses{held} -> {npz}, {js}')
    return 0


def skin_topics(namespace: str) -> tuple[str, str, str]:
    """The image, true-label and pose topics of the skin in ``namespace`` (the topic contract's
    relative names resolved there): ``'/left'`` -> ``('/left/tactile/image', ...)``."""
    from tactile_common.ros.topics import IMAGE, TRUE_LABEL, TRUE_POSE
    ns = '/' + namespace.strip('/')
    return tuple(f"{ns.rstrip('/')}/{t.name}" for t in (IMAGE, TRUE_LABEL, TRUE_POSE))


def read_any_bag(path, class_names=None, namespace: str = '/'):
    """Dispatch on the bag's topics. -> (dataset, 'dataset' | 'recorded'). ``class_names`` (a
    catalogue's) is the label vocabulary of a recorded bag and must be a dataset bag's classes;
    ``namespace`` picks one skin of a recording of several."""
    from rosbags.highlevel import AnyReader

    from tactile_common.core.errors import InvalidFileError

    try:
        with AnyReader([Path(path)]) as reader:
            topics = set(reader.topics)
    except Exception as exc:   # rosbags raises several unrelated types for unreadable bags
        raise InvalidFileError(path, f'cannot open as a rosbag2 bag ({exc})') from None
    if '/dataset/info' in topics:
        from tactile_sim.io.dataset_bag import read_dataset_bag
        ds = read_dataset_bag(path)
        if class_names is not None and tuple(ds.class_names) != tuple(class_names):
            raise ValueError(f'{path}: the dataset has classes {", ".join(ds.class_names)}, the '
                             f'catalogue {", ".join(class_names)}')
        return ds, 'dataset'
    image, label, pose = skin_topics(namespace)
    if image in topics and label in topics:
        from tactile_sim.io.recorded_bag import read_recorded_bag
        return read_recorded_bag(path, image, label, pose, class_names=class_names), 'recorded'
    raise InvalidFileError(path, f'neither a dataset bag (/dataset/info) nor a recorded bag '
                                 f'({image} + {label}; --namespace picks a skin); '
                                 f'topics: {sorted(topics)}')


def main(argv=None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.depth_binned:
        if args.features != 'compressed' or args.chain is not None or args.standardize:
            parser.error('--depth-binned trains on ideal compressed features (no --features, '
                         '--chain or --standardize)')
        if args.poses_step < 1 or not 1.0 <= args.press_duration_ms <= 10000.0 or args.rate <= 0:
            parser.error('--poses-step and --rate must be positive, --press-duration-ms in '
                         '1 .. 10000')
        try:
            return train_depth_binned_cli(args)
        except (ValueError, OSError) as exc:
            print(f'train: error: {exc}', file=sys.stderr)
            return 2
    if args.dataset is None:
        parser.error('--dataset is required (or --depth-binned)')
    if args.chain is not None and not args.chain.is_ideal and args.features != 'compressed':
        parser.error(f'--chain applies to compressed features, not --features {args.features}')
    from tactile_classify.core.features import FeatureSpec
    from tactile_classify.core.model_io import save_model
    from tactile_classify.core.training import train_on_split

    try:
        class_names = None
        if args.catalogue is not None:
            from tactile_sim.core.catalogue import load_catalogue
            class_names = load_catalogue(args.catalogue).class_names
        ds, bag_kind = read_any_bag(args.dataset, class_names, args.namespace)
        if args.features == 'compressed':
            from tactile_cs.core.sbhe import make_operator
            spec = FeatureSpec.compressed(make_operator(args.kind, 4096, args.m, args.block_size,
                                                        args.phi_seed).spec)
        else:
            spec = FeatureSpec(args.features, args.n_side)
        trained = train_on_split(ds, spec, split_seed=args.split_seed, dev_frac=args.dev_frac,
                                 val_frac=args.val_frac, c_step=args.c_step,
                                 standardize=args.standardize, chain=args.chain,
                                 calibrate=None if args.calibrate == 'none' else args.calibrate)
        summary = dict(trained.summary, dataset=str(args.dataset), bag_kind=bag_kind)
        npz, js = save_model(trained.model, trained.spec, args.out, class_names=ds.class_names,
                             training=summary, calibrator=trained.calibrator)
    except (ValueError, OSError) as exc:
        print(f'train: error: {exc}', file=sys.stderr)
        return 2
    acc = 'n/a' if trained.test_accuracy is None else f'{100 * trained.test_accuracy:.1f}%'
    if 'chain' in summary:
        print(f"train: measured through the chain {args.chain.describe()} "
              f"({summary['chain_fingerprint']}; "
              f"{100 * summary['chain_clipped_fraction']:.2f}% of measurements saturated)")
    print(f'train: {spec.name}, C={trained.best_C:g}, held-out accuracy {acc} on '
          f'{summary["n_test"]} observations -> {npz}, {js}')
    cal = summary.get('calibration')
    if cal is not None and 'test_ece' in cal:
        print(f"train: calibrated class probabilities ({cal['method']}): expected calibration "
              f"error {cal['test_ece']:.3f}, NLL {cal['test_nll']:.3f} on the held-out rest")
    if summary['best_C_on_grid_edge']:
        print(f'train: warning: the chosen C={trained.best_C:g} is on the edge of the grid '
              f'({summary["C_grid"][0]:g} .. {summary["C_grid"][-1]:g})', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
