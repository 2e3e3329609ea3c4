"""Stale input and frozen sim time raise an alarm on /diagnostics: WARN when an input is silent for
longer than ``stale_timeout_s`` or slower than ``min_rate_hz``, OK again when data returns, one log
line at each change; a throttled warning (and WARN) when use_sim_time is on and the ROS clock does
not advance.
"""

from __future__ import annotations

import signal

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter

from tactile_cs.nodes.compressor_node import CompressorNode
from tactile_sim.nodes.simulator_node import SimulatorNode

from helpers.graph import DiagnosticsProbe, RosGraph
from helpers.processes import start

pytestmark = pytest.mark.ros

OK, WARN = DiagnosticStatus.OK, DiagnosticStatus.WARN
SIM = dict(objects=['banana'], poses_per_object=2, rate_hz=50.0)


def overrides(d):
    return [Parameter(k, value=v) for k, v in d.items()]


def input_changes(log, topic='/tactile/image'):
    """The logged state changes of one input, as 'waiting' / 'slow' / 'stale' / 'ok'."""
    kinds = []
    for line in log.splitlines():
        if f'input no message on {topic} yet' in line:
            kinds.append('waiting')
        elif f'input {topic} silent for' in line:
            kinds.append('stale')
        elif f'input {topic} at ' in line and 'below min_rate_hz' in line:
            kinds.append('slow')
        elif f'input {topic} receiving again' in line:
            kinds.append('ok')
    if kinds[:1] == ['waiting'] and 'ok' in kinds:
        # the upstream started after the first check, maybe with a hiccup (a loaded machine can
        # stall a process past stale_timeout_s): the changes from its first 'receiving' on
        kinds = kinds[kinds.index('ok') + 1:]
    return kinds


def level_is(probe, prefix, level, text=''):
    s = probe.latest(prefix)
    return s is not None and s.level == level and text in s.message


@pytest.fixture
def graph():
    g = RosGraph()
    yield g
    g.close()


def test_stale_and_slow_input_warn_once_and_recover_in_process(graph, capfd):
    comp = graph.add(CompressorNode(context=graph.ctx, parameter_overrides=overrides(
        dict(stale_timeout_s=0.5, min_rate_hz=10.0))))
    probe = DiagnosticsProbe(graph.add(Node('diag_probe', context=graph.ctx)))
    sim = graph.add(SimulatorNode(context=graph.ctx, parameter_overrides=overrides(SIM)))
    graph.spin_until(lambda: comp.counter.received > 20 and level_is(probe, '/compressor_node', OK),
                     20.0, 'OK with data flowing')

    sim.set_parameters([Parameter('rate_hz', value=4.0)])         # too slow, not silent
    graph.spin_until(lambda: level_is(probe, '/compressor_node', WARN, 'below min_rate_hz 10'),
                     10.0, 'WARN for the slow input')
    sim.set_parameters([Parameter('rate_hz', value=50.0)])
    graph.spin_until(lambda: level_is(probe, '/compressor_node', OK), 10.0, 'OK at 50 Hz again')

    graph.remove(sim)                                               # upstream stops
    graph.spin_until(lambda: level_is(probe, '/compressor_node', WARN, 'silent for'),
                     10.0, 'WARN for the silent input')
    frozen = comp.counter.received
    graph.spin_for(2.5)                                             # several WARN reports
    assert level_is(probe, '/compressor_node', WARN,
                    'silent for') and comp.counter.received == frozen

    graph.add(SimulatorNode(context=graph.ctx, parameter_overrides=overrides(SIM)))  # restarts
    graph.spin_until(lambda: comp.counter.received > frozen and level_is(probe, '/compressor_node',
                                                                         OK),
                     20.0, 'OK after the restart')
    log = ''.join(capfd.readouterr())
    assert input_changes(log) == ['slow', 'ok', 'stale', 'ok'], log   # once at each change


def test_use_sim_time_without_clock_warns_that_time_stands_still(graph, capfd):
    sim = graph.add(SimulatorNode(context=graph.ctx, parameter_overrides=overrides(SIM)))
    probe = DiagnosticsProbe(graph.add(Node('diag_probe', context=graph.ctx)))
    graph.spin_until(lambda: sim.counter.published > 10, 10.0, 'frames')
    sim.set_parameters([Parameter('use_sim_time', value=True)])    # at runtime, no /clock
    graph.spin_until(lambda: level_is(probe, '/simulator_node', WARN, 'use_sim_time is true'),
                     15.0, 'WARN: sim time not advancing')
    status = probe.latest('/simulator_node')
    assert 'no node publishes /clock' in status.message
    assert {kv.key: kv.value for kv in status.values}['sim_time_stalled'] == 'True'
    published = sim.counter.published
    graph.spin_for(3.0)
    assert sim.counter.published == published          # the timer is indeed frozen
    log = ''.join(capfd.readouterr())
    assert log.count('the ROS clock has not advanced') == 1, log   # throttled (every 10 s)
    sim.set_parameters([Parameter('use_sim_time', value=False)])
    graph.spin_until(lambda: sim.counter.published > published
                     and level_is(probe, '/simulator_node', OK), 10.0, 'publishing again, OK')


@pytest.mark.processes
def test_stale_input_across_processes(tmp_path):
    """compressor_node and simulator_node as processes; the simulator is stopped and restarted."""
    sim_args = ('objects:=[banana]', 'poses_per_object:=2', 'rate_hz:=50.0')
    comp = start('compressor_node', 'stale_timeout_s:=0.5')
    sims = [start('simulator_node', *sim_args)]
    g = RosGraph()
    try:
        probe = DiagnosticsProbe(g.add(Node('diag_probe', context=g.ctx)))

        def received():
            return int(probe.values('/compressor_node').get('received', 0))
        g.spin_until(lambda: received() > 10 and level_is(probe, '/compressor_node', OK), 60.0,
                     'the compressor OK with data')
        sims[0].send_signal(signal.SIGINT)
        assert sims[0].wait(timeout=20) == 0
        g.spin_until(lambda: level_is(probe, '/compressor_node', WARN, 'silent for'), 15.0,
                     'WARN once the simulator is gone')
        frozen = received()
        sims.append(start('simulator_node', *sim_args))
        g.spin_until(lambda: received() > frozen and level_is(probe, '/compressor_node', OK), 60.0,
                     'OK after the simulator restarted')
    finally:
        g.close()
        for p in [comp] + sims:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        outs = [p.communicate(timeout=20) for p in [comp] + sims]
    log = ''.join(outs[0])
    assert comp.returncode == 0, log
    assert input_changes(log) == ['stale', 'ok'], log   # once at each change
