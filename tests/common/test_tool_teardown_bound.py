"""A one-shot tool whose answer is out ends within its teardown bound, with exit code 1 and
every thread's stack on stderr, when the teardown hangs."""

import subprocess
import sys

import pytest

pytestmark = pytest.mark.processes

HANGING_TEARDOWN = '''
import sys, time
from tactile_common.ros.middleware.fastdds import bound_teardown
bound_teardown(float(sys.argv[1]))
time.sleep(float(sys.argv[2]))      # stands for a teardown that does not return
'''


def test_a_hanging_teardown_ends_with_1_and_its_stacks():
    res = subprocess.run([sys.executable, '-c', HANGING_TEARDOWN, '0.5', '60'],
                         capture_output=True, text=True, timeout=30)
    assert res.returncode == 1, res.stderr
    assert 'Timeout (0:00:00.500000)!' in res.stderr, res.stderr
    assert 'line 5' in res.stderr, res.stderr


def test_a_bound_of_zero_leaves_the_process_alone():
    res = subprocess.run([sys.executable, '-c', HANGING_TEARDOWN, '0', '1'],
                         capture_output=True, text=True, timeout=30)
    assert res.returncode == 0 and res.stderr == '', res.stderr
