"""The ``main`` every node shares (ros2/demos pattern): defaults, init, build, spin, clean exit."""

from __future__ import annotations

from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException

from tactile_sim.ros.env import apply_ros_defaults
from tactile_sim.ros.params import StartupError


def run_node(make_node: Callable[[], 'rclpy.node.Node'], name: str, args=None,
             before_spin: Callable[['rclpy.node.Node'], None] | None = None) -> int:
    """Build the node with ``make_node()``, run ``before_spin(node)`` (may raise StartupError),
    spin until Ctrl-C or shutdown; return the process exit code (0, or the StartupError's code).

    A :class:`StartupError` is logged under ``name`` unless it says it was logged already.
    """
    apply_ros_defaults()           # before rclpy.init: the RMW reads it when the participant starts
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = make_node()
        if before_spin is not None:
            before_spin(node)
        rclpy.spin(node)
    except StartupError as exc:
        if not exc.logged:
            rclpy.logging.get_logger(name).error(str(exc))
        code = exc.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
