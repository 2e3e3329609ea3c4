"""Safe ROS 2 environment defaults, applied by every entry point before rclpy starts.

Fast DDS multicasts discovery onto the real network interface by default. On a robot that is what
you want; on shared machines (CI, laptops on a campus network) it is not, so every entry point of
this project keeps discovery on the loopback interface unless the user has chosen otherwise.
Each entry point also clears the empty Fast DDS port files that would hang its participant
(:mod:`tactile_common.ros.middleware.fastdds`).
"""

from __future__ import annotations

import os
import sys

from tactile_common.ros.middleware.fastdds import (
    SHM_DIR,
    apply_profile,
    remove_stale_empty_ports,
)

#: Defaults applied when the variable is unset. A user's own value always wins.
ROS_DEFAULTS = {
    'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
}


def apply_ros_defaults(environ: dict | None = None) -> dict:
    """Set each of :data:`ROS_DEFAULTS` that is not already set; return the effective values.

    Must run before ``rclpy.init()`` (the RMW reads the variables when the participant is created).
    It also removes the empty Fast DDS port files a killed process can leave, which would hang
    this process's participant for good (:mod:`tactile_common.ros.middleware.fastdds`), and says so
    on stderr.
    """
    env = os.environ if environ is None else environ
    for key, value in ROS_DEFAULTS.items():
        if not env.get(key):
            env[key] = value
    apply_profile(env)        # the project's Fast DDS profile unless the user chose their own
    for name in remove_stale_empty_ports(_domain_id(env)):
        print(f'[WARN] removed {SHM_DIR}/{name}: an empty Fast DDS port file left by a process '
              'killed while creating it (every participant opening it would hang)',
              file=sys.stderr, flush=True)
    return {key: env[key] for key in ROS_DEFAULTS}


def _domain_id(env) -> int | None:
    """The DDS domain this process will join (``ROS_DOMAIN_ID``, default 0); None if unreadable."""
    try:
        return int(env.get('ROS_DOMAIN_ID') or 0)
    except ValueError:
        return None
