"""The viewers' one ROS node: subscriptions drained by polling, feeding a :class:`ViewerState`.

No executor runs these subscriptions. Each poll (100 Hz) takes what DDS holds: image streams
are best effort KEEP_LAST(1), so DDS itself overwrites the frames nobody looks at and the viewer
takes at most one per poll; labels (KEEP_LAST(1000)) are all taken, for the accuracy and the
confusion matrix. Class probabilities are a stream like the images (the newest is shown); the
per-press decisions are events, taken reliably with the contract's QoS. The streams and labels
are taken raw (CDR bytes): only the stamp is read (~1 us), images are deserialised when drawn.
So a viewer costs the 1 kHz graph a few hundred small takes a second, not thousands of executor
callbacks. (rclpy's EventsExecutor in these wheels raises ``SystemError``
on raw subscriptions, another reason not to spin them.)
"""

from __future__ import annotations

import math
import threading

import numpy as np
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from tactile_common.core.cdr import CdrError, read_image
from tactile_common.ros import topics
from tactile_tools.viewers.core import NodeHealth, ViewerState

#: Best effort, newest sample only: a viewer wants the newest frame, not every frame.
LATEST_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.BEST_EFFORT)
#: Labels are small and every one counts for the accuracy: a deep best-effort queue.
ALL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                     reliability=ReliabilityPolicy.BEST_EFFORT)
POLL_S = 0.01


def decode_image(cdr: bytes) -> np.ndarray | None:
    """CDR of a ``sensor_msgs/Image`` 32FC1 -> ``(H, W)`` float32, or None if not 32FC1 (read
    straight from the bytes, :mod:`tactile_common.core.cdr`)."""
    try:
        v = read_image(cdr)
    except CdrError:
        return None
    if v.encoding != '32FC1' or len(v.data) != 4 * v.height * v.width:
        return None
    return np.frombuffer(v.data, dtype='<f4').reshape(v.height, v.width).copy()


class ViewerNode(Node):
    """Subscribes the contract's image, measurement, recovered, label, pose, diagnostics, class
    probabilities and decision topics; :meth:`drain` takes what arrived and feeds the state."""

    def __init__(self, state: ViewerState, **kwargs):
        super().__init__('tactile_viewer', start_parameter_services=False, **kwargs)
        self.state = state

        def sub(topic, qos, raw=True):
            return topic.subscription(self, lambda *a: None, qos, raw=raw)
        self._streams = [(kind, sub(t, LATEST_QOS)) for kind, t in (
            ('image', topics.IMAGE), ('measurements', topics.MEASUREMENTS),
            ('recovered', topics.RECOVERED))]
        self._labels = [('pred', sub(topics.LABEL, ALL_QOS)),
                        ('truth', sub(topics.TRUE_LABEL, ALL_QOS))]
        self._pose = sub(topics.TRUE_POSE, LATEST_QOS, raw=False)
        self._diag = sub(topics.DIAGNOSTICS, ALL_QOS, raw=False)
        self._proba = sub(topics.PROBABILITIES, LATEST_QOS)
        # None: the contract's reliable QoS (a decision lost is a press's answer lost)
        self._decision = sub(topics.DECISION, None, raw=False)

    @staticmethod
    def _take(sub, limit: int):
        with sub.handle:
            for _ in range(limit):
                got = sub.handle.take_message(sub.msg_type, sub.raw)
                if got is None:
                    return
                yield got

    def drain(self) -> int:
        """Take everything waiting; returns the number of messages taken."""
        n = 0
        st = self.state
        for kind, sub in self._streams:
            for cdr, info in self._take(sub, 10):
                st.on_stream(kind, cdr, info['received_timestamp'])
                n += 1
        for kind, sub in self._labels:
            for cdr, info in self._take(sub, 5000):
                st.on_label(kind, cdr, info['received_timestamp'])
                n += 1
        for cdr, info in self._take(self._proba, 10):
            st.on_probabilities(cdr, info['received_timestamp'])
            n += 1
        for msg, info in self._take(self._decision, 100):
            st.on_decision(msg.data, info['received_timestamp'])
            n += 1
        for msg, _info in self._take(self._pose, 10):
            q = msg.pose.orientation
            stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
            st.on_pose(stamp, msg.pose.position.x, msg.pose.position.y, 2.0 * math.atan2(q.z, q.w))
            n += 1
        for msg, _info in self._take(self._diag, 100):
            out = []
            for s in msg.status:
                level = s.level if isinstance(s.level, int) else int.from_bytes(s.level, 'little')
                out.append(NodeHealth(s.name, level, s.message,
                                      {v.key: _number(v.value) for v in s.values}))
            st.on_diagnostics(out)
            n += 1
        return n


def _number(text: str):
    try:
        return int(text)
    except ValueError:
        try:
            return float(text)
        except ValueError:
            return text


class RosThread:
    """rclpy in a background thread with its own context: ``start()``, ``stop()``."""

    def __init__(self, state: ViewerState, args: list[str] | None):
        self.state, self.args = state, args
        self._stop = threading.Event()
        self._ready = threading.Event()
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, name='tactile-viewer-ros', daemon=True)

    def start(self, timeout_s: float = 30.0) -> None:
        self.thread.start()
        self._ready.wait(timeout_s)
        if self.error is not None:
            raise self.error

    def _run(self):
        from tactile_common.ros.session import ros_context

        try:
            with ros_context(self.args, own=True) as ctx:
                try:
                    node = ViewerNode(self.state, context=ctx)
                except BaseException as exc:   # reported to start()
                    self.error = exc
                    return
                self._ready.set()
                try:
                    while ctx.ok() and not self._stop.wait(POLL_S):
                        node.drain()
                finally:
                    node.destroy_node()
        except BaseException as exc:           # rclpy.init failed: reported to start()
            self.error = exc
        finally:
            self._ready.set()

    def stop(self) -> None:
        self._stop.set()
        self.thread.join(timeout=5)
