"""QoS profiles per REP 2003: publishers reliable, sensor-data subscribers best effort."""

from __future__ import annotations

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
