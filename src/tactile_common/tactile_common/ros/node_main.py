"""The ``main`` every node shares (ros2/demos pattern): defaults, init, build, spin, clean exit."""

from __future__ import annotations

import faulthandler
import os
import signal
import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions

from tactile_common.ros.env import apply_ros_defaults
from tactile_common.ros.params import StartupError, format_params, wants_help
from tactile_common.stop_signals import STOP_REQUESTED, handover

# A clean-up that takes longer than this many seconds dumps every thread's Python stack to stderr
# (faulthandler), once: a rare shutdown hang then says where it hangs. 0 disables the dump.
TEARDOWN_DUMP_S = float(os.environ.get('TACTILE_TEARDOWN_DUMP_S', '10'))


def run_node(make_node: Callable[[], 'rclpy.node.Node'], name: str, args=None,
             before_spin: Callable[['rclpy.node.Node'], None] | None = None,
             params=None) -> int:
    """Build the node with ``make_node()``, run ``before_spin(node)`` (may raise StartupError),
    spin until SIGINT/SIGTERM or shutdown; return the process exit code (0, or the StartupError's
    code). The executor is ``$TACTILE_EXECUTOR`` (``events``, the default, or ``single``).

    Clean shutdown at any moment: our own handlers replace rclpy's. Once spinning, a signal only
    sets a flag; the loop stops between callbacks and the node is destroyed *before* the context
    is shut down, so no callback ever publishes on an invalid context (rclpy's handler shut the
    context down under a running callback: ``Failed to publish: publisher's context is invalid``
    and exit 1). During node construction the first signal is noted and honoured once the node is
    built; a second one raises KeyboardInterrupt, which ends the process with 0 too. Before that,
    from the console script's first line, :func:`tactile_common.stop_signals.console_entry` holds
    the signals and hands them over here.

    A :class:`StartupError` is logged under ``name`` unless it says it was logged already.
    With ``params`` (the node's Param table), ``-h``/``--help`` prints them and returns 0 before
    rclpy starts.
    """
    if params is not None and wants_help(sys.argv if args is None else args):
        sys.stdout.write(format_params(name, params))
        return 0
    apply_ros_defaults()           # before rclpy.init: the RMW reads it when the participant starts
    STOP_REQUESTED.clear()
    spinning = [False]

    def on_signal(signum, frame):
        # A second signal while the node is still being built forces the way out; the first
        # only asks (raising at an arbitrary point can land in a ctypes callback of a library
        # being initialised, which prints "Exception ignored ..." and carries on).
        if STOP_REQUESTED.is_set() and not spinning[0]:
            raise KeyboardInterrupt
        STOP_REQUESTED.set()

    # a signal held since the console script's first line (tactile_common.stop_signals) counts too
    previous = handover(on_signal)
    node = executor = None
    code = 0
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        node = make_node()
        spinning[0] = True
        if before_spin is not None and not STOP_REQUESTED.is_set():
            before_spin(node)
        executor = make_executor(os.environ.get('TACTILE_EXECUTOR', 'events'), node.context)
        executor.add_node(node)
        # spin_once in a loop: EventsExecutor.spin() in these wheels never returns to Python
        # (its timers stall and Ctrl-C is not seen); spin_once hands control back every 0.1 s
        while not STOP_REQUESTED.is_set() and rclpy.ok(context=node.context):
            executor.spin_once(timeout_sec=0.1)
            # a node that gives up after starting (e.g. the classifier: no or a foreign
            # measurement spec) sets startup_error; it ends the process with its exit code
            failure = getattr(node, 'startup_error', None)
            if failure is not None:
                raise failure
    except StartupError as exc:
        if STOP_REQUESTED.is_set():
            pass                   # interrupted while starting: not a configuration error
        else:
            if not exc.logged:
                rclpy.logging.get_logger(name).error(str(exc))
            code = exc.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        spinning[0] = True         # no KeyboardInterrupt in the middle of the clean-up
        if TEARDOWN_DUMP_S > 0:
            faulthandler.dump_traceback_later(TEARDOWN_DUMP_S, exit=False)
        try:
            if executor is not None and node is not None:
                executor.remove_node(node)
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
        finally:
            if TEARDOWN_DUMP_S > 0:
                faulthandler.cancel_dump_traceback_later()
            for sig, handler in previous.items():
                signal.signal(sig, handler)
            STOP_REQUESTED.clear()   # the request was for this node, which is gone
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
