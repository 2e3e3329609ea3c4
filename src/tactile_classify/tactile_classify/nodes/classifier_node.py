"""classifier_node: labels each tactile frame from its compressed measurements (or raw image).

``model_path`` names a model written by ``train`` / ``save_model``. For a ``compressed`` model the
node waits for the compressor's latched ``tactile/measurement_spec`` (any start order: by default
forever, logging every few seconds what it waits for and on which resolved topic; a positive
``spec_timeout_s`` gives up after that many seconds with exit code 3) and refuses to start (exit
code 3) if its Phi is not the one the model was trained on; at runtime a foreign spec is reported
and measurements whose frame_id is another Phi's fingerprint are dropped. The same holds for the
measurement chain the spec names (ADC, noise, gains; ``tactile_cs.core.chain.chain_mismatch``): a
model trained through one chain refuses a spec of another, naming both; at runtime every
measurement is then dropped as ``foreign_chain`` (the frame_id names Phi only) until the spec is
the model's again. For a ``raw`` /
``block_average`` model it classifies ``tactile/image`` directly. The wait runs on the node's own
timer, so the node can share one executor with the compressor (run_graph, the demo).

Publishes ``tactile/label`` (``std_msgs/Header``: the source frame's acquisition stamp, frame_id =
predicted class id) and ``/diagnostics``. A model that carries a calibrator (``tactile train
--calibrate``) also gives ``tactile/class_probabilities`` per frame (``sensor_msgs/Image`` 32FC1
1 x M, columns in the model's class order, named by its frame_id) and, with a ``decision_rule``,
one ``tactile/decision`` per press (``std_msgs/String`` JSON): presses are the simulator's
``tactile/true_press`` (press id, contact onset); frames before the onset are not fed to the rule,
and the decision's time is measured from the onset.

A depth-binned model (``tactile train --depth-binned``: one calibrated DAGSVM per bin of the
arm's travel past the object's top) also reads ``tactile/press_travel``: each measurement frame
takes the travel of its stamp (``travel_tolerance_s``: or the nearest within it) from a bounded
buffer (``travel_buffer``), is labelled and given probabilities by its bin's model and
calibrator, and feeds the press's decision rule while the travel is past the top. A frame with
no travel is dropped (``dropped.no_travel`` on /diagnostics; WARN while frames find none).
"""

from __future__ import annotations

import json
import sys
import time
from collections import OrderedDict, deque
from dataclasses import replace

import numpy as np
from rclpy.node import Node
from std_msgs.msg import String

from tactile_classify.core.model_io import load_any_model
from tactile_classify.core.partial import DepthBinnedClassifier
from tactile_classify.core.stamps import StampBuffer
from tactile_common.core.images import block_average
from tactile_common.ros import topics
from tactile_common.ros.conversions import (
    MessageError,
    image_cdr_to_array,
    image_view,
    image_view_to_array,
)
from tactile_common.ros.diagnostics import (
    ERROR,
    WARN,
    DiagnosticsPublisher,
    DropCounter,
    warn_drop,
)
from tactile_common.ros.node_main import run_node
from tactile_common.ros.params import (
    FORCE_LIMIT_PARAMS,
    INPUT_HEALTH_PARAMS,
    RELIABLE_INPUT_PARAM,
    Param,
    StartupError,
    declare,
    force_limits_problem,
)
from tactile_common.ros.qos import LOSSLESS_QOS
from tactile_common.ros.wire import HeaderOut, ImageOut
from tactile_cs.core.chain import chain_mismatch
from tactile_cs.core.spec import MeasurementSpec

#: Exit code when the compressor's measurement spec is missing or not the model's.
EXIT_SPEC = 3
WAIT_CHECK_PERIOD_S = 0.1
WAIT_LOG_PERIOD_S = 5.0   # how often a waiting classifier says what it waits for
FULL_SIDE = 64  # block_average models average the full 64 x 64 image
SPEC_FIELDS = ('kind', 'n', 'm', 'block_size', 'seed', 'version', 'checksum')
DECISION_RULES = ('consecutive', 'sequential', 'none')
#: press truths kept for frames still on their way (a frame's truth usually comes first)
MAX_PENDING_PRESS_TRUTHS = 10000
#: depth-binned models: frames held for their travel (it may come a moment after the frame)
MAX_WAITING_FRAMES = 50

PARAMS = (
    Param('model_path', '',
          'Model to load (the .npz or .json written by train/save_model). Required.',
          check=lambda v: None if v else 'is required (path of a model written by train)',
          read_only=True),
    Param('catalogue', '', "Object catalogue (tactile_sim YAML) the model must have been trained "
          "on: the node refuses a model whose classes differ, naming both; '' = no check.",
          read_only=True),
    Param('spec_timeout_s', 0.0, 'Compressed models: seconds to wait at startup for the latched '
          'tactile/measurement_spec before giving up with exit code 3; 0 = wait forever (the '
          'compressor may start later).', range=(0.0, 1e6), read_only=True),
    Param('decision_rule', 'consecutive', "Models with a calibrator: one decision per press "
          "(tactile/decision) by 'consecutive' (the same class with probability >= "
          "decision_threshold on decision_frames frames in a row) or 'sequential' (the posterior "
          "of the press's accumulated evidence reaches decision_threshold); 'none': no decisions.",
          choices=DECISION_RULES, read_only=True),
    Param('decision_threshold', 0.9, 'Probability a decision needs (a higher one: later, more '
          'often right).', range=(0.01, 1.0), read_only=True),
    Param('decision_frames', 3, "Rule 'consecutive': frames in a row over the threshold; rule "
          "'sequential': frames since contact onset before it may decide.", range=(1, 100000),
          read_only=True),
    Param('travel_buffer', 2000, 'Depth-binned models: travels (tactile/press_travel) kept for '
          'frames still on their way (2 s at 1 kHz); the oldest stamps go first.',
          range=(1, 1000000), read_only=True),
    Param('travel_tolerance_s', 0.0, "Depth-binned models: a frame takes the travel of its own "
          'stamp (0, as the simulator stamps them) or the nearest within this many seconds (an '
          'arm sampled on its own clock); a frame with none is dropped (dropped.no_travel).',
          range=(0.0, 1.0), read_only=True),
    Param('evidence_weight', 1.0, "Rule 'sequential': weight of each frame's log-probabilities "
          '(1: frames taken as independent; below 1 tempers the evidence of correlated frames).',
          range=(1e-6, 1.0), read_only=True),
) + tuple(replace(p, read_only=True) for p in FORCE_LIMIT_PARAMS) + INPUT_HEALTH_PARAMS + (
    RELIABLE_INPUT_PARAM,)  # raw models read /tactile/image


def spec_differences(expected: MeasurementSpec, got: MeasurementSpec) -> str:
    """``'seed 0 vs 1, checksum 1a2b... vs 3c4d...'`` (model's value first)."""
    diffs = []
    for name in SPEC_FIELDS:
        a, b = getattr(expected, name), getattr(got, name)
        if a != b:
            if name == 'checksum':
                a, b = a[:16] + '...', b[:16] + '...'
            diffs.append(f'{name} {a} vs {b}')
    return ', '.join(diffs) or 'none'


class ClassifierNode(Node):
    """Measurements (or images) in, one ``Header`` label per frame out."""

    def __init__(self, **kwargs):
        super().__init__('classifier_node', **kwargs)
        self.p = declare(self, PARAMS, cross_check=force_limits_problem)
        try:
            self.model, self.features = load_any_model(self.p['model_path'])
        except (ValueError, OSError) as exc:  # InvalidFileError names the file
            raise StartupError(f'cannot load model_path {self.p["model_path"]!r}: {exc}') from None
        names = self.model.class_names_  # saved with the model (load_model validates them)
        if self.p['catalogue']:
            self._check_catalogue(tuple(names))
        self._names = {c: names[int(c)] for c in self.model.classes_}
        self.counter = DropCounter()
        self.binned = isinstance(self.model, DepthBinnedClassifier)
        # a depth-binned model calibrates each bin itself
        self.calibrator = None if self.binned else getattr(self.model, 'calibrator_', None)
        self._proba_pub = self._decision_pub = self._press_sub = self._stream = None
        self._travel_sub = None
        self.decisions = 0
        if self.binned:
            self._setup_travel()
        if self.calibrator is not None or self.binned:
            self._proba_classes = (self.model if self.binned else self.calibrator).classes_
            self._setup_probabilities()
        self.spec_state = 'waiting'       # 'waiting' | 'matched' | 'mismatch' | 'chain_mismatch'
        self.startup_error = None         # StartupError when the first spec is not the model's
        self._sub = None
        self._label_pub = topics.LABEL.publisher(self)
        self._label_out = HeaderOut(self._label_pub)
        self._diag = DiagnosticsPublisher(self, self.counter, status_fn=self._status,
                                          extra_fn=lambda: {'model': self.p['model_path'],
                                                            'spec_state': self.spec_state,
                                                            'decisions': self.decisions,
                                                            'model_kind': ('depth_binned'
                                                                           if self.binned
                                                                           else 'dagsvm'),
                                                            'input': self._input_topic,
                                                            'output': self._label_pub.topic_name})
        kind = self.features.kind
        self._input_topic = self.resolve_topic_name(
            (topics.MEASUREMENTS if kind == 'compressed' else topics.IMAGE).name)
        if kind == 'compressed':
            self.expected = self.features.measurement
            self.fingerprint = self.expected.fingerprint
            self._diag.hardware_id = self.fingerprint
            self._spec_sub = topics.MEASUREMENT_SPEC.subscription(self, self._on_spec)
            self._wait_started = time.monotonic()
            self._next_wait_log = self._wait_started + WAIT_LOG_PERIOD_S
            self._wait_timer = self.create_timer(WAIT_CHECK_PERIOD_S, self._check_spec_wait)
            self.get_logger().info(f'model {self.p["model_path"]} ({kind}, m={self.expected.m}, '
                                   f'{self.fingerprint}): waiting for {self._spec_sub.topic_name} '
                                   f'({self._wait_limit_text()})')
        elif kind in ('raw', 'block_average'):
            self.spec_state, self.fingerprint = 'matched', None
            side = self.features.n_side  # raw: the input side; block_average: the output side
            self._block = side if kind == 'block_average' else None
            if kind == 'block_average':
                side = FULL_SIDE
            self._image_shape = (side, side)
            self._sub = topics.IMAGE.subscription(self, self._on_image, self._input_qos(),
                                                  raw=True)
            self.get_logger().info(f'model {self.p["model_path"]} ({kind}, {side}x{side} input, '
                                   f'dim {self.features.dim}): {self._sub.topic_name} -> '
                                   f'{self._label_pub.topic_name}')
        else:
            raise StartupError(f'model {self.p["model_path"]}: unsupported feature kind {kind!r}')
        if self.binned:
            self.get_logger().info(
                f'depth-binned model: {len(self.model.models_)} bins of the travel on '
                f'{self._travel_sub.topic_name} over ({self.model.bin_edges()[0] * 1000:g}, '
                f'{self.model.bin_edges()[-1] * 1000:g}] mm')
        if self.calibrator is None and not self.binned:
            self.get_logger().info('the model has no calibrator (tactile train --calibrate): '
                                   'labels only, no class probabilities or decisions')
        else:
            self.get_logger().info(
                f'class probabilities ({type(self.calibrator or self.model).__name__}) on '
                f'{self._proba_pub.topic_name}' + (
                    '' if self._decision_pub is None else
                    f'; one decision per press of {self._press_sub.topic_name} '
                    f"({self.p['decision_rule']}, threshold {self.p['decision_threshold']:g}) on "
                    f'{self._decision_pub.topic_name}'))

    def _setup_probabilities(self):
        """Probabilities per frame; a decision rule and the press truths, unless 'none'."""
        from tactile_classify.core.calibration import pair_scores
        from tactile_classify.core.early import ConsecutiveRule, SequentialRule
        self._pair_scores = pair_scores
        self._class_order = ','.join(self._names[c] for c in self._proba_classes)
        self._proba_pub = topics.PROBABILITIES.publisher(self)
        self._proba_out = ImageOut(self._proba_pub)
        p = self.p
        rule = p['decision_rule']
        if rule == 'none':
            return
        if rule == 'consecutive':
            self._rule = ConsecutiveRule(threshold=p['decision_threshold'], k=p['decision_frames'])
        else:
            self._rule = SequentialRule(threshold=p['decision_threshold'],
                                        weight=p['evidence_weight'],
                                        min_frames=p['decision_frames'])
        self._stream = self._rule.stream()
        self._press_truths: OrderedDict[int, tuple[int, int]] = OrderedDict()
        self._press = None            # (press id, onset ns) of the press being decided
        self._decision_pub = topics.DECISION.publisher(self)
        # the press truth is optional (a skin streams no truth): its silence is no health
        # problem, so its monitor stays out of the node's inputs
        self._press_sub = topics.TRUE_PRESS.subscription(self, self._on_press_truth,
                                                         counter=DropCounter())

    def _setup_travel(self):
        """Depth-binned models: the travel per frame, matched by stamp."""
        p = self.p
        self._travel = StampBuffer(p['travel_buffer'], round(p['travel_tolerance_s'] * 1e9))
        edges = self.model.bin_edges()
        # a travel outside the bins labels with the nearest bin; only travel past the top
        # (the first edge) feeds the decision rule
        self._top, self._lo, self._hi = edges[0], np.nextafter(edges[0], np.inf), edges[-1]
        self.unmatched_run = 0       # frames in a row dropped without a travel (health)
        self._waiting = deque()      # (stamp ns, features, sec, nanosec) in arrival order
        self._newest_travel = -1
        self._travel_sub = topics.PRESS_TRAVEL.subscription(self, self._on_travel)

    def _on_travel(self, msg):
        z = msg.point.z
        if not np.isfinite(z):
            count = self.counter.drop('bad_travel')
            self.get_logger().warning(f'dropped {self._travel_sub.topic_name}: travel {z!r} is '
                                      f'not finite ({count} dropped)', throttle_duration_sec=5.0)
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self._travel.add(stamp, z)
        self._newest_travel = max(self._newest_travel, stamp)
        if self._waiting:
            self._flush_waiting()

    def _on_press_truth(self, msg):
        try:
            press_id = int(msg.source)
        except ValueError:
            count = self.counter.drop('bad_press_truth')
            self.get_logger().warning(
                f'dropped {self._press_sub.topic_name}: source {msg.source[:40]!r} is not a press '
                f'id ({count} dropped)', throttle_duration_sec=5.0)
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        onset = msg.time_ref.sec * 1_000_000_000 + msg.time_ref.nanosec
        truths = self._press_truths
        truths[stamp] = (press_id, onset)
        if len(truths) > MAX_PENDING_PRESS_TRUTHS:
            truths.popitem(last=False)

    def _decide(self, proba: np.ndarray, sec: int, nanosec: int, feed: bool = True):
        """Feed one frame's probabilities to the press's rule (unless not ``feed``: a frame
        before the top) and publish its decision once; every frame keeps the press current."""
        stamp = sec * 1_000_000_000 + nanosec
        truth = self._press_truths.pop(stamp, None)
        if truth is not None and (self._press is None or truth[0] != self._press[0]):
            self._press = truth
            self._stream.reset()
        if self._press is None:
            return
        press_id, onset = self._press
        if onset == 0 or stamp < onset or not feed:   # no contact (yet): nothing to decide on
            return
        d = self._stream.update(proba, (stamp - onset) / 1e9)
        if d is None:
            return
        name = self._names[self._proba_classes[d.label]]
        msg = String()
        msg.data = json.dumps({
            'press': press_id, 'class': name, 'confidence': round(d.confidence, 6),
            'time_since_onset_s': d.time, 'frames': d.frame + 1, 'rule': self.p['decision_rule'],
            'threshold': self.p['decision_threshold'],
            'stamp': {'sec': sec, 'nanosec': nanosec},
            'onset': {'sec': onset // 1_000_000_000, 'nanosec': onset % 1_000_000_000}})
        self._decision_pub.publish(msg)
        self.decisions += 1

    def _input_qos(self):
        return LOSSLESS_QOS if self.p['reliable_input'] else None

    def _wait_limit_text(self) -> str:
        t = self.p['spec_timeout_s']
        return f'spec_timeout_s = {t:g} s' if t > 0 else 'spec_timeout_s = 0: waiting indefinitely'

    def _check_spec_wait(self):
        """Timer while no spec has arrived: log every WAIT_LOG_PERIOD_S what is missing; give
        up (``startup_error``, exit code 3) once a positive ``spec_timeout_s`` has passed."""
        if self.spec_state != 'waiting':
            self._wait_timer.cancel()
            return
        now = time.monotonic()
        waited, timeout = now - self._wait_started, self.p['spec_timeout_s']
        if timeout > 0 and waited >= timeout:
            self._wait_timer.cancel()
            text = (f'no {self._spec_sub.topic_name} within spec_timeout_s = {timeout:g} s (is '
                    f'compressor_node running in this namespace, on this ROS_DOMAIN_ID?); the '
                    f'model expects {self.fingerprint}')
            self.get_logger().error(text)
            self.startup_error = StartupError(text, EXIT_SPEC, logged=True)
        elif now >= self._next_wait_log:
            self._next_wait_log = now + WAIT_LOG_PERIOD_S
            self.get_logger().info(
                f'still waiting for the latched measurement spec {self.fingerprint} on '
                f'{self._spec_sub.topic_name} ({waited:.0f} s, {self._spec_sub.topic_name} has '
                f'{self.count_publishers(self._spec_sub.topic_name)} publisher(s); '
                f'{self._wait_limit_text()})')

    def _check_catalogue(self, model_names: tuple) -> None:
        from tactile_sim.core.catalogue import load_catalogue
        try:
            cat_names = load_catalogue(self.p['catalogue']).class_names
        except (ValueError, OSError) as exc:
            raise StartupError(f'cannot load catalogue: {exc}') from None
        if tuple(cat_names) != model_names:
            raise StartupError(
                f"model {self.p['model_path']} has classes ({', '.join(model_names)}) but "
                f"catalogue {self.p['catalogue']} has ({', '.join(cat_names)}); train the model "
                "with "
                '--catalogue on the same file')

    def _status(self):
        if self.spec_state == 'mismatch':
            return ERROR, f'measurement spec is not the model\'s ({self.fingerprint})'
        if self.spec_state == 'chain_mismatch':
            return ERROR, (f'measurement chain is not the model\'s (model '
                           f'{self.expected.chain_spec.describe()!r}, compressor '
                           f'{self._got_chain.describe()!r}): dropping every measurement')
        if self.spec_state == 'waiting':   # labels nothing until the spec comes
            topic = self._spec_sub.topic_name
            return WARN, (f'waiting for the measurement spec {self.fingerprint} on {topic} '
                          f'({time.monotonic() - self._wait_started:.0f} s, '
                          f'{self.count_publishers(topic)} publisher(s)): labelling nothing')
        if self.binned and self.unmatched_run:
            topic = self._travel_sub.topic_name
            return WARN, (f'depth-binned model: no travel on {topic} for the last '
                          f'{self.unmatched_run} frame(s) ({self.count_publishers(topic)} '
                          'publisher(s)): dropping them')
        return None

    def _on_spec(self, msg: String):
        try:
            spec = MeasurementSpec.from_json(msg.data)
        except ValueError as exc:
            count = self.counter.drop('bad_spec')
            self.get_logger().error(f'ignored invalid {self._spec_sub.topic_name}: {exc} ({count} '
                                    'so far)')
            return
        chain_text = None
        if spec.checksum == self.expected.checksum:
            chain_text = chain_mismatch(self.expected.chain, spec.chain,
                                        expected_is=f'the model {self.p["model_path"]} was '
                                                    'trained through',
                                        got_is='the compressor publishes')
        if chain_text is not None:
            self._got_chain = spec.chain_spec
            if self.spec_state == 'waiting':
                self.startup_error = StartupError(chain_text + '; refusing to start', EXIT_SPEC,
                                                  logged=True)
                self.get_logger().error(chain_text + '; refusing to start')
            else:
                self.get_logger().error(chain_text + '; every measurement will be dropped until '
                                        "the spec is the model's")
            self.spec_state = 'chain_mismatch'
            return
        if spec.checksum == self.expected.checksum:
            if self.spec_state != 'matched':
                self.get_logger().info(
                    f'measurement spec {spec.fingerprint} matches the model; classifying '
                    f'{self.resolve_topic_name(topics.MEASUREMENTS.name)} -> '
                    f'{self._label_pub.topic_name}')
            self.spec_state = 'matched'
            if self._sub is None:
                self._sub = topics.MEASUREMENTS.subscription(self, self._on_measurement,
                                                              self._input_qos(), raw=True)
            return
        text = (f'measurement spec mismatch: the compressor publishes {spec.fingerprint}, the '
                f'model {self.p["model_path"]} was trained on {self.fingerprint} (model vs '
                f'compressor: {spec_differences(self.expected, spec)})')
        if self.spec_state == 'waiting':
            self.startup_error = StartupError(text + '; refusing to start', EXIT_SPEC, logged=True)
            self.get_logger().error(text + '; refusing to start')
        else:
            self.get_logger().error(text + '; measurements from another Phi will be dropped')
        self.spec_state = 'mismatch'

    def _on_measurement(self, cdr: bytes):
        self.counter.received += 1
        try:
            if self.spec_state == 'chain_mismatch':
                count = self.counter.drop('foreign_chain')
                self.get_logger().warning(
                    f'dropped measurements through another measurement chain '
                    f'({self._got_chain.describe()!r}; the model expects '
                    f'{self.expected.chain_spec.describe()!r}; {count} dropped)',
                    throttle_duration_sec=5.0)
                return
            view = image_view(cdr)
            if view.frame_id != self.fingerprint:
                count = self.counter.drop('foreign_phi')
                self.get_logger().warning(
                    f"dropped measurements from another Phi: frame_id '{view.frame_id}', model "
                    f'expects {self.fingerprint} ({count} dropped)', throttle_duration_sec=5.0)
                return
            y = image_view_to_array(view, (1, self.expected.m))
        except (MessageError, ValueError) as exc:
            warn_drop(self.get_logger(), self.counter, self._sub.topic_name, exc)
            return
        self._publish(y, view.sec, view.nanosec)

    def _on_image(self, cdr: bytes):
        self.counter.received += 1
        p = self.p
        try:
            view, x = image_cdr_to_array(cdr, self._image_shape,
                                         value_range=(p['min_force'], p['max_force']))
        except (MessageError, ValueError) as exc:
            warn_drop(self.get_logger(), self.counter, self._sub.topic_name, exc)
            return
        if self._block is not None:
            x = block_average(x[None], self._block)[0]
        self._publish(x.reshape(1, -1), view.sec, view.nanosec)

    def _publish_binned(self, features: np.ndarray, sec: int, nanosec: int):
        """Depth-binned model: frames queue in arrival order until their travel is known."""
        self._waiting.append((sec * 1_000_000_000 + nanosec, features, sec, nanosec))
        self._flush_waiting()

    def _flush_waiting(self):
        """Classify the waiting frames whose travel came, in order; drop (``no_travel``) a
        frame whose travel was passed by a newer one (travels come in order) or that waited
        longer than MAX_WAITING_FRAMES frames."""
        tol = self._travel.tolerance_ns
        while self._waiting:
            stamp, features, sec, nanosec = self._waiting[0]
            travel = self._travel.match(stamp)
            if travel is not None:
                self._waiting.popleft()
                self._classify_binned(features, sec, nanosec, travel)
            elif stamp + tol < self._newest_travel or len(self._waiting) > MAX_WAITING_FRAMES:
                self._waiting.popleft()
                self.unmatched_run += 1
                count = self.counter.drop('no_travel')
                self.get_logger().warning(
                    f'dropped a frame: no travel of its stamp on {self._travel_sub.topic_name} '
                    f'({count} dropped)', throttle_duration_sec=5.0)
            else:
                return

    def _classify_binned(self, features: np.ndarray, sec: int, nanosec: int, travel: float):
        """The frame's travel picks the bin's model and calibrator."""
        self.unmatched_run = 0
        depth = np.array([min(max(travel, self._lo), self._hi)])
        labels, proba = self.model.predict_with_proba(features, depth)
        self._label_out.publish(sec, nanosec, self._names[labels[0]])
        self.counter.published += 1
        self._proba_out.publish(proba.astype(np.float32), sec, nanosec, self._class_order)
        if self._stream is not None:
            self._decide(proba[0], sec, nanosec, feed=travel > self._top)

    def _publish(self, features: np.ndarray, sec: int, nanosec: int):
        if self.binned:
            self._publish_binned(features, sec, nanosec)
            return
        # DAGSVM.predict is the one evaluator (~8 us for one frame: folded weights cached at load)
        label = self.model.predict(features)[0]
        self._label_out.publish(sec, nanosec, self._names[label])
        self.counter.published += 1
        if self.calibrator is not None:
            proba = self.calibrator.predict_proba(self._pair_scores(self.model, features))
            self._proba_out.publish(proba.astype(np.float32), sec, nanosec, self._class_order)
            if self._stream is not None:
                self._decide(proba[0], sec, nanosec)


def main(args=None):
    return run_node(lambda: ClassifierNode(), 'classifier_node', args, params=PARAMS)


if __name__ == '__main__':
    sys.exit(main())
