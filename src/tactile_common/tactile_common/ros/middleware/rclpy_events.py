"""Workarounds for rclpy 7.1.6's experimental EventsExecutor (the Jazzy PyPI wheels).

Importing this module does not import rclpy; :func:`make_executor` does.
"""

from __future__ import annotations

import inspect
import os
import threading
from collections.abc import Callable

from tactile_common.ros.middleware import Workaround

EXECUTOR_ENV = 'TACTILE_EXECUTOR'
#: spin_once's timeout (s): how often the spin loop looks at its stop condition
SPIN_PERIOD_S = 0.1


def make_executor(kind: str | None = None, context=None):
    """``'events'``: rclpy's C++ EventsExecutor (``rclpy.experimental``), which sustains 1 kHz
    through the graph on 2 cores; ``'single'``: the Python SingleThreadedExecutor of
    ``rclpy.spin``. ``kind`` None: ``$TACTILE_EXECUTOR``, default ``events``."""
    kind = kind or os.environ.get(EXECUTOR_ENV, 'events')
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == 'single':
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor(context=context)
    raise ValueError(f"unknown executor {kind!r}: expected 'events' or 'single'")


def spin_until(executor, done: Callable[[], bool], check: Callable[[], None] | None = None,
               period_s: float = SPIN_PERIOD_S) -> None:
    """Spin ``executor`` until ``done()``; ``check()`` runs after each period (it raises to
    end the loop, e.g. a node's startup error).

    Never ``spin()``: the EventsExecutor's ``spin()`` does not return to Python, so its caller
    never sees a stop request. The EventsExecutor spins for ``period_s`` at a time
    (``spin_until_future_complete`` on a future nobody completes, :func:`spin_period`), the
    others ``spin_once`` in a loop.
    """
    spin = spin_period(executor, period_s)
    while not done():
        spin()
        if check is not None:
            check()


def spin_period(executor, period_s: float = SPIN_PERIOD_S) -> Callable[[], None]:
    """A function that spins ``executor`` once for up to ``period_s``.

    For the EventsExecutor: every callback due within ``period_s``, in C++, without returning
    to Python between them (``spin_until_future_complete`` with a timeout, on a new future each
    time so no done-callbacks pile up); its ``spin_once`` returns after each callback and then
    checks the context from Python, which cost about a fifth of a 1 kHz subscriber's CPU
    (benchmarks/bench_node_cost.py, docs/ros_graph.md). For the Python executors:
    ``spin_once(timeout_sec=period_s)``.
    """
    if type(executor).__name__ == 'EventsExecutor':
        from rclpy.task import Future

        def spin():
            executor.spin_until_future_complete(Future(), period_s)
        return spin
    return lambda: executor.spin_once(timeout_sec=period_s)


def release_executor(executor) -> None:
    """Shut ``executor`` down now, while its nodes and their context still live.

    The EventsExecutor lets go of a removed node's entities only on its next spin, and of the
    rest in its destructor: after the nodes were destroyed and the context shut down, that
    destructor can deadlock (a node process then hangs after its clean-up, deaf to signals).
    ``shutdown()`` releases every entity at once; call it before ``destroy_node`` and before
    the context shuts down. Harmless for the Python executors.
    """
    executor.shutdown()


class MessageInfoCallback:
    """A subscription callback that gets the message info: ``on_message(msg, info)``, or with
    ``on_info``, ``on_info(info)`` then ``on_message(msg)`` (one call less per message than a
    wrapper function: the contract's subscriptions count every message this way).

    It declares two parameters, so rclpy hands it the message info, and also accepts the
    ``(msg, info)`` tuple as one argument: that is how the EventsExecutor calls a message-info
    callback (a plain ``def cb(msg, info)`` fails there with ``SystemError: null argument to
    internal routine``). While ``stop`` is set it returns at once: the EventsExecutor hands a
    subscription's whole backlog to one ``spin_once`` (~800 messages after a busy start at
    1 kHz), and the stop request would otherwise be seen only after all of it.
    """

    __signature__ = inspect.Signature([
        inspect.Parameter('msg', inspect.Parameter.POSITIONAL_ONLY),
        inspect.Parameter('info', inspect.Parameter.POSITIONAL_ONLY)])
    __slots__ = ('_on_info', '_on_message', '_stop')

    def __init__(self, on_message: Callable, stop: threading.Event,
                 on_info: Callable | None = None):
        self._on_message = on_message
        self._stop = stop
        self._on_info = on_info

    def __call__(self, *args):
        if self._stop.is_set():
            return None
        msg, info = args if len(args) == 2 else args[0]   # EventsExecutor: one (msg, info) tuple
        if self._on_info is None:
            return self._on_message(msg, info)
        self._on_info(info)
        return self._on_message(msg)


WORKAROUNDS = (
    Workaround(
        name='executor shut down before its nodes',
        problem='An EventsExecutor that is only dropped after its nodes were destroyed and the '
                'context shut down releases their entities in its destructor, which can '
                'deadlock: the process hangs after its clean-up and ignores SIGINT.',
        upstream='rclpy EventsExecutor (ros2/rclpy#1391); no issue filed',
        applies_to='rclpy 7.1.6 (rclpy.experimental.EventsExecutor)',
        switch='none: shutting an executor down first is correct for every executor',
        where='rclpy_events.release_executor'),
    Workaround(
        name='spin_once loop',
        problem="EventsExecutor.spin() does not return to Python: its caller never sees a stop "
                'request (Ctrl-C looks ignored) and its timers stall.',
        upstream='rclpy EventsExecutor is experimental (ros2/rclpy#1391); no issue filed for '
                 'this behaviour of the 7.1.6 wheels',
        applies_to='rclpy 7.1.6 (rclpy.experimental.EventsExecutor)',
        switch=f'{EXECUTOR_ENV}=events|single (single: the Python SingleThreadedExecutor)',
        where='rclpy_events.spin_until, rclpy_events.spin_period'),
    Workaround(
        name='message-info callback as one tuple',
        problem='The EventsExecutor calls a message-info subscription callback with one '
                '(msg, info) tuple; a two-argument callback fails with SystemError.',
        upstream='rclpy EventsExecutor (ros2/rclpy#1391); no issue filed',
        applies_to='rclpy 7.1.6 (rclpy.experimental.EventsExecutor)',
        switch='none needed: the adapter accepts both calling conventions',
        where='rclpy_events.MessageInfoCallback'),
    Workaround(
        name='backlog skipped once a stop is requested',
        problem="The EventsExecutor hands a subscription's whole queued backlog to one "
                'spin_once, so a stop request is seen only after up to ~800 callbacks (16 s '
                'for a recovery node).',
        upstream='rclpy EventsExecutor (ros2/rclpy#1391); no issue filed',
        applies_to='rclpy 7.1.6 (rclpy.experimental.EventsExecutor)',
        switch='none: callbacks skip only while a stop is requested',
        where='rclpy_events.MessageInfoCallback'),
)
