"""Reliability: crash and restart single nodes of the running three-process graph.

simulator_node, compressor_node and classifier_node run as three processes (the console
scripts); this test process only listens (/tactile/label, /diagnostics). Then:

1. SIGKILL the compressor, restart it with the SAME seed -> labels resume; the simulator and the
   classifier are the same processes throughout.
2. SIGKILL it again, restart with ANOTHER seed -> the classifier logs a clear mismatch error, counts
   the foreign measurements (dropped.foreign_phi on /diagnostics), publishes no labels for them and
   keeps running.
3. Back to the model's seed, then SIGKILL + restart the CLASSIFIER -> it gets the latched spec from
   the running compressor and labels resume.

Plus shared memory: a SIGKILLed node leaves its Fast DDS /dev/shm segments behind (its own
segments are identified from /proc/<pid>/maps before the kill); a later run still works, and
``fastdds shm clean`` (from .venv/bin) removes them.
"""

from __future__ import annotations

import os
import subprocess
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Header, String

from tactile_common.ros.conversions import stamp_to_ns
from tactile_common.ros.qos import LATCHED_QOS

from helpers.graph import RosGraph
from helpers.models import tiny_model
from helpers.processes import BIN, Processes

pytestmark = [pytest.mark.processes, pytest.mark.slow]

PROBE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                       reliability=ReliabilityPolicy.BEST_EFFORT)
DISCOVERY_S = 30.0  # cross-process discovery can stall ~3 s per peer; generous deadlines


@pytest.fixture(scope='module')
def model_path(tmp_path_factory):
    return tiny_model(tmp_path_factory.mktemp('rm') / 'model')


@pytest.fixture
def procs(tmp_path):
    ps = Processes(tmp_path)
    yield ps
    ps.close()


@pytest.fixture
def listener(graph):
    node = graph.add(Node('rel_restart_listener', context=graph.ctx))
    node.labels, node.diags, node.specs = [], [], []
    node.create_subscription(Header, '/tactile/label', node.labels.append, PROBE_QOS)
    node.create_subscription(DiagnosticArray, '/diagnostics', node.diags.append, PROBE_QOS)
    node.create_subscription(String, '/tactile/measurement_spec', node.specs.append, LATCHED_QOS)
    node.spin_until = graph.spin_until
    return node


def labels_after(node, t_ns):
    return [m for m in node.labels if stamp_to_ns(m.stamp) > t_ns]


def classifier_status(node):
    for arr in reversed(node.diags):
        for s in arr.status:
            if s.name.startswith('/classifier_node'):
                return {kv.key: kv.value for kv in s.values}, s
    return {}, None


SIM = ('objects:=[banana,cracker_box]', 'poses_per_object:=2', 'rate_hz:=50.0', 'seed:=1')


@pytest.mark.timeout(300)
def test_restart_compressor_and_classifier_mid_stream(procs, listener, model_path):
    node = listener
    comp = procs.start('compressor_node', 'm:=64', 'seed:=0')
    clf = procs.start('classifier_node', f'model_path:={model_path}', 'spec_timeout_s:=60.0')
    sim = procs.start('simulator_node', *SIM)
    node.spin_until(lambda: len(node.labels) >= 5, 60.0, 'labels from the fresh graph',
                    (comp, clf, sim))

    # 1. compressor SIGKILLed and restarted with the same seed: labels resume
    procs.kill(comp)
    t_restart = time.time_ns()
    comp = procs.start('compressor_node', 'm:=64', 'seed:=0')
    node.spin_until(lambda: len(labels_after(node, t_restart)) >= 5, DISCOVERY_S,
                    'labels after restarting the compressor', (comp, clf, sim))

    # 2. restarted with another seed: refused with a clear message, drops counted, still alive
    procs.kill(comp)
    comp = procs.start('compressor_node', 'm:=64', 'seed:=1')
    node.spin_until(lambda: 'measurement spec mismatch' in clf.log_path.read_text(), DISCOVERY_S,
                    'the classifier to report the foreign spec', (comp, clf, sim))
    # (the foreign measurements may arrive before the foreign latched spec: discovery of the
    # reliable spec reader can lag the best-effort stream by seconds)
    node.spin_until(lambda: int(classifier_status(node)[0].get('dropped.foreign_phi', 0)) >= 5
                    and classifier_status(node)[0].get('spec_state') == 'mismatch',
                    DISCOVERY_S, 'foreign_phi drops and spec_state mismatch on /diagnostics',
                    (comp, clf, sim))
    values, status = classifier_status(node)
    assert values['spec_state'] == 'mismatch'
    assert status.level == DiagnosticStatus.ERROR  # ERROR while mismatched
    t_foreign = time.time_ns()
    node.spin_until(lambda: int(classifier_status(node)[0].get('dropped.foreign_phi', 0))
                    >= int(values['dropped.foreign_phi']) + 10, DISCOVERY_S,
                    'more foreign drops', (comp, clf, sim))
    assert labels_after(node, t_foreign + 200_000_000) == [], 'labels from a foreign Phi'
    log = clf.log_path.read_text()
    assert 'seed 0 vs 1' in log, log[-2000:]

    # 3. back to the model's Phi, then the classifier is SIGKILLed and restarted
    procs.kill(comp)
    comp = procs.start('compressor_node', 'm:=64', 'seed:=0')
    t_back = time.time_ns()
    node.spin_until(lambda: len(labels_after(node, t_back)) >= 5, DISCOVERY_S,
                    'labels once the compressor is back on the model\'s Phi', (comp, clf, sim))
    procs.kill(clf)
    t_clf = time.time_ns()
    clf = procs.start('classifier_node', f'model_path:={model_path}', 'spec_timeout_s:=60.0')
    node.spin_until(lambda: len(labels_after(node, t_clf)) >= 5, DISCOVERY_S,
                    'labels from the restarted classifier (latched spec)', (comp, clf, sim))
    assert 'matches the model' in clf.log_path.read_text()
    assert sim.poll() is None and len(procs.all) == 7   # one simulator process throughout


def shm_segments_of(pid: int) -> set[str]:
    """Fast DDS shared-memory data segments (not port files) mapped by process ``pid``."""
    names = set()
    with open(f'/proc/{pid}/maps') as f:
        for line in f:
            parts = line.split()
            if len(parts) >= 6 and parts[-1].startswith('/dev/shm/fastrtps_') \
                    and not parts[-1].startswith('/dev/shm/fastrtps_port'):
                names.add(parts[-1])
    return names


def _wait_spec(m, timeout=DISCOVERY_S, alive=()):
    """In a short-lived context of its own: wait for a latched spec with measurement count m."""
    g = RosGraph()
    try:
        got = g.probe({'/tactile/measurement_spec': String}, name='rel_shm_listener').got
        g.spin_until(lambda: any(f'"m": {m},' in s.data for s in got['/tactile/measurement_spec']),
                     timeout, f'a spec with m = {m}', alive)
    finally:
        g.close()


def test_sigkill_leaves_shm_segments_and_later_runs_still_work(procs, tmp_path):
    existing = set(os.listdir('/dev/shm'))
    comp = procs.start('compressor_node', 'm:=32', 'seed:=3')
    _wait_spec(32, alive=(comp,))
    own = {s for s in shm_segments_of(comp.pid) if os.path.basename(s) not in existing}
    assert own, 'the compressor created no Fast DDS /dev/shm segment (SHM transport off?)'
    procs.kill(comp)
    leftovers = {s for s in own if os.path.exists(s)}
    assert leftovers == own, f'expected every segment of the SIGKILLed process to remain: {own}'

    # a later run still works despite the leftovers
    comp2 = procs.start('compressor_node', 'm:=16', 'seed:=4')
    _wait_spec(16, alive=(comp2,))

    # fastdds shm clean (shipped in .venv/bin) removes zombie segments, not live ones
    fastdds = BIN / 'fastdds'
    if not fastdds.exists():
        pytest.skip('fastdds tool not installed in the venv')
    res = subprocess.run([str(fastdds), 'shm', 'clean'], capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 0, res.stdout + res.stderr
    still = {s for s in leftovers if os.path.exists(s)}
    assert not still, f'fastdds shm clean left the dead process\'s {still}: {res.stdout}'
    live = shm_segments_of(comp2.pid)
    assert live and all(os.path.exists(s) for s in live), 'shm clean removed a live segment'
    _wait_spec(16, alive=(comp2,))   # the live compressor still serves its latched spec
