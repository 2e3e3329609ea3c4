"""Safe ROS 2 environment defaults, applied by every entry point before rclpy starts.

Fast DDS multicasts discovery onto the real network interface by default. On a robot that is what
you want; on shared machines (CI, laptops on a campus network) it is not, so every entry point of
this project keeps discovery on the loopback interface unless the user has chosen otherwise.
"""

from __future__ import annotations

import os

#: Defaults applied when the variable is unset. A user's own value always wins.
ROS_DEFAULTS = {
    'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
}


def apply_ros_defaults(environ: dict | None = None) -> dict:
    """Set each of :data:`ROS_DEFAULTS` that is not already set; return the effective values.

    Must run before ``rclpy.init()`` (the RMW reads the variables when the participant is created).
    """
    env = os.environ if environ is None else environ
    for key, value in ROS_DEFAULTS.items():
        if not env.get(key):
            env[key] = value
    return {key: env[key] for key in ROS_DEFAULTS}
