"""Soak test: push N frames through simulator -> compressor -> classifier in one process.

The graph is the demo's in-process graph (``tactile_bringup.demo.run_in_process``): the real
SimulatorNode, CompressorNode and ClassifierNode plus the LabelMonitor on ONE executor
(``--executor``, default rclpy's C++ EventsExecutor), the simulator added only once the
classifier has accepted the latched spec. Unlike the demo, the monitor's per-frame records are
tallied and pruned as the stream goes, so a million frames do not accumulate a million records
(that would be the benchmark's own memory growth, not the nodes').

Reported: frames published, frames without a label (dropped), duplicate labels, orphan labels,
accuracy, the achieved frame rate, and resident memory (VmRSS of this process, from
/proc/self/status) at the start of streaming, every ``--report-every`` frames and at the end.

    .venv/bin/python benchmarks/soak.py                         # 1,000,000 frames at 1000 Hz
    .venv/bin/python benchmarks/soak.py --frames 20000 --rate 500 --out benchmarks/results/soak.json

Exit code 0 iff no frame was dropped, none duplicated, and RSS grew by less than
``--max-growth`` (fraction of the start value, default 0.10) -- or ``--max-growth-mb``.
"""

from __future__ import annotations

import argparse
import sys
import time

from tactile_common.ros.env import apply_ros_defaults

from benchlib import Recorder, add_out_argument

apply_ros_defaults()

OBJECTS_DEFAULT = None  # all 16 classes


def rss_mb() -> float:
    """Resident set size of this process in MiB (VmRSS)."""
    with open('/proc/self/status') as f:
        for line in f:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    return float('nan')


def train_model(path_stem, objects, m: int, phi_seed: int, train_seed: int):
    """A compressed DAGSVM on every 24th perturbation of the objects (fresh noise seed)."""
    import numpy as np

    from tactile_classify.core.dagsvm import DAGSVM
    from tactile_classify.core.features import FeatureSpec
    from tactile_classify.core.model_io import save_model
    from tactile_cs.core.sbhe import make_operator
    from tactile_sim.core.dataset import generate_dataset
    from tactile_sim.core.objects import CLASS_NAMES

    names = tuple(objects) if objects else CLASS_NAMES
    ds = generate_dataset(names, resolutions=(64,), perturbations=np.arange(0, 360, 24),
                          seed=train_seed, progress=False)
    op = make_operator('sbhe', n=4096, m=m, block_size=32, seed=phi_seed)
    X = op.apply(ds.raw[64].reshape(len(ds), -1))
    y = np.array([CLASS_NAMES.index(ds.class_names[k]) for k in ds.labels])
    # the soak tests the graph, not the protocol: keep the model its README numbers were measured
    # with
    model = DAGSVM(C=0.05, standardize=True).fit(X, y)
    npz, _ = save_model(model, FeatureSpec.compressed(op.spec), path_stem, class_names=CLASS_NAMES)
    return str(npz)


class Tally:
    """Running counts over LabelMonitor.records; :meth:`prune` folds settled frames into the counts
    and deletes them (a frame is settled once its stamp is ``horizon_ns`` older than the newest)."""

    def __init__(self, monitor, horizon_ns: int):
        self.monitor = monitor
        self.horizon_ns = horizon_ns
        self.frames = self.labelled = self.duplicates = self.orphans = self.correct = 0
        self.first_stamp = self.last_stamp = None

    def _fold(self, stamp, record):
        if record.truth is None:
            self.orphans += len(record.predictions)
            return
        self.frames += 1
        self.first_stamp = stamp if self.first_stamp is None else min(self.first_stamp, stamp)
        self.last_stamp = stamp if self.last_stamp is None else max(self.last_stamp, stamp)
        if record.predictions:
            self.labelled += 1
            self.duplicates += len(record.predictions) - 1
            self.correct += record.predictions[0][0] == record.truth

    def prune(self, final: bool = False):
        records = self.monitor.records
        if not records:
            return
        newest = max(records)
        cutoff = newest + 1 if final else newest - self.horizon_ns
        for stamp in [s for s in records if s < cutoff]:
            self._fold(stamp, records.pop(stamp))

    def as_dict(self) -> dict:
        span = ((self.last_stamp - self.first_stamp) / 1e9
                if self.frames > 1 and self.last_stamp is not None else 0.0)
        return {'frames': self.frames, 'labelled': self.labelled,
                'dropped': self.frames - self.labelled, 'duplicates': self.duplicates,
                'orphans': self.orphans, 'correct': self.correct,
                'accuracy': self.correct / self.labelled if self.labelled else float('nan'),
                'rate_achieved_hz': (self.frames - 1) / span if span > 0 else float('nan')}


def run_soak(frames: int, rate: float, *, model_path: str, objects=None, poses_per_object: int = 10,
             sim_seed: int = 1, m: int = 64, phi_seed: int = 0, report_every: int = 100_000,
             log=print, timeout_s: float | None = None, executor_kind: str = 'events') -> dict:
    """Stream ``frames`` frames through the in-process graph; return the summary dict."""
    import rclpy
    from rclpy.parameter import Parameter

    from tactile_bringup.demo import wait_for_label_path
    from tactile_classify.nodes.classifier_node import ClassifierNode
    from tactile_classify.nodes.label_monitor import LabelMonitor
    from tactile_common.ros.middleware.rclpy_events import make_executor
    from tactile_cs.nodes.compressor_node import CompressorNode
    from tactile_sim.core.objects import CLASS_NAMES
    from tactile_sim.nodes.simulator_node import SimulatorNode

    def overrides(d):
        return [Parameter(k, value=v) for k, v in d.items()]

    sim_params = {'objects': list(objects) if objects else list(CLASS_NAMES),
                  'rate_hz': float(rate),
                  'seed': sim_seed, 'poses_per_object': poses_per_object, 'max_frames': frames}
    context = rclpy.Context()
    rclpy.init(context=context)
    executor = make_executor(executor_kind, context)
    nodes = []
    samples = []
    try:
        monitor = LabelMonitor(context=context)
        compressor = CompressorNode(context=context,
                                    parameter_overrides=overrides({'m': m, 'seed': phi_seed}))
        classifier = ClassifierNode(context=context,
                                    parameter_overrides=overrides({'model_path': model_path}))
        nodes += [monitor, compressor, classifier]
        for node in nodes:
            executor.add_node(node)
        wait_for_label_path(executor, classifier, monitor)
        simulator = SimulatorNode(context=context, parameter_overrides=overrides(sim_params))
        nodes.append(simulator)
        executor.add_node(simulator)
        tally = Tally(monitor, horizon_ns=int(2e9))
        rss_start = rss_mb()
        samples.append((0, rss_start))
        log(f'[soak] streaming {frames} frames at {rate:g} Hz; VmRSS at start {rss_start:.1f} MiB')
        t0 = time.monotonic()
        timeout_s = timeout_s if timeout_s is not None else 60.0 + 3.0 * frames / rate
        next_report, next_prune = report_every, time.monotonic() + 1.0
        last_progress, last_count = time.monotonic(), -1
        while time.monotonic() - t0 < timeout_s:
            executor.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            if now >= next_prune:
                tally.prune()
                next_prune = now + 1.0
            published = simulator.counter.published
            if published >= next_report:
                samples.append((published, rss_mb()))
                log(f'[soak] {published:9d} frames published, {tally.labelled:9d} labelled '
                    f'(settled), VmRSS {samples[-1][1]:.1f} MiB')
                next_report += report_every
            if published >= frames:
                labelled = monitor.matched
                if labelled >= frames:
                    break
                if labelled != last_count:
                    last_count, last_progress = labelled, now
                elif now - last_progress > 2.0:
                    break  # nothing new for 2 s: the rest is lost
        wall = time.monotonic() - t0
        tally.prune(final=True)
        rss_end = rss_mb()
        samples.append((simulator.counter.published, rss_end))
        out = tally.as_dict()
        out.update(frames_requested=frames, frames_published=simulator.counter.published,
                   target_rate_hz=rate, wall_s=wall, rss_start_mb=rss_start, rss_end_mb=rss_end,
                   rss_max_mb=max(s[1] for s in samples),
                   rss_growth_mb=rss_end - rss_start,
                   rss_growth_frac=(rss_end - rss_start) / rss_start, rss_samples=samples,
                   # dropped.overrun = slots skipped, never published
                   simulator=simulator.counter.snapshot(),
                   compressor=compressor.counter.snapshot(),
                   classifier=classifier.counter.snapshot(),
                   classifier_spec_state=classifier.spec_state)
        # frames the simulator published whose truth never reached the monitor also count as drops
        out['dropped'] += max(0, out['frames_published'] - out['frames'])
        return out
    finally:
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        context.try_shutdown()


def main(argv=None) -> int:
    import tempfile
    from pathlib import Path

    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--frames', type=int, default=1_000_000,
                   help='frames to stream (default 1,000,000)')
    p.add_argument('--rate', type=float, default=1000.0, help='simulator rate, Hz (default 1000)')
    p.add_argument('--objects', nargs='+', default=None, help='class ids (default: all 16)')
    p.add_argument('--poses-per-object', type=int, default=10,
                   help='distinct poses per object, cycled (default 10)')
    p.add_argument('--model', default=None,
                   help='compressed model to use (default: train a small one)')
    p.add_argument('--report-every', type=int, default=100_000, help='RSS sample interval, frames')
    p.add_argument('--max-growth', type=float, default=0.10,
                   help='allowed RSS growth fraction (0.10)')
    p.add_argument('--max-growth-mb', type=float, default=None,
                   help='allowed RSS growth in MiB instead')
    p.add_argument('--executor', choices=['single', 'events'], default='events',
                   help='in-process executor (default events: rclpy\'s C++ EventsExecutor)')
    add_out_argument(p, 'soak')
    args = p.parse_args(argv)
    rec = Recorder('soak', args)
    if args.frames < 1 or args.rate <= 0:
        p.error('--frames and --rate must be positive')

    def log(text):
        print(text, file=sys.stderr, flush=True)

    with tempfile.TemporaryDirectory() as tmp:
        model = args.model
        if model is None:
            log('[soak] training a small compressed model (m = 64, every 24th pose) ...')
            model = train_model(Path(tmp) / 'soak_model', args.objects, 64, 0, 11)
        r = run_soak(args.frames, args.rate, model_path=model, objects=args.objects,
                     poses_per_object=args.poses_per_object, report_every=args.report_every,
                     log=log, executor_kind=args.executor)
    growth_ok = (r['rss_growth_mb'] < args.max_growth_mb if args.max_growth_mb is not None
                 else r['rss_growth_frac'] < args.max_growth)
    ok = r['dropped'] == 0 and r['duplicates'] == 0 and growth_ok
    print(f"soak: {r['frames_published']} frames published at {r['rate_achieved_hz']:.1f} Hz "
          f"achieved (target {args.rate:g}) in {r['wall_s']:.1f} s; dropped {r['dropped']}, "
          f"duplicates {r['duplicates']}, orphans {r['orphans']}, accuracy {r['accuracy']:.1%}; "
          f"VmRSS {r['rss_start_mb']:.1f} -> {r['rss_end_mb']:.1f} MiB "
          f"({100 * r['rss_growth_frac']:+.1f} %, max {r['rss_max_mb']:.1f}) -> "
          f"{'PASS' if ok else 'FAIL'}")
    rec.save(dict(r, passed=ok))
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
