"""The ``main`` every node shares (ros2/demos pattern): defaults, init, build, spin, clean exit."""

from __future__ import annotations

import faulthandler
import os
import sys
from typing import TYPE_CHECKING, Callable

from tactile_common.ros.diagnostics import report_startup_failure
from tactile_common.ros.middleware.rclpy_events import make_executor, release_executor, spin_until
from tactile_common.ros.params import StartupError, format_params, wants_help
from tactile_common.ros.session import StopRequest, ros_context

if TYPE_CHECKING:
    from rclpy.node import Node

__all__ = ['run_node']

# A clean-up that takes longer than this many seconds dumps every thread's Python stack to stderr
# (faulthandler), once: a rare shutdown hang then says where it hangs. 0 disables the dump.
TEARDOWN_DUMP_S = float(os.environ.get('TACTILE_TEARDOWN_DUMP_S', '10'))


def run_node(make_node: Callable[[], 'Node'], name: str, args=None,
             before_spin: Callable[['Node'], None] | None = None,
             params=None, stop_dump_s: float = 0.0) -> int:
    """Build the node with ``make_node()``, run ``before_spin(node)`` (may raise StartupError),
    spin until SIGINT/SIGTERM or shutdown; return the process exit code (0, or the StartupError's
    code). The executor is ``$TACTILE_EXECUTOR`` (``events``, the default, or ``single``).

    The start/stop sequence is :mod:`tactile_common.ros.session`'s: a signal only requests the
    stop, the loop ends between callbacks, and the node is destroyed *before* the context shuts
    down, so no callback ever publishes on an invalid context. While the node is being built the
    first signal is noted and honoured once it is built; a second one raises KeyboardInterrupt,
    which ends the process with 0 too. A node that gives up after starting sets
    ``node.startup_error`` (a :class:`StartupError`), which ends the process with its exit code.

    A :class:`StartupError` is logged under ``name`` unless it says it was logged already, and
    published as one ERROR status on /diagnostics (``report_startup_failure``: it waits up to
    ``$TACTILE_FAILURE_REPORT_S``, default 1 s, for a subscriber).
    With ``params`` (the node's Param table), ``-h``/``--help`` prints them and returns 0 before
    rclpy starts. ``stop_dump_s`` > 0: a process still alive that long after its stop signal
    dumps every thread's stack to stderr.
    """
    if params is not None and wants_help(sys.argv if args is None else args):
        sys.stdout.write(format_params(name, params))
        return 0
    code = 0
    with StopRequest(force_second=True, dump_after_s=stop_dump_s) as stop:
        try:
            with ros_context(args) as context:
                node = executor = None
                try:
                    node = make_node()
                    stop.interruptible = False
                    if before_spin is not None and not stop:
                        before_spin(node)
                    executor = make_executor(None, node.context)
                    executor.add_node(node)
                    spin_until(executor, lambda: bool(stop) or not context.ok(),
                               check=lambda: _raise_startup_error(node))
                except StartupError as exc:
                    if not stop:       # tell /diagnostics why this node is gone
                        report_startup_failure(context, name, str(exc), node=node)
                    raise
                finally:
                    stop.interruptible = False     # no KeyboardInterrupt in the middle of it
                    if TEARDOWN_DUMP_S > 0:
                        faulthandler.dump_traceback_later(TEARDOWN_DUMP_S, exit=False)
                    if executor is not None:
                        release_executor(executor)
                        executor = None
                    if node is not None:
                        node.destroy_node()
        except StartupError as exc:
            if not stop:               # interrupted while starting: not a configuration error
                if not exc.logged:
                    import rclpy
                    rclpy.logging.get_logger(name).error(str(exc))
                code = exc.exit_code
        except KeyboardInterrupt:
            pass
        except Exception as exc:
            from rclpy.executors import ExternalShutdownException
            if not isinstance(exc, ExternalShutdownException):
                raise
        finally:
            if TEARDOWN_DUMP_S > 0:
                faulthandler.cancel_dump_traceback_later()
    return code


def _raise_startup_error(node) -> None:
    failure = getattr(node, 'startup_error', None)
    if failure is not None:
        raise failure
