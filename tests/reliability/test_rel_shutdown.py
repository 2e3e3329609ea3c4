"""SIGINT and SIGTERM at any moment, with a 1 kHz stream flowing, end every node and the replay
tool with exit code 0 and no traceback.

While a simulator streams 1 kHz images and a compressor its measurements (two processes):
- each node kind and replay runs its ``main`` REPEATS times in a row in one process
  (``shutdown_loop.py``: SIGINT and SIGTERM alternately, the i-th at a seeded random moment in the
  i-th equal slice of the ~1 s after its handler is installed, so the runs cover node
  construction, the classifier's spec wait and spinning with data flowing); the four kinds run
  concurrently;
- each kind also runs as its real console script, once per signal, for the process exit code.
benchmarks/stress_shutdown.py runs many more real processes.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rclpy.node import Node

from helpers.graph import RosGraph
from helpers.models import tiny_model
from helpers.processes import abort, finish, start

pytestmark = pytest.mark.processes

#: runs of each ``main`` in one process: two of each signal, spread over the first second
REPEATS = 4
BAD_OUTPUT = ('Traceback', 'FATAL', 'context is invalid', 'never retrieved')


@pytest.fixture(scope='module')
def stream(tmp_path_factory):
    """A 1 kHz simulator and a compressor (images -> measurements + spec), as processes."""
    model = tiny_model(tmp_path_factory.mktemp('shutdown') / 'model')
    sim = start('simulator_node', 'objects:=[banana]', 'poses_per_object:=4', 'rate_hz:=1000.0')
    comp = start('compressor_node')
    g = RosGraph()
    probe = g.add(Node('shutdown_probe', context=g.ctx))
    try:
        g.spin_until(lambda: probe.count_publishers('/tactile/image') >= 1
                     and probe.count_publishers('/tactile/measurements') >= 1, 60.0, 'the stream')
    except AssertionError as exc:
        g.close()
        abort((sim, comp), str(exc))
    yield g, probe, model
    g.close()
    for p in (sim, comp):
        p.send_signal(signal.SIGINT)
    for p in (sim, comp):
        finish(p, 30, f'{Path(p.args[0]).name} of the stream (SIGINT)')


def node_args(kind, model):
    return {'simulator': ('simulator_node', ('objects:=[banana]', 'poses_per_object:=4',
                                             'rate_hz:=1000.0')),
            'compressor': ('compressor_node', ()),
            'recovery': ('recovery_node', ()),
            'classifier': ('classifier_node', (f'model_path:={model}',))}[kind]


def run_and_signal(graph, probe, starters, seed):
    """Start every process, signal each at a random moment after its node appears; return
    [(signal, returncode, output)]."""
    rng = np.random.default_rng(seed)
    procs = []
    for i, (name, make) in enumerate(starters):
        sig = signal.SIGINT if i % 2 == 0 else signal.SIGTERM
        procs.append((name, sig, make(), None))
    try:
        pending = {name: (sig, p, float(rng.uniform(0.0, 1.2))) for name, sig, p, _ in procs}
        seen_at = {}
        deadline = time.monotonic() + 90.0
        while pending:
            assert time.monotonic() < deadline, f'nodes never appeared: {sorted(pending)}'
            names = {f'{ns.rstrip("/")}/{n}' for n, ns in probe.get_node_names_and_namespaces()}
            now = time.monotonic()
            for name in list(pending):
                sig, p, delay = pending[name]
                if p.poll() is not None:
                    pytest.fail(f'{name} exited by itself ({p.returncode}): {p.communicate()}')
                if name in names:
                    seen_at.setdefault(name, now)
                if name in seen_at and now - seen_at[name] >= delay:
                    p.send_signal(sig)
                    del pending[name]
            graph.spin_for(0.02)
        results = []
        for name, sig, p, _ in procs:
            out, err = finish(p, 60, f'{name} ({sig.name})')
            results.append((name, sig, p.returncode, out + err))
    finally:
        for _, _, p, _ in procs:
            if p.poll() is None:
                p.kill()
                p.wait(timeout=10)
    return results


KINDS = ['simulator', 'compressor', 'recovery', 'classifier']
MODULES = {'simulator': 'tactile_sim.nodes.simulator_node',
           'compressor': 'tactile_cs.nodes.compressor_node',
           'recovery': 'tactile_cs.nodes.recovery_node',
           'classifier': 'tactile_classify.nodes.classifier_node'}
LOOP = Path(__file__).with_name('shutdown_loop.py')


def check(results):
    failures = [(n, s.name, rc, out[-2000:]) for n, s, rc, out in results
                if rc != 0 or any(b in out for b in BAD_OUTPUT)]
    assert not failures, failures


def loop(module, n, seed, argv):
    return subprocess.Popen([sys.executable, str(LOOP), module, str(n), str(seed), *argv],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.timeout(300)
def test_every_node_main_ends_cleanly_on_repeated_signals(stream):
    _, _, model = stream
    procs = {}
    for seed, kind in enumerate(KINDS):
        _, params = node_args(kind, model)
        argv = ['prog', '--ros-args', '-r', f'__node:={kind}_loop']
        for p in params:
            argv += ['-p', p]
        procs[kind] = loop(MODULES[kind], REPEATS, seed, argv)
    failures = []
    try:
        for kind, p in procs.items():
            out, err = finish(p, 150, f'the {kind} loop')
            runs = [line for line in out.splitlines() if line.startswith('run ')]
            ok = [line for line in runs if ' -> 0 (' in line]
            if p.returncode != 0 or len(ok) != REPEATS or any(b in out + err for b in BAD_OUTPUT):
                failures.append((kind, p.returncode, runs, err[-3000:]))
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait(timeout=10)
    assert not failures, failures


def test_node_processes_exit_0_on_sigint_and_sigterm(stream):
    graph, probe, model = stream
    starters = []
    for kind in KINDS:
        exe, params = node_args(kind, model)
        for i in range(2):      # one SIGINT, one SIGTERM
            starters.append((f'/{kind}_stop_{i}',
                             (lambda exe=exe, params=params, kind=kind, i=i:
                              start(exe, *params, f'__node:={kind}_stop_{i}'))))
    check(run_and_signal(graph, probe, starters, seed=1))


def replay_bag(tmp_path):
    from rosbags.typesys import Stores, get_typestore

    from tactile_tools.io.bag_record import BagRecorder

    types = get_typestore(Stores.ROS2_JAZZY)
    S = types.types['std_msgs/msg/String']
    bag = tmp_path / 'bag'
    with BagRecorder(bag) as rec:
        rec.add_topic('/shutdown/chatter', 'std_msgs/msg/String')
        for i in range(5000):   # 1 kHz recorded timing: 5 s of stream
            rec.write('/shutdown/chatter',
                      bytes(types.serialize_cdr(S(data=str(i)), S.__msgtype__)), i * 1_000_000)
    return bag


@pytest.mark.timeout(300)
def test_replay_ends_cleanly_on_repeated_signals_and_as_a_process(stream, tmp_path):
    graph, probe, _ = stream
    bag = replay_bag(tmp_path)
    looped = loop('tactile_tools.replay', REPEATS, 5, [str(bag), '--rate', '1'])
    try:
        out, err = finish(looped, 150, 'the replay loop')
    finally:
        if looped.poll() is None:
            looped.kill()
            looped.wait(timeout=10)
    runs = [line for line in out.splitlines() if line.startswith('run ')]
    assert looped.returncode == 0 and sum(' -> 0 (' in r for r in runs) == REPEATS, (runs, err)
    assert not any(b in out + err for b in BAD_OUTPUT), err
    starters = [(f'/replay_stop_{i}',
                 (lambda i=i: start('tactile', f'__node:=replay_stop_{i}',
                                    args=('replay', str(bag), '--rate', str(i)))))
                for i in range(2)]  # --rate 0 (lossless mode) and --rate 1
    check(run_and_signal(graph, probe, starters, seed=7))
