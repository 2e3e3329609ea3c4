"""In-process ROS graphs of the tests: ``RosGraph`` (a private context, one executor, the nodes
added to it), ``spin_until``, probes of topics and of /diagnostics.

``RosGraph`` owns a private ``rclpy.Context`` and one executor (``single`` or ``events``); nodes
added with ``add`` are destroyed in ``close``. ``spin_until`` polls a condition with a deadline
(never a fixed sleep) and fails early, with the process's output, when a process that must stay
alive exits; on a timeout it shows the stacks of the processes it watched. The ``graph`` fixture
(tests/conftest.py) yields a ``RosGraph``.
"""

from __future__ import annotations

import os
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from tactile_common.ros.middleware.rclpy_events import make_executor, release_executor
from tactile_common.ros.qos import LATCHED_QOS

from helpers.processes import process_output, stacks_of

#: A reliable deep probe: a test must see every message the graph publishes.
PROBE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                       reliability=ReliabilityPolicy.RELIABLE)


def spin_until(executor, cond, timeout: float, what: str, alive=(), period: float = 0.01) -> None:
    """Spin ``executor`` until ``cond()`` is true; fail after ``timeout`` seconds naming ``what``
    (with the stacks of the processes of ``alive``), or as soon as one of them has exited (with
    its output)."""
    deadline = time.monotonic() + timeout
    while not cond():
        for p in alive:
            if p.poll() is not None:
                pytest.fail(f'{p.args[0]} exited with {p.returncode} while waiting for {what}:\n'
                            f'{process_output(p)}')
        if time.monotonic() >= deadline:
            pytest.fail(f'timed out after {timeout} s waiting for {what}{stacks_of(alive)}')
        executor.spin_once(timeout_sec=period)


class RosGraph:
    """A private context + executor (``'single'``: SingleThreadedExecutor, or any kind of
    ``tactile_common.ros.middleware.rclpy_events.make_executor``) for the nodes of one test."""

    def __init__(self, executor_kind: str = 'single'):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=int(os.environ['ROS_DOMAIN_ID']))
        self.executor = make_executor(executor_kind, self.ctx)
        self.nodes = []

    @property
    def context(self):
        return self.ctx

    def add(self, node):
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def remove(self, node):
        """Take ``node`` out of the graph and destroy it (an upstream that stops)."""
        self.executor.remove_node(node)
        self.nodes.remove(node)
        node.destroy_node()

    def spin_once(self, timeout_sec: float = 0.01):
        try:
            self.executor.spin_once(timeout_sec=timeout_sec)
        except Exception as exc:  # a node callback raised: in a real process the node is dead
            raise AssertionError(f'a node callback raised {type(exc).__name__}: {exc}') from exc

    def spin_until(self, cond, timeout: float, what: str, alive=()):
        """:func:`spin_until` on this graph's executor."""
        spin_until(self, cond, timeout, what, alive)

    def spin_for(self, seconds: float):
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
        release_executor(self.executor)      # before the nodes are destroyed
        for node in self.nodes:
            node.destroy_node()
        self.nodes.clear()
        self.ctx.try_shutdown()


class DiagnosticsProbe:
    """Every /diagnostics status seen by ``node``, looked up by the status name's prefix."""

    def __init__(self, node):
        self.statuses = []
        node.create_subscription(DiagnosticArray, '/diagnostics',
                                 lambda m: self.statuses.extend(m.status), 1000)

    def latest(self, prefix):
        for s in reversed(self.statuses):
            if s.name.startswith(prefix):
                return s
        return None

    def values(self, prefix):
        s = self.latest(prefix)
        return {kv.key: kv.value for kv in s.values} if s is not None else {}
