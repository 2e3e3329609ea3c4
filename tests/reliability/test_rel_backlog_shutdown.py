"""A node with a subscription backlog stops within seconds of SIGINT: while a stop is requested,
every subscription of the topic contract returns at once instead of processing its backlog
(rclpy's EventsExecutor hands a subscription's whole backlog to one ``spin_once``).

The node here takes 50 ms per message and is built 1.5 s before it spins while a publisher sends
at ~1 kHz: ~1,000 queued messages, 50 s of work, signalled once the first has been processed.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from std_msgs.msg import Header

from helpers.graph import RosGraph
from helpers.processes import read_until

pytestmark = pytest.mark.processes

SLOW_NODE = '''
import sys, time
from rclpy.node import Node
from tactile_common.ros.node_main import run_node
from tactile_common.ros.topics import TRUE_LABEL

class Slow(Node):
    def __init__(self):
        super().__init__('backlogged', namespace='/backlog_shutdown')
        self.n = 0
        TRUE_LABEL.subscription(self, self.on_label)

    def on_label(self, msg):
        self.n += 1
        if self.n == 1:
            print('processing', flush=True)
        time.sleep(0.05)

def wait_for_backlog(node):
    while node.count_publishers(TRUE_LABEL.name) == 0:
        time.sleep(0.05)
    time.sleep(1.5)                    # the stream queues up while the executor is not there yet

sys.exit(run_node(Slow, 'backlogged', before_spin=wait_for_backlog))
'''


def test_a_backlogged_node_stops_within_seconds_of_sigint():
    g = RosGraph()
    from rclpy.node import Node

    from tactile_common.ros.topics import TRUE_LABEL
    pub_node = g.add(Node('backlog_publisher', namespace='/backlog_shutdown', context=g.ctx))
    pub = TRUE_LABEL.publisher(pub_node)
    stop = threading.Event()

    def publish():
        while not stop.is_set():
            pub.publish(Header(frame_id='x'))
            time.sleep(0.001)
    thread = threading.Thread(target=publish, daemon=True)
    thread.start()
    proc = subprocess.Popen([sys.executable, '-c', SLOW_NODE], env=dict(os.environ),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        read_until(proc, 'processing')
        proc.send_signal(signal.SIGINT)
        sent = time.monotonic()
        out, err = proc.communicate(timeout=60)
        took = time.monotonic() - sent
        assert proc.returncode == 0 and 'Traceback' not in err, err
        assert took < 5.0, f'{took:.1f} s from SIGINT to exit'
    finally:
        stop.set()
        thread.join(timeout=5)
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        g.close()
