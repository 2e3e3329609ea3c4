"""The one in-process ROS graph fixture and ``spin_until`` of the test suite.

``RosGraph`` owns a private ``rclpy.Context`` and one executor; nodes added with ``add`` are
destroyed in ``close``. ``spin_until`` polls a condition with a deadline (never a fixed sleep) and
fails early, with the process's output, when a process that must stay alive exits. The ``graph``
fixture (tests/conftest.py) yields a ``RosGraph``.
"""

from __future__ import annotations

import signal
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from tactile_common.ros.qos import LATCHED_QOS

#: A reliable deep probe: a test must see every message the graph publishes.
PROBE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                       reliability=ReliabilityPolicy.RELIABLE)


def process_output(proc) -> str:
    """The tail of what a finished process wrote (its log file, or its piped stderr/stdout)."""
    log_path = getattr(proc, 'log_path', None)
    if log_path is not None:
        return log_path.read_text()[-3000:]
    try:
        out, err = proc.communicate(timeout=5)
    except Exception:   # not piped, or still flushing
        return ''
    return (err or out or '')[-3000:]


def spin_until(executor, cond, timeout: float, what: str, alive=(), period: float = 0.01) -> None:
    """Spin ``executor`` until ``cond()`` is true; fail after ``timeout`` seconds naming ``what``,
    or as soon as a process in ``alive`` has exited (with its output)."""
    deadline = time.monotonic() + timeout
    while not cond():
        for p in alive:
            if p.poll() is not None:
                pytest.fail(f'{p.args[0]} exited with {p.returncode} while waiting for {what}:\n'
                            f'{process_output(p)}')
        if time.monotonic() >= deadline:
            pytest.fail(f'timed out after {timeout} s waiting for {what}{stacks_of(alive)}')
        executor.spin_once(timeout_sec=period)


def ask_for_stacks(procs) -> list:
    """Send SIGUSR1 to each live process of ``procs`` (every node and ``tactile`` verb then
    prints its threads' stacks to stderr and goes on) and give them 1 s to write; return them."""
    asked = [p for p in procs if p.poll() is None]
    for p in asked:
        p.send_signal(signal.SIGUSR1)
    if asked:
        time.sleep(1.0)
    return asked


def stacks_of(procs) -> str:
    """Ask each live process of ``procs`` for its threads' stacks (SIGUSR1: every node and
    ``tactile`` verb prints them to stderr and goes on) and return the tails of the logs of those
    that log to a file (``log_path``), where the stacks land."""
    asked = ask_for_stacks(procs)
    logs = [f'\n--- {" ".join(map(str, p.args[:1]))} (pid {p.pid}), log tail:\n'
            f'{p.log_path.read_text()[-4000:]}' for p in asked if getattr(p, 'log_path', None)]
    return ''.join(logs)


class RosGraph:
    """A private context + executor for the nodes of one test."""

    def __init__(self, executor_kind: str = 'single'):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        if executor_kind == 'single':
            self.executor = SingleThreadedExecutor(context=self.ctx)
        else:
            from tactile_common.ros.middleware.rclpy_events import make_executor
            self.executor = make_executor(executor_kind, self.ctx)
        self.nodes = []

    @property
    def context(self):
        return self.ctx

    def add(self, node):
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def spin_once(self, timeout_sec: float = 0.01):
        try:
            self.executor.spin_once(timeout_sec=timeout_sec)
        except Exception as exc:  # a node callback raised: in a real process the node is dead
            raise AssertionError(f'a node callback raised {type(exc).__name__}: {exc}') from exc

    def spin_until(self, cond, timeout: float, what: str, alive=()):
        deadline = time.monotonic() + timeout
        while not cond():
            for p in alive:
                if p.poll() is not None:
                    pytest.fail(f'{p.args[0]} exited with {p.returncode} while waiting for '
                                f'{what}:\n{process_output(p)}')
            assert time.monotonic() < deadline, f'timed out after {timeout} s waiting for {what}'
            self.spin_once()

    def drain(self, seconds: float):
        """Keep processing callbacks for ``seconds`` (to catch extra, unexpected messages)."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.spin_once()

    def probe(self, topics: dict, name: str = 'probe', qos: QoSProfile = PROBE_QOS):
        """A node recording every message on ``topics`` ({topic: type}) into ``node.got[topic]``;
        topics ending in ``measurement_spec`` are subscribed latched."""
        node = self.add(Node(name, context=self.ctx))
        node.got = {}
        for topic, msg_type in topics.items():
            node.got[topic] = []
            node.create_subscription(msg_type, topic, node.got[topic].append,
                                     LATCHED_QOS if topic.endswith('measurement_spec') else qos)
        return node

    def close(self):
        for node in self.nodes:
            self.executor.remove_node(node)
            node.destroy_node()
        self.nodes = []
        self.executor.shutdown()
        self.ctx.try_shutdown()
