"""recovery_node: recovers the full tactile image from its compressed measurements.

Subscribes the latched ``tactile/measurement_spec`` (rebuilds Phi from it and verifies its
checksum) and ``tactile/measurements``; publishes ``tactile/recovered`` (N x N 32FC1, stamp
copied) by wavelet-sparse FISTA recovery, warm-started from the previous frame. Measurements
whose frame_id is not the current spec's fingerprint are dropped and counted.
"""

from __future__ import annotations

import math
import sys

from rclpy.node import Node
from rclpy.qos import QoSProfile
from std_msgs.msg import String

from tactile_common.ros import topics
from tactile_common.ros.conversions import MessageError, image_view, image_view_to_array
from tactile_common.ros.diagnostics import DiagnosticsPublisher, DropCounter, warn_drop
from tactile_common.ros.node_main import run_node
from tactile_common.ros.params import INPUT_HEALTH_PARAMS, Param, declare
from tactile_common.ros.qos import SENSOR_SUBSCRIBER_QOS
from tactile_common.ros.wire import ImageOut
from tactile_cs.core.recovery import WaveletRecovery
from tactile_cs.core.spec import MeasurementSpec

PARAMS = (
    Param('noise_sigma', 0.001, 'Expected taxel noise, newtons (sets the sparsity weight).',
          range=(0.0, 1.0), read_only=True),
    Param('max_iter', 300, 'FISTA iteration cap per frame.', range=(1, 100000), read_only=True),
    Param('warm_start', True, 'Start each recovery from the previous frame.', read_only=True),
    Param('frame_id', '', "frame_id of the recovered images (the skin frame); '' = derived from "
          "the node's namespace like the simulator's: 'tactile_skin' at /, 'left/tactile_skin' "
          'under /left.', check=topics.frame_id_problem, read_only=True),
    Param('queue_depth', 5, 'Measurement subscription depth; recovery is slower than the stream, '
          'so a short queue keeps the output recent (older measurements are dropped by DDS).',
          range=(1, 1000), read_only=True),
) + INPUT_HEALTH_PARAMS


class RecoveryNode(Node):
    """Spec in (latched), measurements in, recovered images out."""

    def __init__(self, **kwargs):
        super().__init__('recovery_node', **kwargs)
        self.p = declare(self, PARAMS)
        self.frame_id = self.p['frame_id'] or topics.skin_frame_id(self.get_namespace())
        self.counter = DropCounter()
        self.fingerprint = None
        self._recovery = None
        self._previous = None
        self._pub = topics.RECOVERED.publisher(self)
        self._out = ImageOut(self._pub)
        self._diag = DiagnosticsPublisher(self, self.counter,
                                          extra_fn=lambda: {'fingerprint': self.fingerprint or ''})
        self._spec_sub = topics.MEASUREMENT_SPEC.subscription(self, self._on_spec)
        qos = QoSProfile(history=SENSOR_SUBSCRIBER_QOS.history, depth=self.p['queue_depth'],
                         reliability=SENSOR_SUBSCRIBER_QOS.reliability,
                         durability=SENSOR_SUBSCRIBER_QOS.durability)
        self._sub = topics.MEASUREMENTS.subscription(self, self._on_measurement, qos, raw=True)
        # the short queue skips measurements by design: counted (lost.<topic>), but not a WARN
        self._sub.monitor.loss_expected = True
        self.get_logger().info(f'waiting for {self._spec_sub.topic_name}; recovering '
                               f'{self._sub.topic_name} -> {self._pub.topic_name}')

    def _on_spec(self, msg: String):
        try:
            spec = MeasurementSpec.from_json(msg.data)  # rebuilds Phi, verifies the checksum
            side = math.isqrt(spec.n)
            if side * side != spec.n:
                raise ValueError(f'n = {spec.n} is not a square image')
            op = spec.build()
            recovery = WaveletRecovery(op, shape=(side, side), noise_sigma=self.p['noise_sigma'],
                                       max_iter=self.p['max_iter'])
        except ValueError as exc:
            count = self.counter.drop('bad_spec')
            self.get_logger().error(f'ignored {self._spec_sub.topic_name}: {exc} ({count} so far)')
            return
        if spec.fingerprint != self.fingerprint:
            self.get_logger().info(f'measurement spec {spec.fingerprint} ({spec.kind}, n={spec.n}, '
                                   f'm={spec.m}, seed={spec.seed}): recovering {side}x{side} '
                                   'images')
        self.fingerprint, self._recovery, self._previous = spec.fingerprint, recovery, None
        self._m, self._shape = spec.m, (side, side)

    def _on_measurement(self, cdr: bytes):
        self.counter.received += 1
        try:
            view = image_view(cdr)
        except MessageError as exc:
            warn_drop(self.get_logger(), self.counter, self._sub.topic_name, exc)
            return
        if self._recovery is None or view.frame_id != self.fingerprint:
            reason = 'no_spec' if self._recovery is None else 'foreign_spec'
            count = self.counter.drop(reason)
            self.get_logger().warning(
                f"dropped measurement with frame_id '{view.frame_id}': current spec is "
                f'{self.fingerprint} ({count} dropped for {reason})', throttle_duration_sec=5.0)
            return
        try:
            y = image_view_to_array(view, (1, self._m)).reshape(-1)
        except (MessageError, ValueError) as exc:
            warn_drop(self.get_logger(), self.counter, self._sub.topic_name, exc)
            return
        x0 = self._previous if self.p['warm_start'] else None
        try:
            image = self._recovery.recover(y, x0=x0)
        except ValueError as exc:
            count = self.counter.drop('recovery_failed')
            self.get_logger().warning(f'recovery failed: {exc} ({count} so far)',
                                      throttle_duration_sec=5.0)
            return
        self._previous = image if self.p['warm_start'] else None
        self._out.publish(image, view.sec, view.nanosec, self.frame_id)
        self.counter.published += 1


def main(args=None):
    return run_node(lambda: RecoveryNode(), 'recovery_node', args, params=PARAMS)


if __name__ == '__main__':
    sys.exit(main())
