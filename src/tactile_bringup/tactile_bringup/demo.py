"""demo: the live system end to end — simulator -> compressor (SBHE) -> DAGSVM classifier.

1. Builds (or reuses) a cached 64 x 64 dataset and a DAGSVM trained on compressed m = 64
   measurements of the development + validation perturbations of one split.
2. Starts the packaged ``demo`` graph (simulator_node, compressor_node, classifier_node) through
   the graph runner (``tactile_tools.run_graph``) — composed in this process on one
   executor (default) or one process per node (``--processes``) — and streams touches of the
   held-out test perturbations (fresh sensor noise) through it.
3. Prints each prediction beside the truth, then accuracy, frames per second and latency
   (p50/p99 from the raw frame's acquisition stamp to its label).

With ``--press`` the touches are presses in time (the simulator's ``press_in_time`` mode:
approach, contact onset, deepening over ``--press-duration-ms``, hold, release; the simulator
also publishes the arm's travel past the object's top per frame). The model is depth-binned
(``--press-model depth_binned``, the default: one calibrated DAGSVM per bin of that travel,
trained on presses in time of the split's development + validation poses, cached separately)
and the classifier decides each press by the sequential rule at threshold 0.98 with the
model's fitted evidence weight (the early-decision experiment's operating point);
``--press-model full_depth`` is the one calibrated DAGSVM of finished presses instead. The demo
prints one line per press (true class, decided class, confidence, time from contact onset to
the decision) and a summary (presses decided correctly, median decision time).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tactile_common.ros.env import apply_ros_defaults
from tactile_common.ros.middleware.rclpy_events import make_executor, release_executor
from tactile_common.ros.session import StopRequest, ros_context
from tactile_common.stop_signals import EXIT_INTERRUPTED, STOP_REQUESTED

PRESS_MODELS = ('depth_binned', 'full_depth')
DEFAULT_CACHE = Path(os.environ.get('XDG_CACHE_HOME', Path.home() / '.cache')) / 'tactile_skin'


@dataclass(frozen=True)
class DemoSetup:
    model_path: Path
    test_perturbations: list[int]   # indices into the paper's 360-pose grid, never trained on
    phi_seed: int
    m: int
    evidence_weight: float | None = None   # a depth-binned model's fitted weight


def parse_args(argv):
    p = argparse.ArgumentParser(prog='tactile demo', description=__doc__.split('\n\n')[0])
    p.add_argument('--processes', action='store_true',
                   help='one process per node of the graph (default: all in one process, one '
                        'executor)')
    p.add_argument('--executor', choices=('events', 'single'), default='events',
                   help="one-process mode: rclpy's C++ EventsExecutor (default) or the "
                        'SingleThreadedExecutor')
    p.add_argument('--touches-per-object', type=int, default=20,
                   help='held-out test touches streamed per object (default 20)')
    p.add_argument('--rate', type=float, default=None,
                   help='simulator frames per second (default 100; with --press 1000)')
    p.add_argument('--press', action='store_true',
                   help='presses in time with one decision per press (see above)')
    p.add_argument('--press-duration-ms', type=float, default=100.0,
                   help='--press: milliseconds from contact to the full 10 mm depth (default 100)')
    p.add_argument('--press-model', choices=PRESS_MODELS, default='depth_binned',
                   help='--press: depth_binned (one calibrated DAGSVM per bin of the arm\'s '
                        'travel, default) or full_depth (one calibrated DAGSVM of finished '
                        'presses)')
    p.add_argument('--decision-rule', choices=('consecutive', 'sequential'), default=None,
                   help="--press: the classifier's decision rule (default: sequential with a "
                        'depth-binned model, else consecutive)')
    p.add_argument('--decision-threshold', type=float, default=None,
                   help='--press: probability a decision needs (default 0.98 sequential, 0.9 '
                        'consecutive)')
    p.add_argument('--decision-frames', type=int, default=None,
                   help='--press: frames in a row over the threshold (consecutive, default 3) '
                        'or before deciding (sequential, default 1)')
    p.add_argument('--evidence-weight', type=float, default=None,
                   help="--press, sequential: weight of each frame's evidence (default: the "
                        "depth-binned model's fitted weight, else 1)")
    p.add_argument('--m', type=int, default=64, help='SBHE measurements per frame (default 64)')
    p.add_argument('--seed', type=int, default=0,
                   help='seed of the dataset, the split, the SBHE matrix and the stream noise '
                        '(default 0)')
    p.add_argument('--mesh-dir', default=None,
                   help='directory with the real YCB meshes (banana.ply, ...); default: built-in '
                        'stand-ins')
    p.add_argument('--catalogue', default=None, metavar='YAML',
                   help="object catalogue (tactile_sim YAML) to simulate, train on and stream; "
                        "default: the paper's 16 classes")
    p.add_argument('--cache-dir', type=Path, default=DEFAULT_CACHE,
                   help=f'where the dataset and model are cached (default {DEFAULT_CACHE})')
    p.add_argument('--graph', default='demo',
                   help="graph file run through tactile_tools.run_graph (default: the "
                        "packaged 'demo' graph: compressor, classifier, simulator)")
    p.add_argument('--json', type=Path, default=None, help='also write the summary as JSON here')
    p.add_argument('--quiet', action='store_true', help='print only the summary')
    args = p.parse_args(argv)
    if args.rate is None:
        args.rate = 1000.0 if args.press else 100.0
    if args.decision_rule is None:
        args.decision_rule = 'sequential' if args.press_model == 'depth_binned' else 'consecutive'
    sequential = args.decision_rule == 'sequential'
    if args.decision_threshold is None:
        args.decision_threshold = 0.98 if sequential else 0.9
    if args.decision_frames is None:
        args.decision_frames = 1 if sequential else 3
    if args.evidence_weight is not None and not 1e-6 <= args.evidence_weight <= 1.0:
        p.error('--evidence-weight must lie in 1e-6 .. 1')
    if args.touches_per_object < 1 or args.rate <= 0 or args.m < 1:
        p.error('--touches-per-object, --rate and --m must be positive')
    if not 1.0 <= args.press_duration_ms <= 10000.0:
        p.error('--press-duration-ms must lie in 1 .. 10000')
    if not 0.01 <= args.decision_threshold <= 1.0 or args.decision_frames < 1:
        p.error('--decision-threshold must lie in 0.01 .. 1 and --decision-frames be positive')
    return args


def _cache_tag(args) -> str:
    mesh = 'ycb' if args.mesh_dir else 'standin'
    if args.catalogue:  # a different catalogue (or an edited one) is a different dataset and model
        import hashlib
        mesh += '_cat' + hashlib.sha256(Path(args.catalogue).read_bytes()).hexdigest()[:12]
    return f'r64_seed{args.seed}_{mesh}'


def demo_objects(args):
    """The catalogue's SphereObjects (validated before anything is simulated), or None for the
    paper's 16 classes."""
    if not args.catalogue:
        return None
    from tactile_sim.core.catalogue import load_catalogue
    return load_catalogue(args.catalogue).objects(args.mesh_dir)


def prepare(args, log) -> DemoSetup:
    """Dataset and model, from the cache when they are there and valid."""
    from tactile_classify.core.features import FeatureSpec
    from tactile_classify.core.model_io import load_model, save_model
    from tactile_classify.core.splits import perturbation_splits
    from tactile_classify.core.training import train_on_split
    from tactile_cs.core.sbhe import make_operator
    from tactile_sim.core.dataset import generate_dataset
    from tactile_sim.io.dataset_bag import read_dataset_bag, write_dataset_bag

    # the split train_on_split makes of the 360 perturbations: its test set is streamed live
    split = perturbation_splits(n_splits=1, seed=args.seed)[0]
    objects = demo_objects(args)
    if getattr(args, 'press', False) and args.press_model == 'depth_binned':
        return prepare_depth_binned(args, log, split, objects)
    # 'libsvm-nostd': the paper's protocol (no standardisation); older cached models were
    # standardised
    calibrate = 'pairwise_coupling' if getattr(args, 'press', False) else None
    cal_tag = '_cal-coupling' if calibrate else ''
    setup = DemoSetup(model_path=args.cache_dir / f'model_m{args.m}_{_cache_tag(args)}_libsvm-nostd'
                                                  f'{cal_tag}.json',
                      test_perturbations=split.test.tolist(), phi_seed=args.seed, m=args.m)
    if setup.model_path.exists():
        try:
            cached, _ = load_model(setup.model_path)
            if calibrate and cached.calibrator_ is None:
                raise ValueError('it has no calibrator')
            log(f'reusing model {setup.model_path}')
            return setup
        except ValueError as exc:
            log(f'cached model unusable ({exc}); retraining')

    bag = args.cache_dir / f'dataset_{_cache_tag(args)}'
    dataset = None
    if bag.exists():
        try:
            dataset = read_dataset_bag(bag, resolutions=(64,))
            log(f'reusing dataset {bag}')
        except ValueError as exc:
            log(f'cached dataset unusable ({exc}); regenerating')
    if dataset is None:
        log(f'simulating the {len(objects) if objects else 16} objects x 360 poses at 64 x 64 ...')
        dataset = generate_dataset(objects, resolutions=(64,), seed=args.seed,
                                   mesh_dir=args.mesh_dir, progress=not args.quiet)
        args.cache_dir.mkdir(parents=True, exist_ok=True)
        write_dataset_bag(dataset, bag, overwrite=True)
        log(f'cached dataset {bag}')

    operator = make_operator('sbhe', n=4096, m=args.m, block_size=32, seed=setup.phi_seed)
    log(f'training DAGSVM on compressed m = {args.m} ({operator.spec.fingerprint}) ...')
    trained = train_on_split(dataset, FeatureSpec.compressed(operator.spec), split_seed=args.seed,
                             operator=operator, standardize=False, calibrate=calibrate)
    if not np.array_equal(trained.split.test, split.test):
        raise RuntimeError('the training split differs from the streamed test split')
    save_model(trained.model, trained.spec, setup.model_path.with_suffix(''),
               class_names=dataset.class_names, training=dict(trained.summary, dataset=str(bag)),
               calibrator=trained.calibrator)
    log(f'saved model {setup.model_path} (C = {trained.best_C:g}, held-out accuracy '
        f'{trained.test_accuracy:.1%} on {trained.summary["n_test"]} observations)')
    return setup


def prepare_depth_binned(args, log, split, objects) -> DemoSetup:
    """``--press``: a depth-binned model of presses in time at this run's press and rate,
    trained on the split's development + validation poses (never the streamed test poses)."""
    from tactile_classify.core.features import FeatureSpec
    from tactile_classify.core.model_io import load_any_model, save_depth_binned_model
    from tactile_classify.core.partial import DepthBinnedClassifier
    from tactile_classify.core.training import train_depth_binned
    from tactile_cs.core.sbhe import make_operator
    from tactile_sim.core.press import generate_press_dataset, press_schedule

    tag = f'{_cache_tag(args)}_press{args.press_duration_ms:g}ms_{args.rate:g}hz'
    path = args.cache_dir / f'model_m{args.m}_{tag}_depth-binned.json'
    setup = DemoSetup(model_path=path, test_perturbations=split.test.tolist(),
                      phi_seed=args.seed, m=args.m)
    if path.exists():
        try:
            cached, _ = load_any_model(path)
            if not isinstance(cached, DepthBinnedClassifier):
                raise ValueError('it is not depth-binned')
            log(f'reusing model {path}')
            return _with_weight(setup, cached.training_)
        except ValueError as exc:
            log(f'cached model unusable ({exc}); retraining')
    operator = make_operator('sbhe', n=4096, m=args.m, block_size=32, seed=setup.phi_seed)
    poses = np.sort(np.concatenate([split.dev, split.val]))
    schedule = press_schedule(demo_press_profile(args), float(args.rate))
    log(f'simulating presses in time of the {len(objects) if objects else 16} objects x '
        f'{len(poses)} training poses ({len(schedule)} frames each, m = {args.m}) ...')
    ds = generate_press_dataset(objects, schedule, perturbations=poses, seed=args.seed,
                                mesh_dir=args.mesh_dir, transform=operator.apply,
                                transform_name=operator.spec.fingerprint,
                                progress=not args.quiet)
    log('training one calibrated DAGSVM per depth bin ...')
    # most poses train, a few test offline (the streamed test poses stay unseen)
    trained = train_depth_binned(ds, FeatureSpec.compressed(operator.spec), split_seed=args.seed,
                                 dev_frac=0.6, val_frac=0.3, seed=args.seed,
                                 threshold=args.decision_threshold)
    save_depth_binned_model(trained.model, trained.spec, path.with_suffix(''),
                            class_names=ds.class_names, training=trained.summary)
    t = trained.summary['test']
    log(f'saved model {path} ({len(trained.model.models_)} depth bins; on '
        f"{trained.summary['n_test_presses']} held-out training-pose presses: one frame at "
        f"full depth {t['frame_accuracy_at_full_depth']:.1%}, sequential rule "
        f"{t['presses_correct']:.1%} correct)")
    return _with_weight(setup, trained.summary)


def _with_weight(setup: DemoSetup, training: dict) -> DemoSetup:
    from dataclasses import replace
    return replace(setup, evidence_weight=training.get('evidence_weight'))


def spread(poses: list, k: int) -> list:
    """``k`` of ``poses`` evenly spaced over the list (all of them if ``k`` >= its length): the
    held-out pose grid runs x offset first, so its first k poses would all share one offset."""
    if k >= len(poses):
        return list(poses)
    return [poses[i * len(poses) // k] for i in range(k)]


def demo_graph(args, setup: DemoSetup):
    """The shipped ``demo`` graph (or ``--graph``) with this run's parameters: the model, the
    held-out touches with fresh noise, the measurement matrix it was trained on."""
    from tactile_tools.core.graph import find_graph, load_graph
    if args.catalogue:
        from tactile_sim.core.catalogue import load_catalogue
        n_objects = len(load_catalogue(args.catalogue).class_names)
    else:
        n_objects = 16  # the paper's classes
    graph = load_graph(find_graph(args.graph))
    graph = graph.with_parameters({'model_path': str(setup.model_path)}, only='classifier_node')
    graph = graph.with_parameters({'m': setup.m, 'seed': setup.phi_seed}, only='compressor_node')
    graph = graph.with_parameters(
        {'rate_hz': float(args.rate), 'seed': args.seed + 1,   # fresh noise
         'perturbations': spread(setup.test_perturbations, args.touches_per_object),
         'max_frames': n_objects * min(args.touches_per_object, len(setup.test_perturbations)),
         'wait_for_subscribers': 1, 'mesh_dir': args.mesh_dir or '',
         'catalogue': str(Path(args.catalogue).resolve()) if args.catalogue else ''},
        only='simulator_node')
    if args.catalogue:  # the classifier refuses a model of other classes than the catalogue's
        graph = graph.with_parameters({'catalogue': str(Path(args.catalogue).resolve())},
                                      only='classifier_node')
    if getattr(args, 'press', False):
        profile = demo_press_profile(args)
        touches = n_objects * min(args.touches_per_object, len(setup.test_perturbations))
        graph = graph.with_parameters(
            {'mode': 'press_in_time', 'press_depth': profile.depth,
             'press_duration_s': profile.press_s, 'press_hold_s': profile.hold_s,
             'press_release_s': profile.release_s, 'press_approach_s': profile.approach_s,
             'max_frames': touches * press_frames(args),
             # the classifier and the demo's monitor: no press truth is lost to discovery
             'wait_for_press_subscribers': 2}, only='simulator_node')
        weight = args.evidence_weight or setup.evidence_weight or 1.0
        graph = graph.with_parameters(
            {'decision_rule': args.decision_rule,
             'decision_threshold': float(args.decision_threshold),
             'decision_frames': int(args.decision_frames),
             'evidence_weight': float(min(max(weight, 1e-6), 1.0))}, only='classifier_node')
    return graph


def demo_press_profile(args):
    """The press of ``--press``: the paper's 10 mm over ``--press-duration-ms``, the
    simulator's default approach, hold and release."""
    from tactile_sim.core.press import PressProfile
    return PressProfile(depth=0.010, press_s=args.press_duration_ms / 1000.0, hold_s=0.02,
                        release_s=0.02, approach_s=0.01)


def press_frames(args) -> int:
    """Frames of one press at ``--rate`` (as the simulator samples it)."""
    from tactile_sim.core.press import press_schedule
    return len(press_schedule(demo_press_profile(args), float(args.rate)))


def _printer(quiet: bool):
    count = [0]

    def on_match(stamp_ns, truth, predicted, latency_ms):
        count[0] += 1
        if not quiet:
            mark = 'ok' if truth == predicted else 'XX'
            print(f'{count[0]:5d}  truth {truth:<13} predicted {predicted:<13} {mark}  '
                  f'{latency_ms:6.2f} ms', flush=True)
    return on_match


def _press_printer(quiet: bool):
    count = [0]

    def on_decision(d):
        count[0] += 1
        if not quiet:
            mark = 'ok' if d.correct else 'XX'
            print(f'press {count[0]:4d}  truth {d.truth or "?":<13} decided {d.decided:<13} '
                  f'{mark}  confidence {d.confidence:.3f}  {d.time_since_onset_s * 1000:6.1f} ms '
                  'after contact onset', flush=True)
    return on_decision


def wait_for_label_path(executor, classifier, monitor, timeout_s: float = 20.0):
    """Spin until ``classifier`` has accepted the compressor's spec and the measurement and label
    topics are matched (for graphs wired by hand, e.g. benchmarks/soak.py). Raises RuntimeError
    on a foreign spec or after ``timeout_s``."""
    def check():
        if classifier.spec_state == 'mismatch':
            raise RuntimeError("the classifier did not accept the compressor's measurement spec")
    _wait(lambda: executor.spin_once(timeout_sec=0.05),
          lambda: classifier.spec_state == 'matched' and _label_path_ready(monitor), check,
          timeout_s, "the classifier to accept the compressor's measurement spec")


def _split(graph):
    """(nodes to start first, the simulators): the simulators start once the label path is up,
    so that no touch is published into a half-built graph."""
    sims = [n for n in graph.nodes if n.executable == 'simulator_node']
    return [n for n in graph.nodes if n not in sims], sims


def _label_path_ready(monitor) -> bool:
    # the classifier subscribes to the measurements only once it has accepted the latched spec
    return (monitor.count_publishers(topics_name('LABEL')) > 0
            and monitor.count_subscribers(topics_name('MEASUREMENTS')) > 0)


def topics_name(name: str) -> str:
    from tactile_common.ros import topics
    return '/' + getattr(topics, name).name


class Interrupted(Exception):
    """SIGINT/SIGTERM before the touches stream."""


def _wait(spin_once, ready, check, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while not ready():
        if STOP_REQUESTED.is_set():
            raise Interrupted
        check()
        if time.monotonic() > deadline:
            raise RuntimeError(f'timed out after {timeout_s:g} s waiting for {what}')
        spin_once()


def run_in_process(graph, expected: int, on_match, timeout_s: float, executor_kind='events',
                   monitor_kwargs=None):
    """The graph composed in this process (tactile_tools.run_graph.ComposedGraph) on one
    executor, with the LabelMonitor beside it."""
    from tactile_tools.run_graph import ComposedGraph

    def start_graph(context, executor, workdir):
        composed = ComposedGraph(context, executor, workdir)
        return composed, composed.close
    return _run_graph(graph, expected, on_match, timeout_s, executor_kind, start_graph, 20.0,
                      "the classifier to accept the compressor's measurement spec",
                      monitor_kwargs)


def run_processes(graph, expected: int, on_match, timeout_s: float, monitor_kwargs=None):
    """One process per node (tactile_tools.run_graph.ProcessGraph); the LabelMonitor here."""
    from tactile_tools.run_graph import ProcessGraph

    def start_graph(context, executor, workdir):
        procs = ProcessGraph(workdir)
        return procs, procs.stop
    # cross-process discovery can stall for ~3 s; wait for the graph, not a fixed time.
    # ('events': the monitor takes two messages per frame)
    return _run_graph(graph, expected, on_match, timeout_s, 'events', start_graph, 30.0,
                      'compressor_node / classifier_node to come up (see their log above)',
                      monitor_kwargs)


def _run_graph(graph, expected: int, on_match, timeout_s: float, executor_kind, start_graph,
               ready_timeout_s: float, ready_what: str, monitor_kwargs=None):
    """Start the graph's non-simulator nodes with ``start_graph(context, executor, workdir) ->
    (runner, close)``, wait until the label path is up, start the simulators, and spin the
    LabelMonitor until every expected frame is labelled (or the stream stops); -> its report."""
    import tempfile

    from tactile_classify.nodes.label_monitor import LabelMonitor
    from tactile_tools.run_graph import NodeFailure

    first, sims = _split(graph)
    with ros_context(own=True) as context, tempfile.TemporaryDirectory(prefix='demo_') as workdir:
        executor = make_executor(executor_kind, context)
        monitor = LabelMonitor(on_match=on_match, context=context, **(monitor_kwargs or {}))
        executor.add_node(monitor)
        runner, close = start_graph(context, executor, workdir)
        spin_once = lambda: executor.spin_once(timeout_sec=0.05)  # noqa: E731
        try:
            runner.start(first)
            _wait(spin_once, lambda: _label_path_ready(monitor), runner.check, ready_timeout_s,
                  ready_what)
            runner.start(sims)
            _spin_until_done(spin_once, runner.check, monitor, expected, timeout_s)
            if monitor_kwargs and monitor_kwargs.get('decisions'):
                _drain_decisions(spin_once, monitor)
            return monitor.report()
        except NodeFailure as exc:
            raise RuntimeError(str(exc)) from None
        finally:
            close()
            release_executor(executor)       # before the monitor is destroyed
            monitor.destroy_node()


def _spin_until_done(spin_once, check, monitor, expected: int, timeout_s: float):
    """Spin until every expected frame is labelled, or nothing new arrived for 2 s, or timeout;
    ``check()`` raises when a node of the graph has failed."""
    deadline = time.monotonic() + timeout_s
    last_count, last_change = -1, time.monotonic()
    while time.monotonic() < deadline and not STOP_REQUESTED.is_set():
        spin_once()
        check()
        count = monitor.matched
        if count >= expected:
            return
        if count != last_count:
            last_count, last_change = count, time.monotonic()
        elif count > 0 and time.monotonic() - last_change > 2.0:
            return


def _drain_decisions(spin_once, monitor, quiet_s: float = 0.5):
    """A press's decision follows its frame's label: spin until no decision came for
    ``quiet_s`` (the last press may decide on its last frame)."""
    last, since = len(monitor.decisions), time.monotonic()
    while time.monotonic() - since < quiet_s and not STOP_REQUESTED.is_set():
        spin_once()
        if len(monitor.decisions) != last:
            last, since = len(monitor.decisions), time.monotonic()


def main(argv=None):
    streaming = [False]

    def on_signal(signum):
        # Preparing (simulation, training): Python's usual Ctrl-C. Streaming: a stop request, so
        # the spin loop ends between callbacks, the graph is closed and the partial result printed.
        if not streaming[0]:
            raise KeyboardInterrupt
    with StopRequest(on_signal=on_signal):
        return _demo(sys.argv[1:] if argv is None else argv, streaming)


def _demo(argv, streaming):
    apply_ros_defaults()
    args = parse_args(argv)

    def log(text):
        print(f'[demo] {text}', file=sys.stderr, flush=True)

    started = time.monotonic()
    try:
        setup = prepare(args, log)
    except (ValueError, OSError) as exc:
        log(f'error: {exc}')
        return 2
    try:
        graph = demo_graph(args, setup)
    except (FileNotFoundError, ValueError) as exc:
        log(f'error: {exc}')
        return 2
    expected = sum(n.parameters.get('max_frames', 0) for n in graph.nodes
                   if n.executable == 'simulator_node')
    mode = (f'{len(graph.nodes)} processes' if args.processes
            else f'one process, one {args.executor} executor')
    if args.press:
        per = press_frames(args)
        log(f'streaming {expected // per} held-out presses of {per} frames '
            f'({args.press_duration_ms:g} ms to 10 mm) at {args.rate:g} Hz ({mode})')
        on_match = None
        monitor_kwargs = {'decisions': True, 'on_decision': _press_printer(args.quiet)}
    else:
        log(f'streaming {expected} held-out touches at {args.rate:g} Hz ({mode})')
        on_match, monitor_kwargs = _printer(args.quiet), None
    timeout_s = 60.0 + 3.0 * expected / args.rate
    streaming[0] = True
    try:
        if args.processes:
            report = run_processes(graph, expected, on_match, timeout_s, monitor_kwargs)
        else:
            report = run_in_process(graph, expected, on_match, timeout_s, args.executor,
                                    monitor_kwargs)
    except RuntimeError as exc:
        log(f'error: {exc}')
        return 1
    except Interrupted:
        log('interrupted before the touches streamed')
        return EXIT_INTERRUPTED
    summary = dict(report.as_dict(), mode=mode, m=setup.m, expected_frames=expected,
                   rate_hz=args.rate, wall_s=time.monotonic() - started)
    print(f"\naccuracy {summary['accuracy']:.1%} ({report.correct}/{report.labelled} frames), "
          f"{summary['missing']} unlabelled, {report.duplicates} duplicate labels\n"
          f"end-to-end loss by stamp: {report.missing} frame(s) without a label; lost on the way "
          f"to the monitor: {report.lost_truths} truth(s), {report.lost_labels} label(s)\n"
          f"{summary['frames_per_s']:.1f} frames/s, latency p50 {summary['latency_p50_ms']:.2f} "
          f"ms, p99 {summary['latency_p99_ms']:.2f} ms (frame stamp -> label), "
          f"total {summary['wall_s']:.1f} s")
    if args.press:
        print(press_summary(report, expected // press_frames(args)))
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2) + '\n')
    if STOP_REQUESTED.is_set():
        log(f'interrupted after {report.labelled} of {expected} touches')
        return EXIT_INTERRUPTED
    return 0 if report.labelled == expected and report.duplicates == 0 else 1


def press_summary(report, presses: int) -> str:
    """The ``--press`` summary line: presses decided correctly (of those streamed: an undecided
    press counts as wrong), median and 90th percentile decision time after contact onset."""
    decided = report.decisions
    correct = sum(d.correct for d in decided)
    times = np.array([d.time_since_onset_s * 1000 for d in decided])
    median = f'{np.median(times):.1f} ms' if times.size else 'n/a'
    p90 = f'{np.percentile(times, 90):.1f} ms' if times.size else 'n/a'
    accuracy = correct / presses if presses else float('nan')
    return (f'presses: accuracy {accuracy:.1%} ({correct}/{presses} decided correctly), '
            f'{len(decided)} decided, {presses - len(decided)} undecided; decision time after '
            f'contact onset: median {median}, p90 {p90}')


if __name__ == '__main__':
    sys.exit(main())
