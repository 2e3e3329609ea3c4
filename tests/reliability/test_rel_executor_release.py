"""A node process shuts its executor down before it destroys the node and before the context
shuts down (``release_executor``): an EventsExecutor left to its destructor after that can
deadlock, and the process then hangs after its clean-up (docs/reliability.md)."""
import json
import subprocess
import sys

import pytest

pytestmark = pytest.mark.processes

ORDER_PROBE = '''
import json, sys
import rclpy
from rclpy.node import Node
from std_msgs.msg import Header
from tactile_common.ros import node_main
from tactile_common.stop_signals import STOP_REQUESTED

order = []
real_release, real_shutdown = node_main.release_executor, rclpy.try_shutdown

def release(executor):
    order.append('executor ' + type(executor).__name__)
    real_release(executor)

def try_shutdown(*args, **kwargs):
    order.append('context')
    return real_shutdown(*args, **kwargs)

node_main.release_executor = release
rclpy.try_shutdown = try_shutdown

class Recorded(Node):
    def __init__(self):
        super().__init__('recorded')
        self.create_timer(0.01, lambda: None)
        self.create_subscription(Header, 'topic', lambda msg: None, 10)

    def destroy_node(self):
        order.append('node')
        return super().destroy_node()

code = node_main.run_node(Recorded, 'recorded', before_spin=lambda node: STOP_REQUESTED.set())
print(json.dumps({'code': code, 'order': order}))
'''


@pytest.mark.parametrize('executor', ['events', 'single'])
def test_the_executor_is_shut_down_before_the_node_and_the_context(executor, monkeypatch):
    monkeypatch.setenv('TACTILE_EXECUTOR', executor)
    proc = subprocess.run([sys.executable, '-c', ORDER_PROBE], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    kind = 'EventsExecutor' if executor == 'events' else 'SingleThreadedExecutor'
    assert result == {'code': 0, 'order': [f'executor {kind}', 'node', 'context']}, proc.stderr
