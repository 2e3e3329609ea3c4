"""QoS profiles per REP 2003: publishers reliable, sensor-data subscribers best effort, the
measurement spec latched. (Which QoS events they register:
tactile_common.ros.middleware.fastdds.)"""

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

#: Subscribers of events (one decision per press): reliable, since each message is an answer
#: nobody repeats; at a few per second the depth never fills.
RELIABLE_SUBSCRIBER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                                     reliability=ReliabilityPolicy.RELIABLE,
                                     durability=DurabilityPolicy.VOLATILE)
