"""The topic contract of the tactile skin graph: every topic's name, type and QoS, in one place.

Names are *relative* (no leading ``/``), so they resolve inside the node's namespace:
``simulator_node --ros-args -r __ns:=/left`` publishes ``/left/tactile/image``, and a remap
(``-r tactile/image:=palm/image``) moves one topic. Only ``/diagnostics`` is absolute, as in every
ROS 2 driver: one aggregator listens to all nodes there; each status names its node's fully
qualified name. Nodes and tools import the :class:`Topic` constants instead of spelling names.

QoS per REP 2003: publishers reliable (volatile, depth 100 to absorb a subscriber's stall at
1 kHz); sensor-stream subscribers best effort; the measurement spec is latched (reliable +
transient local, depth 1) on both sides so a late joiner gets it. Per-press decisions are events,
not a stream: reliable on both sides (a lost decision is a lost answer), depth 100.
"""

from __future__ import annotations

from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import QoSProfile
from sensor_msgs.msg import Image, TimeReference
from std_msgs.msg import Header, String

from tactile_common.ros.diagnostics import InputMonitor
from tactile_common.ros.middleware.fastdds import (
    publisher_event_callbacks,
    qos_events_allowed,
)
from tactile_common.ros.middleware.rclpy_events import MessageInfoCallback
from tactile_common.ros.qos import (
    LATCHED_QOS,
    PUBLISHER_QOS,
    RELIABLE_SUBSCRIBER_QOS,
    SENSOR_SUBSCRIBER_QOS,
)
from tactile_common.stop_signals import STOP_REQUESTED


@dataclass(frozen=True)
class Topic:
    """One topic of the contract: ``name`` (relative unless it starts with ``/``), message type,
    the QoS its publisher offers and the QoS its subscribers ask for."""
    name: str
    msg_type: type
    publisher_qos: QoSProfile
    subscriber_qos: QoSProfile
    description: str

    def publisher(self, node, qos: QoSProfile | None = None):
        """``node.create_publisher`` for this topic (resolved in the node's namespace); ``qos``
        overrides the contract's publisher QoS (e.g. keep-all in a lossless chain)."""
        return node.create_publisher(self.msg_type, self.name,
                                     qos if qos is not None else self.publisher_qos,
                                     event_callbacks=publisher_event_callbacks())

    def subscription(self, node, callback, qos: QoSProfile | None = None, *, counter=None,
                     raw: bool = False, **kwargs):
        """``node.create_subscription`` for this topic; ``qos`` overrides the contract's
        subscriber QoS (e.g. a reliable input for lossless replay).

        Every message is counted by an :class:`InputMonitor` (``subscription.monitor``; also
        registered in ``counter.inputs`` under the resolved topic, ``counter`` defaulting to
        ``node.counter``): arrival time, and messages that never arrived, from the publisher's
        sequence numbers and, where
        :func:`~tactile_common.ros.middleware.fastdds.qos_events_allowed` allows it, the
        middleware's ``message_lost`` event. ``callback(msg)`` is called as usual, except while a
        stop is requested
        (:class:`~tactile_common.ros.middleware.rclpy_events.MessageInfoCallback`). With ``raw``,
        ``msg`` is the message's CDR ``bytes``, not deserialised: read an Image or Header from them
        with :mod:`tactile_common.core.cdr` and
        :func:`~tactile_common.ros.conversions.image_cdr_to_array` (the same checks as
        ``image_to_array``), a node's fast path at 1 kHz.
        """
        counter = counter if counter is not None else getattr(node, 'counter', None)
        topic = node.resolve_topic_name(self.name)
        monitor = InputMonitor(topic, stream=self.publisher_qos is not LATCHED_QOS,
                               count_publishers=lambda: node.count_publishers(topic))
        allowed = qos_events_allowed()
        events = (kwargs.pop('event_callbacks', None)
                  or SubscriptionEventCallbacks(use_default_callbacks=allowed))
        if allowed:
            events.message_lost = monitor.on_message_lost
            monitor.lost_event = 0
        sub = node.create_subscription(self.msg_type, self.name,
                                       MessageInfoCallback(callback, STOP_REQUESTED,
                                                           on_info=monitor.on_message),
                                       qos if qos is not None else self.subscriber_qos,
                                       event_callbacks=events, raw=raw, **kwargs)
        sub.monitor = monitor
        if counter is not None:
            counter.inputs[topic] = monitor
        return sub


def _stream(name: str, msg_type: type, description: str) -> Topic:
    return Topic(name, msg_type, PUBLISHER_QOS, SENSOR_SUBSCRIBER_QOS, description)


IMAGE = _stream('tactile/image', Image,
                'taxel forces, 32FC1 N x N newtons; stamp = acquisition time, frame_id = skin '
                'frame')
TRUE_LABEL = _stream('tactile/true_label', Header,
                     "ground truth of a simulated frame: the frame's stamp, frame_id = class name")
TRUE_POSE = _stream('tactile/true_pose', PoseStamped,
                    "pose perturbation of a simulated frame (m, yaw quaternion), the frame's stamp")
MEASUREMENTS = _stream('tactile/measurements', Image,
                       'y = Phi x, 32FC1 1 x m; stamp copied, frame_id = Phi fingerprint')
MEASUREMENT_SPEC = Topic('tactile/measurement_spec', String, LATCHED_QOS, LATCHED_QOS,
                         'the measurement matrix recipe as checksummed JSON (latched)')
LABEL = _stream('tactile/label', Header,
                "predicted class: the source frame's stamp, frame_id = class name")
TRUE_PRESS = _stream('tactile/true_press', TimeReference,
                     "press truth of a simulated frame (mode press_in_time): header = the frame's "
                     "stamp and skin frame, time_ref = the press's contact-onset stamp (0 = the "
                     "press never touches), source = press id (decimal, counts up from 0)")
PRESS_TRAVEL = _stream('tactile/press_travel', PointStamped,
                       "the arm's travel past the object's top at a frame (simulator mode "
                       "press_in_time; on a robot, its arm): header = the frame's stamp and skin "
                       'frame, point.z = travel along the press direction, m (negative while '
                       'approaching), x = y = 0')
PROBABILITIES = _stream('tactile/class_probabilities', Image,
                        "calibrated class probabilities of a frame, 32FC1 1 x M summing to 1; the "
                        "source frame's stamp; frame_id = the M class ids of the columns, joined "
                        "by ',' (the model's class order)")
DECISION = Topic('tactile/decision', String, PUBLISHER_QOS, RELIABLE_SUBSCRIBER_QOS,
                 'one decision per press, JSON: press (id), class, confidence, time_since_onset_s, '
                 'frames, rule, stamp and onset ({sec, nanosec}: the deciding frame, the onset)')
RECOVERED = _stream('tactile/recovered', Image,
                    'image recovered from the measurements, 32FC1 N x N newtons; stamp copied')
DIAGNOSTICS = _stream('/diagnostics', DiagnosticArray,
                      'per-node counts (received, published, dropped.<reason>) at 1 Hz')

#: frame_id of a skin at the root namespace; under a namespace the default is prefixed with it.
SKIN_FRAME = 'tactile_skin'


def skin_frame_id(namespace: str, base: str = SKIN_FRAME) -> str:
    """The default frame of the skin of a node in ``namespace``: ``'tactile_skin'`` at ``/``,
    ``'left/tactile_skin'`` under ``/left`` (tf frame ids carry no leading slash), so recordings of
    several skins stay separable without configuring each one."""
    prefix = namespace.strip('/')
    return f'{prefix}/{base}' if prefix else base


def frame_id_problem(value: str) -> str | None:
    """Check of a ``frame_id`` parameter ('' = :func:`skin_frame_id`); tf2 frame ids have no
    leading slash."""
    return 'must not start with / (tf2 frame ids are relative)' if value.startswith('/') else None


#: Every topic of the contract, in graph order.
ALL = (IMAGE, TRUE_LABEL, TRUE_POSE, TRUE_PRESS, PRESS_TRAVEL, MEASUREMENTS, MEASUREMENT_SPEC,
       LABEL, PROBABILITIES, DECISION, RECOVERED, DIAGNOSTICS)
BY_NAME = {t.name: t for t in ALL}
