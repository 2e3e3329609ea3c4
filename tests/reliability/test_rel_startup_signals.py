"""The start-up window: SIGINT or SIGTERM while a node or tool is still importing and building
ends it with exit code 0, no traceback, within seconds (``tactile_common.stop_signals`` holds the
signals from the console script's first line; docs/reliability.md).

Each program is signalled RUNS times, SIGINT and SIGTERM alternately, run i at a seeded random
moment in the i-th of RUNS equal slices of its first 2 s, so every program is signalled across
its whole import and construction. The 2 s count from when it has used CPU_START_S of CPU time:
the interpreter and the console script's entry-point lookup (~0.1 s, before any project code can
run) are not ours to guard, and CPU time, unlike wall time, does not stretch with the machine's
load.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time

import numpy as np
import pytest

from helpers.models import tiny_model
from helpers.processes import BIN

pytestmark = [pytest.mark.processes, pytest.mark.slow]

RUNS = 4
WINDOW_S = 2.0
CPU_START_S = 0.2
BAD_OUTPUT = ('Traceback', 'KeyboardInterrupt', 'FATAL', 'context is invalid')


def cpu_seconds(pid: int) -> float:
    """utime + stime of a live process (s), from /proc."""
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rpartition(')')[2].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


@pytest.fixture(scope='module')
def programs(tmp_path_factory):
    """name -> argv of every node executable and the long-running ROS tools."""
    from test_rel_shutdown import replay_bag

    tmp = tmp_path_factory.mktemp('startup')
    model = tiny_model(tmp / 'model')
    bag = replay_bag(tmp)

    def node(exe, *params):
        cmd = [str(BIN / exe), '--ros-args', '-r', '__ns:=/startup_signals']
        for p in params:
            cmd += ['-p', p]
        return cmd
    return {
        'simulator_node': node('simulator_node', 'objects:=[banana]', 'poses_per_object:=4',
                               'rate_hz:=1000.0'),
        'compressor_node': node('compressor_node'),
        'recovery_node': node('recovery_node'),
        'classifier_node': node('classifier_node', f'model_path:={model}'),
        'serial_driver_node': node('serial_driver_node', f'port:={tmp}/no_such_port'),
        'tactile replay': [str(BIN / 'tactile'), 'replay', str(bag), '--rate', '1',
                           '--ros-args', '-r', '__ns:=/startup_signals'],
        'tactile inspect': [str(BIN / 'tactile'), 'inspect', 'echo', '/startup_signals/chatter'],
        'tactile record': [str(BIN / 'tactile'), 'record', '-o', str(tmp / 'rec'),
                           '--topics', '/startup_signals/chatter', '--discovery-timeout', '60',
                           '--ros-args', '-r', '__ns:=/startup_signals'],
    }


def signal_during_startup(argv, sig, delay_s, tmp_run):
    """Start ``argv``; once it has used CPU_START_S of CPU, wait ``delay_s`` and send ``sig``.
    Returns (exit code or 'hang', seconds to exit after the signal, output)."""
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         cwd=tmp_run)
    try:
        deadline = time.monotonic() + 60.0
        while p.poll() is None and cpu_seconds(p.pid) < CPU_START_S:
            assert time.monotonic() < deadline, 'never used CPU_START_S of CPU'
            time.sleep(0.002)
        time.sleep(delay_s)
        assert p.poll() is None, f'exited by itself: {p.communicate()}'
        p.send_signal(sig)
        sent = time.monotonic()
        out, _ = p.communicate(timeout=30)
        return p.returncode, time.monotonic() - sent, out
    except subprocess.TimeoutExpired:
        p.kill()
        out, _ = p.communicate()
        return 'hang', 30.0, out
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(timeout=10)


@pytest.mark.timeout(300)
def test_a_signal_while_starting_ends_every_program_with_0(programs, tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    rng = np.random.default_rng(13)
    plan = [(name, run, signal.SIGINT if run % 2 == 0 else signal.SIGTERM,
             (run + float(rng.uniform())) * WINDOW_S / RUNS)
            for run in range(RUNS) for name in programs]
    failures = []

    def one(item):
        name, run, sig, delay = item
        work = tmp_path / f'{name.replace(" ", "_")}_{run}'
        work.mkdir()
        argv = list(programs[name])
        if name == 'tactile record':        # a fresh output directory each run
            argv[argv.index('-o') + 1] = str(work / 'bag')
        code, took, out = signal_during_startup(argv, sig, delay, work)
        if code != 0 or any(b in out for b in BAD_OUTPUT):
            failures.append((name, sig.name, f'{delay:.2f} s', code, out[-1500:]))
        return took

    # one process of every program at a time: 8 on 2 cores, which also stretches their start-up
    with ThreadPoolExecutor(max_workers=len(programs)) as pool:
        for start in range(0, len(plan), len(programs)):
            list(pool.map(one, plan[start:start + len(programs)]))
    summary = sorted((name, sig, delay, code) for name, sig, delay, code, _ in failures)
    assert not failures, (f'{len(failures)} of {len(plan)} runs did not end cleanly: {summary}',
                          failures)
