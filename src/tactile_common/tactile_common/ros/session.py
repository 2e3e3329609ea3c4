"""The one start/stop sequence of every node and tool: stop signals, ROS defaults, rclpy.

Every entry point that talks ROS does the same four things, in this order, here:

1. :class:`StopRequest` takes SIGINT/SIGTERM over (with a signal held since the console
   script's first line, :mod:`tactile_common.stop_signals`): a signal only *requests* a stop
   (``bool(stop)``, and the process-wide :data:`~tactile_common.stop_signals.STOP_REQUESTED`
   that the contract's subscription callbacks check), so no callback is cut in half;
2. :func:`ros_context` applies the safe ROS defaults (discovery on localhost, stale Fast DDS
   port files removed: :mod:`tactile_common.ros.env`) before the middleware starts;
3. it initialises rclpy *without* rclpy's own signal handlers (which would shut the context
   down under a running callback);
4. on the way out, the caller's nodes are destroyed before the context shuts down, and the
   previous signal handlers come back.

Usage::

    with StopRequest() as stop:
        with ros_context(args) as context:
            node = tool_node('tactile_record', context)
            ...                       # loop while not stop
"""

from __future__ import annotations

import contextlib
import faulthandler
import signal
from typing import Iterator

from tactile_common.ros.env import apply_ros_defaults
from tactile_common.stop_signals import STOP_REQUESTED, handover, restore


class StopRequest:
    """SIGINT / SIGTERM as a stop request, while the ``with`` block (or :meth:`install` ..
    :meth:`restore`) lasts.

    ``bool(stop)`` is true once a signal came (or :meth:`set` was called); ``stop.signal`` is
    its name. With ``force_second``, a second signal raises KeyboardInterrupt while
    ``stop.interruptible`` is true (a node still being built: an import or a middleware call
    can take seconds). ``dump_after_s`` > 0 dumps every thread's stack to stderr if the
    process is still alive that long after the first signal, so a stop that hangs says where.
    ``on_signal(signum)`` runs on each signal (e.g. to leave a batch phase at once).
    """

    def __init__(self, *, force_second: bool = False, dump_after_s: float = 0.0,
                 on_signal=None):
        self.force_second = force_second
        self.dump_after_s = dump_after_s
        self.on_signal = on_signal
        self.interruptible = True
        self.signal: str | None = None
        self.event = STOP_REQUESTED
        self._previous: dict = {}

    def install(self) -> 'StopRequest':
        self.event.clear()
        self._previous = handover(self._handle)
        return self

    def _handle(self, signum, frame):
        first = not self.event.is_set()
        if not first and self.force_second and self.interruptible:
            raise KeyboardInterrupt
        if first and self.dump_after_s > 0:
            faulthandler.dump_traceback_later(self.dump_after_s, exit=False)
        self.signal = signal.Signals(signum).name
        self.event.set()
        if self.on_signal is not None:
            self.on_signal(signum)

    def set(self) -> None:
        """Request a stop without a signal (e.g. a tool that has finished)."""
        self.event.set()

    def restore(self) -> None:
        restore(self._previous)
        self._previous = {}
        self.event.clear()
        if self.dump_after_s > 0:
            faulthandler.cancel_dump_traceback_later()

    def __bool__(self) -> bool:
        return self.event.is_set()

    def __enter__(self) -> 'StopRequest':
        return self.install()

    def __exit__(self, *exc) -> None:
        self.restore()


@contextlib.contextmanager
def ros_context(args=None, *, own: bool = False) -> Iterator:
    """Apply the ROS defaults, ``rclpy.init`` without rclpy's signal handlers, yield the
    context, shut it down on the way out. ``own``: a new ``rclpy.Context`` (several in one
    process, e.g. the graph runner's), else rclpy's default context. ``args`` are the command
    line whose ``--ros-args`` apply (remaps, parameters)."""
    apply_ros_defaults()           # before rclpy.init: the RMW reads it when the participant starts
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    context = rclpy.Context() if own else None
    rclpy.init(args=args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield context or rclpy.get_default_context()
    finally:
        # rclpy's own try_shutdown for the default context: it also retires it, so a later
        # rclpy.init in this process gets a fresh one
        rclpy.try_shutdown(context=context)


def tool_node(name: str, context=None):
    """A node for a tool (record, replay, inspect ...): no rosout, no parameter services."""
    import rclpy
    return rclpy.create_node(name, context=context, enable_rosout=False,
                             start_parameter_services=False)
