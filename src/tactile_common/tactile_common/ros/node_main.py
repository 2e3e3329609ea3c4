"""The ``main`` every node shares (ros2/demos pattern): defaults, init, build, spin, clean exit."""

from __future__ import annotations

import os
import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException

from tactile_common.ros.env import apply_ros_defaults
from tactile_common.ros.params import StartupError, format_params, wants_help


def run_node(make_node: Callable[[], 'rclpy.node.Node'], name: str, args=None,
             before_spin: Callable[['rclpy.node.Node'], None] | None = None,
             params=None) -> int:
    """Build the node with ``make_node()``, run ``before_spin(node)`` (may raise StartupError),
    spin until Ctrl-C or shutdown; return the process exit code (0, or the StartupError's code).
    The executor is ``$TACTILE_EXECUTOR`` (``events``, the default, or ``single``).

    A :class:`StartupError` is logged under ``name`` unless it says it was logged already.
    With ``params`` (the node's Param table), ``-h``/``--help`` prints them and returns 0 before
    rclpy starts.
    """
    if params is not None and wants_help(sys.argv if args is None else args):
        sys.stdout.write(format_params(name, params))
        return 0
    apply_ros_defaults()           # before rclpy.init: the RMW reads it when the participant starts
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = make_node()
        if before_spin is not None:
            before_spin(node)
        executor = make_executor(os.environ.get('TACTILE_EXECUTOR', 'events'), node.context)
        executor.add_node(node)
        # spin_once in a loop: EventsExecutor.spin() in these wheels never returns to Python
        # (its timers stall and Ctrl-C is not seen); spin_once hands control back every 0.1 s
        while rclpy.ok(context=node.context):
            executor.spin_once(timeout_sec=0.1)
            # a node that gives up after starting (e.g. the classifier: no or a foreign
            # measurement spec) sets startup_error; it ends the process with its exit code
            failure = getattr(node, 'startup_error', None)
            if failure is not None:
                raise failure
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


def make_executor(kind: str, context=None):
    """``'events'``: rclpy's C++ EventsExecutor (``rclpy.experimental``, shipped in the Jazzy
    wheels), which sustains 1 kHz through the graph on 2 cores; ``'single'``: the Python
    SingleThreadedExecutor of ``rclpy.spin``."""
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == 'single':
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor(context=context)
    raise ValueError(f"unknown executor {kind!r}: expected 'events' or 'single'")
