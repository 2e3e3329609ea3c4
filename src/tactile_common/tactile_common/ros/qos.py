"""QoS profiles per REP 2003 (publishers reliable, sensor-data subscribers best effort), and which
QoS events the contract's entities register (none on the Fast DDS wheels, whose events deadlock)."""

from __future__ import annotations

import os

import rclpy
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.qos import (
                       DurabilityPolicy,
                       HistoryPolicy,
                       QoSProfile,
                       ReliabilityPolicy,
                       qos_profile_sensor_data,
)

#: Publishers of sensor streams and results (SystemDefaults-like: reliable, volatile). The depth
#: absorbs short stalls of a subscriber at 1 kHz without overwriting unread samples.
PUBLISHER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.VOLATILE)

#: Subscribers of sensor streams: best effort like ``qos_profile_sensor_data`` but with a deeper
#: queue so that a 1 kHz stream survives the executor's scheduling jitter.
SENSOR_SUBSCRIBER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                                   reliability=qos_profile_sensor_data.reliability,
                                   durability=qos_profile_sensor_data.durability)

#: Latched topics (the measurement spec): late joiners get the last message.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: Lossless input (``reliable_input``): every sample is kept until the callback takes it, and the
#: reliable protocol holds the publisher back instead of overwriting.
LOSSLESS_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)

#: A keep-all publisher gives up on subscribers that have not acknowledged for this long.
STALL_TIMEOUT_S = 10.0


def publish_waiting(publisher, msg, timeout_s: float = STALL_TIMEOUT_S, stop=lambda: False) -> bool:
    """Publish on a keep-all publisher, waiting while its history is full.

    Fast DDS blocks a keep-all ``publish`` up to 100 ms when the history holds only samples that
    reliable subscribers have not acknowledged, then refuses it (``RCLError``). Retry until they
    catch up; return False after ``timeout_s`` without progress or when ``stop()`` says so.
    """
    import time

    from rclpy.impl.implementation_singleton import rclpy_implementation

    deadline = None
    while True:
        try:
            publisher.publish(msg)
            return True
        except rclpy_implementation.RCLError:
            deadline = deadline or time.monotonic() + timeout_s
            if stop() or time.monotonic() > deadline:
                return False
            time.sleep(0.001)


#: RMW implementations whose ``message_lost`` event can deadlock the subscribing process: a
#: Fast DDS receive thread holds the DataReader's mutex while it reports a lost sample and waits
#: for the rmw event mutex, which the executor holds in ``take_event`` while it waits for the
#: DataReader's mutex (an AB-BA deadlock, fixed upstream in ros2/rmw_fastrtps#890, after the
#: pinned 8.4.3). The node then hangs for good inside ``spin_once``, deaf to SIGINT. Measured:
#: benchmarks/message_lost_deadlock.py; docs/reliability.md.
MESSAGE_LOST_DEADLOCKS = ('rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp')
MESSAGE_LOST_ENV = 'TACTILE_MESSAGE_LOST_EVENTS'


def message_lost_events(rmw: str | None = None) -> bool:
    """Whether :meth:`tactile_common.ros.topics.Topic.subscription` registers the middleware's
    ``message_lost`` event (and the contract's publishers and subscriptions rclpy's default
    incompatible-QoS events).

    ``$TACTILE_MESSAGE_LOST_EVENTS``: ``auto`` (the default) registers it unless the RMW
    (``rmw``, default: the one rclpy loaded) is one of :data:`MESSAGE_LOST_DEADLOCKS`; ``on``
    or ``off`` decide outright (``on`` for a Fast DDS build with the fix). Loss is counted from
    the publishers' sequence numbers either way.
    """
    choice = os.environ.get(MESSAGE_LOST_ENV, 'auto').strip().lower()
    if choice in ('on', '1', 'true'):
        return True
    if choice in ('off', '0', 'false'):
        return False
    if choice not in ('auto', ''):
        raise ValueError(f'{MESSAGE_LOST_ENV} must be auto, on or off, not {choice!r}')
    rmw = rmw if rmw is not None else rclpy.get_rmw_implementation_identifier()
    return rmw not in MESSAGE_LOST_DEADLOCKS


def subscription_event_callbacks() -> SubscriptionEventCallbacks:
    """Event callbacks for a plain subscription (the tools'): rclpy's defaults where
    :func:`message_lost_events` allows QoS events, none otherwise (see
    :func:`publisher_event_callbacks`)."""
    return SubscriptionEventCallbacks(use_default_callbacks=message_lost_events())


def publisher_event_callbacks() -> PublisherEventCallbacks:
    """Event callbacks for a publisher of the contract: rclpy's defaults (an incompatible-QoS
    warning) where :func:`message_lost_events` allows QoS events, none otherwise - the same lock
    order deadlocks every QoS event of rmw_fastrtps 8.4.3, on publishers too
    (ros2/rmw_fastrtps#890), and a recovery node was once found hung inside such a handler."""
    return PublisherEventCallbacks(use_default_callbacks=message_lost_events())
