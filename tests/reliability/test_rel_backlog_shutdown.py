"""Issue 13.4: a node with a subscription backlog still stops within seconds of SIGINT.

Before: rclpy's EventsExecutor hands a subscription's whole backlog to one ``spin_once`` (the
messages that queued while the node was being built: 796 of a 1 kHz stream in 1 s, measured), and
``run_node`` sees its stop flag only when that returns. A recovery_node signalled just after
start-up computed its backlog for 30+ s before noticing (reproduced once in 130 start/stop cycles
on a loaded machine). Now a subscription callback returns at once when a stop is requested.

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

from std_msgs.msg import Header

from issue13_helpers import Graph, read_until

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
    g = Graph()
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
