"""A node that cannot do its job says so on /diagnostics, and stale input is reported promptly.

A classifier waiting for its measurement spec labels nothing: WARN naming the spec topic. A
node that refuses to start (an unloadable model) publishes one ERROR status with the reason
before it exits. A stream input silent for longer than ``stale_timeout_s`` is reported within
``stale_timeout_s + 0.2 s`` (a staleness check between the 1 Hz reports), not at the next report.
"""

from __future__ import annotations

import re
import time

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter

from tactile_classify.nodes.classifier_node import ClassifierNode
from tactile_common.ros.diagnostics import (
    STALE_CHECK_PERIOD_S,
    DiagnosticsPublisher,
    DropCounter,
    InputMonitor,
)

from helpers.graph import DiagnosticsProbe
from helpers.models import tiny_model
from helpers.processes import finish, start

pytestmark = pytest.mark.ros

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


@pytest.fixture(scope='module')
def model(tmp_path_factory):
    return tiny_model(tmp_path_factory.mktemp('health_model') / 'model')


def test_classifier_waiting_for_its_spec_is_warn_naming_the_spec_topic(graph, model):
    # its own namespace: no compressor of another test can answer
    clf = graph.add(ClassifierNode(context=graph.ctx, namespace='/hh_wait', parameter_overrides=[
        Parameter('model_path', value=model)]))
    probe = DiagnosticsProbe(graph.add(Node('diag_probe', context=graph.ctx)))
    graph.spin_until(lambda: probe.latest('/hh_wait/classifier_node') is not None, 20.0,
                     'a report of the waiting classifier')
    status = probe.latest('/hh_wait/classifier_node')
    assert clf.spec_state == 'waiting' and clf.counter.published == 0
    assert status.level == WARN, status
    assert 'waiting for the measurement spec' in status.message, status.message
    assert '/hh_wait/tactile/measurement_spec' in status.message, status.message


class _Owner(Node):
    """A plain node with the runtime input-health parameters, like the nodes' ``self.p``."""

    def __init__(self, context, stale_timeout_s):
        super().__init__('hh_stale', context=context)
        self.p = {'stale_timeout_s': stale_timeout_s, 'min_rate_hz': 0.0}


def test_a_silent_input_is_reported_within_stale_timeout_plus_0_2_s(graph):
    """Regular reports every 30 s here: the WARN can only come from the staleness check."""
    stale_s = 0.3
    owner = graph.add(_Owner(graph.ctx, stale_s))
    counter = DropCounter()
    monitor = counter.inputs['/hh_stale/image'] = InputMonitor('/hh_stale/image')
    DiagnosticsPublisher(owner, counter, period_s=30.0)
    probe = DiagnosticsProbe(graph.add(Node('diag_probe', context=graph.ctx)))
    graph.spin_until(lambda: owner.count_subscribers('/diagnostics') >= 1, 10.0, 'the probe')
    monitor.on_message(None)               # the input's last message, now
    graph.spin_until(lambda: probe.latest('/hh_stale') is not None, 10.0,
                     'a report between the regular ones')
    status = probe.latest('/hh_stale')
    assert status.level == WARN and 'silent for' in status.message, status
    silent = float(re.search(r'silent for ([\d.]+) s', status.message).group(1))
    assert stale_s <= silent <= stale_s + 0.2, status.message   # one decimal
    assert STALE_CHECK_PERIOD_S <= 0.1
    # back to OK as soon as data returns (again not waiting for the 30 s report)
    n = len(probe.statuses)
    monitor.on_message(None)
    graph.spin_until(lambda: len(probe.statuses) > n, 10.0, 'the report of the input returning')
    assert probe.latest('/hh_stale').level == OK


@pytest.mark.processes
def test_a_node_that_refuses_to_start_says_why_on_diagnostics(graph, tmp_path):
    probe = DiagnosticsProbe(graph.add(Node('diag_probe', context=graph.ctx)))
    missing = tmp_path / 'no_such_model.npz'
    # TACTILE_FAILURE_REPORT_S: how long the refusing node waits for a /diagnostics subscriber
    # (discovery may stall ~3 s; the default is short so a failing start stays quick)
    proc = start('classifier_node', f'model_path:={missing}', '__ns:=/hh_refuse',
                 env_extra={'TACTILE_FAILURE_REPORT_S': '20'})
    deadline = time.monotonic() + 60.0
    while proc.poll() is None and time.monotonic() < deadline:
        graph.spin_for(0.1)
    _, err = finish(proc, 30.0)
    assert proc.returncode == 2, err
    graph.spin_for(0.5)
    status = probe.latest('/hh_refuse/classifier_node')
    assert status is not None, f'no /diagnostics status from the refusing node:\n{err}'
    assert status.level == ERROR, status
    assert 'cannot load model_path' in status.message and str(missing) in status.message
