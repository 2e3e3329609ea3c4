"""A process that hangs says where: after TACTILE_TEARDOWN_DUMP_S seconds of teardown, run_node
dumps every thread's Python stack to stderr (faulthandler), once, and still exits 0 when the
clean-up finishes; the tests' own waits (helpers.graph.spin_until, helpers.processes.abort) show
the stacks of the processes they gave up on."""
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from helpers.processes import abort, read_until

pytestmark = pytest.mark.processes

SLOW_TEARDOWN_NODE = '''
import sys, time
from rclpy.node import Node
from tactile_common.ros.node_main import run_node

class SlowToDestroy(Node):
    def __init__(self):
        super().__init__('slow_to_destroy')
        print('spinning', flush=True)

    def destroy_node(self):
        time.sleep(1.5)                 # a clean-up that blocks, like a stuck middleware call
        return super().destroy_node()

sys.exit(run_node(SlowToDestroy, 'slow_to_destroy'))
'''

# A process that answers SIGUSR1 with its stacks, prints ``ready`` and never delivers anything.
IDLE_NODE = textwrap.dedent('''
    import time
    from tactile_common.stop_signals import enable_stack_dump
    enable_stack_dump()
    print({ready!r}, flush=True)
    while True:
        time.sleep(0.05)
''')


def _run(dump_s):
    env = dict(os.environ, TACTILE_TEARDOWN_DUMP_S=str(dump_s))
    proc = subprocess.Popen([sys.executable, '-c', SLOW_TEARDOWN_NODE], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    read_until(proc, 'spinning')
    time.sleep(0.3)                     # inside the spin loop
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    return proc.returncode, err


def test_a_slow_teardown_dumps_the_stacks_and_still_exits_0():
    code, err = _run(0.3)
    assert code == 0, err
    assert 'most recent call first' in err and 'destroy_node' in err, err
    assert err.count('Current thread') + err.count('Thread 0x') >= 1


def test_no_dump_when_teardown_is_quick_or_disabled():
    code, err = _run(5.0)
    assert code == 0 and 'most recent call first' not in err, err
    code, err = _run(0)
    assert code == 0 and 'most recent call first' not in err, err


def test_a_timed_out_wait_shows_the_stacks_of_the_processes_it_waited_on(tmp_path):
    """helpers.graph.spin_until: when a wait times out, each live process it watched is asked for
    its stacks (SIGUSR1) and the failure shows them (from the process's log file)."""
    from helpers.graph import spin_until

    class IdleExecutor:
        def spin_once(self, timeout_sec):
            time.sleep(timeout_sec)

    log = tmp_path / 'node.log'
    with open(log, 'w') as f:
        proc = subprocess.Popen([sys.executable, '-c', IDLE_NODE.format(ready='ready')],
                                stdout=f, stderr=subprocess.STDOUT)
    proc.log_path = log
    try:
        deadline = time.monotonic() + 30
        while 'ready' not in log.read_text():
            assert time.monotonic() < deadline and proc.poll() is None, log.read_text()
            time.sleep(0.05)
        with pytest.raises(pytest.fail.Exception) as failure:
            spin_until(IdleExecutor(), lambda: False, 0.5, 'a label', alive=(proc,))
        assert proc.poll() is None, 'asking for the stacks must not end the process'
    finally:
        proc.kill()
        proc.wait(timeout=10)
    message = str(failure.value)
    assert 'timed out after 0.5 s waiting for a label' in message
    assert 'most recent call first' in message and 'line 7 in <module>' in message, message


def test_a_fixture_whose_setup_failed_stops_its_processes_and_shows_their_stacks():
    """helpers.processes.abort: a fixture that fails before its ``yield`` gets no teardown, so it
    kills the processes it started (else a 1 kHz stream outlives it and feeds a later test's
    classifier) and fails with their stacks (SIGUSR1) and output."""
    procs = [subprocess.Popen([sys.executable, '-c', IDLE_NODE.format(ready=f'ready {i}')],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for i in range(2)]
    try:
        for i, proc in enumerate(procs):
            read_until(proc, f'ready {i}')
        with pytest.raises(pytest.fail.Exception) as failure:
            abort(procs, 'timed out after 60.0 s waiting for the stream')
        assert [proc.poll() for proc in procs] == [-signal.SIGKILL] * 2, 'both must be stopped'
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)
    message = str(failure.value)
    assert message.startswith('timed out after 60.0 s waiting for the stream'), message
    assert message.count('most recent call first') >= 2 and 'line 7 in <module>' in message, message


def test_the_graph_runner_asks_a_child_that_does_not_stop_for_its_stacks():
    from tactile_tools.run_graph import _dump_stacks
    proc = subprocess.Popen([sys.executable, '-c', IDLE_NODE.format(ready='ready')],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        read_until(proc, 'ready')
        _dump_stacks(proc, wait_s=1.0)
    finally:
        proc.kill()
        _, err = proc.communicate(timeout=10)
    assert 'most recent call first' in err and '<module>' in err, err
