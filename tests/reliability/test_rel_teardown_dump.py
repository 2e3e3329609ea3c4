"""A node whose clean-up hangs says where: after TACTILE_TEARDOWN_DUMP_S seconds of teardown,
run_node dumps every thread's Python stack to stderr (faulthandler), once, and still exits 0
when the clean-up finishes. (Evidence for a rare hang: one simulator_node in ~40 suite runs did not
end within 30 s of SIGINT at 1 kHz.)"""
import os
import signal
import subprocess
import sys
import time

from issue13_helpers import read_until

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
