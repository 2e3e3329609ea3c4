"""``tactile inspect`` list / node / topic / param / echo / hz against real nodes.

compressor_node and recovery_node run as their own processes in the namespace /tig; an in-process
node (``tig_camera``) publishes 16 x 16 images into the compressor and owns the topics whose timing
the tests control. Every inspect command runs as ``tactile inspect ...`` in a subprocess.
"""

from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import Image
from std_msgs.msg import String

from tactile_common.ros.conversions import array_to_image, ns_to_stamp
from tactile_common.ros.qos import PUBLISHER_QOS

pytestmark = pytest.mark.processes

BIN = Path(sys.executable).parent
NS = '/tig'


def tactile(*args, timeout=60):
    """Run ``tactile inspect ARGS`` to completion: (returncode, stdout, stderr)."""
    res = subprocess.run([str(BIN / 'tactile'), 'inspect', *map(str, args)],
                         capture_output=True, text=True, timeout=timeout)
    return res.returncode, res.stdout, res.stderr


def tactile_all(*commands, timeout=60):
    """Run several ``tactile inspect`` commands at once (each waits for discovery to settle)."""
    procs = [start_inspect(*c) for c in commands]
    outs = [p.communicate(timeout=timeout) for p in procs]
    return [(p.returncode, out, err) for p, (out, err) in zip(procs, outs)]


def start_inspect(*args):
    return subprocess.Popen([str(BIN / 'tactile'), 'inspect', *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


class Camera:
    """In-process node: publishes /tig/tactile/image at 50 Hz, plus test-controlled topics."""

    def __init__(self):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=int(os.environ['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node('tig_camera', namespace=NS, context=self.ctx)
        self.image_pub = self.node.create_publisher(Image, 'tactile/image', PUBLISHER_QOS)
        self.frame = np.zeros((64, 64), dtype=np.float32)
        self.frame[10:14, 20:24] = 0.01
        self.count = 0
        self.node.create_timer(0.02, self._tick)
        self.lock = threading.Lock()
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _tick(self):
        self.count += 1
        self.image_pub.publish(array_to_image(self.frame, ns_to_stamp(self.count * 20_000_000),
                                              'tactile_skin'))

    def _spin(self):
        while not self.stop.is_set():
            with self.lock:
                self.executor.spin_once(timeout_sec=0.01)

    def call(self, fn):
        """Run ``fn(node)`` between two spins (rclpy objects are not made mid-spin)."""
        with self.lock:
            return fn(self.node)

    def close(self):
        self.stop.set()
        self.thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        self.ctx.try_shutdown()


def wait_for(predicate, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f'timed out after {timeout_s} s waiting for {what}'
        time.sleep(0.05)


@pytest.fixture(scope='module')
def graph(tmp_path_factory):
    log = tmp_path_factory.mktemp('tig')
    procs = []
    for exe, params in (('compressor_node', ['-p', 'resolution:=64', '-p', 'm:=64']),
                        ('recovery_node', ['-p', 'max_iter:=5'])):
        procs.append(subprocess.Popen(
            [str(BIN / exe), '--ros-args', '-r', f'__ns:={NS}', *params],
            stdout=open(log / f'{exe}.out', 'w'), stderr=subprocess.STDOUT))
    cam = Camera()
    try:
        # both processes are up and matched (cross-process discovery may stall ~3 s)
        wait_for(lambda: cam.call(lambda n: n.count_subscribers(f'{NS}/tactile/image')) >= 1
                 and cam.call(lambda n: n.count_publishers(f'{NS}/tactile/recovered')) >= 1,
                 30, 'compressor_node and recovery_node')
        yield cam
    finally:
        cam.close()
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()


def _block(out: str, topic: str) -> str:
    m = re.search(rf'^  {re.escape(topic)}  (.*)\n    publishers:  (.*)\n    subscribers: (.*)$',
                  out, re.M)
    assert m, f'{topic} missing from the listing:\n{out}'
    return m.group(0)


def bind_a_participant_port(domain: int) -> socket.socket:
    """A UDP socket on a free discovery port of ``domain``: to the host's socket table a
    participant runs there, one that discovery has not reached yet (as in a ~3 s stall)."""
    from tactile_common.ros.middleware.fastdds import DOMAIN_GAIN, PORT_BASE
    for participant_id in range(119, 60, -1):
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:    # RTPS: metatraffic unicast port = base + gain * domain + 10 + 2 * participant id
            sock.bind(('0.0.0.0', PORT_BASE + DOMAIN_GAIN * domain + 10 + 2 * participant_id))
            return sock
        except OSError:
            sock.close()
    pytest.fail('no free participant port')


class LateParticipant:
    """A participant of its own (context) with a node and a /tig/late publisher."""

    def __init__(self):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=int(os.environ['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node('tig_late', namespace=NS, context=self.ctx)
        self.node.create_publisher(String, 'late', PUBLISHER_QOS)

    def close(self):
        self.node.destroy_node()
        self.ctx.try_shutdown()


def test_list_is_complete_on_every_run_and_waits_for_a_participant_discovered_late(graph):
    """A stable graph is listed as soon as every participant the host counts is seen, long before
    the settle period (30 s here); a counted participant that discovery has not reached yet
    (a bound port with nobody behind it for 1.5 s, then a real participant with /tig/late,
    started before that port is freed so the count never drops) is waited for and listed."""
    placeholder = bind_a_participant_port(int(os.environ['ROS_DOMAIN_ID']))
    late = {}

    def arrive():
        late['p'] = LateParticipant()
        placeholder.close()
    runs = [start_inspect('list', '--settle', '30', '--wait', '60') for _ in range(3)]
    timer = threading.Timer(1.5, arrive)
    timer.start()
    try:
        outs = []
        for p in runs:
            try:
                outs.append(p.communicate(timeout=25))
            except subprocess.TimeoutExpired:
                p.kill()
                pytest.fail('inspect list waited out the 30 s settle period on a stable graph')
    finally:
        timer.cancel()
        timer.join()
        placeholder.close()
        if 'p' in late:
            late['p'].close()
    for p, (out, err) in zip(runs, outs, strict=True):
        assert p.returncode == 0, err
        assert 'may be incomplete' not in err, err
        spec = _block(out, f'{NS}/tactile/measurement_spec')
        assert 'publishers=1 subscribers=1' in spec, spec
        assert f'publishers:  {NS}/compressor_node' in spec
        assert f'subscribers: {NS}/recovery_node' in spec
        image = _block(out, f'{NS}/tactile/image')
        assert f'publishers:  {NS}/tig_camera' in image
        assert f'subscribers: {NS}/compressor_node' in image
        assert 'publishers=1 subscribers=1' in _block(out, f'{NS}/tactile/measurements')
        assert f'publishers:  {NS}/recovery_node' in _block(out, f'{NS}/tactile/recovered')
        assert f'publishers:  {NS}/tig_late' in _block(out, f'{NS}/late')
        diag = _block(out, '/diagnostics')
        assert f'{NS}/compressor_node' in diag and f'{NS}/recovery_node' in diag
        nodes = out.split('nodes:\n', 1)[1].split()
        assert {f'{NS}/compressor_node', f'{NS}/recovery_node', f'{NS}/tig_camera',
                f'{NS}/tig_late'} <= set(nodes)
        assert '/rosout' not in out
    assert len({out for out, _ in outs}) == 1, 'three listings of one graph differ'


def test_node_list_node_info_and_topic_info_with_qos(graph):
    listed, info, missing, spec, image = tactile_all(
        ('node', 'list'), ('node', 'info', f'{NS}/compressor_node'),
        ('node', 'info', f'{NS}/nobody', '--settle', '0.5', '--wait', '3'),
        ('topic', 'info', f'{NS}/tactile/measurement_spec'),
        ('topic', 'info', f'{NS}/tactile/image'))
    code, out, err = listed
    assert code == 0, err
    assert {f'{NS}/compressor_node', f'{NS}/recovery_node', f'{NS}/tig_camera'} <= set(out.split())
    code, out, err = info
    assert code == 0, err
    pubs, rest = out.split('  subscribers:\n')
    subs, services = rest.split('  services:\n')
    assert f'    {NS}/tactile/measurements: sensor_msgs/msg/Image' in pubs
    assert f'    {NS}/tactile/measurement_spec: std_msgs/msg/String' in pubs
    assert f'    {NS}/tactile/image: sensor_msgs/msg/Image' in subs
    assert f'    {NS}/compressor_node/set_parameters: rcl_interfaces/srv/SetParameters' in services
    code, _, err = missing
    assert code == 2 and f'no node {NS}/nobody' in err and 'Traceback' not in err

    # topic info: the QoS of every endpoint
    code, out, err = spec
    assert code == 0, err
    assert 'type: std_msgs/msg/String' in out
    pub = re.search(rf'^publishers: 1\n  {NS}/compressor_node  (.*)$', out, re.M)
    sub = re.search(rf'^subscribers: 1\n  {NS}/recovery_node  (.*)$', out, re.M)
    assert pub and sub, out
    for line in (pub.group(1), sub.group(1)):     # latched on both sides
        assert 'reliability=RELIABLE durability=TRANSIENT_LOCAL' in line, line
    code, out, err = image
    assert code == 0, err
    assert re.search(rf'^  {NS}/tig_camera  reliability=RELIABLE durability=VOLATILE', out,
                     re.M), out
    assert re.search(rf'^  {NS}/compressor_node  reliability=BEST_EFFORT durability=VOLATILE',
                     out, re.M), out


def test_param_list_describe_get_set_through_the_parameter_services(graph):
    node = f'{NS}/compressor_node'
    # the commands that change nothing run together, then set, then get what was set
    listed, described, got, no_param, no_node = tactile_all(
        ('param', 'list', node), ('param', 'describe', node, 'm'), ('param', 'get', node, 'm'),
        ('param', 'get', node, 'nope'), ('param', 'get', f'{NS}/nobody', 'm', '--timeout', '2'))
    code, out, err = listed
    assert code == 0, err
    assert {'m', 'kind', 'block_size', 'seed', 'resolution', 'min_force',
            'max_force'} <= set(out.split())
    code, out, err = described
    assert code == 0, err
    assert out.startswith('m (integer, settable, range [1, 1048576]): Number of measurements'), out
    code, out, err = got
    assert (code, out) == (0, '64\n'), err
    code, out, err = no_param
    assert code == 2 and 'has no parameter nope' in err
    code, out, err = no_node
    assert code == 2 and 'no list_parameters service' in err and 'Traceback' not in err

    # out of range and not a choice are refused (the node says why) whatever m is
    accepted, out_of_range, no_choice = tactile_all(
        ('param', 'set', node, 'm', '32'), ('param', 'set', node, 'm', '0'),
        ('param', 'set', node, 'kind', 'nope'))
    code, out, err = accepted
    assert code == 0 and out == 'set m = 32\n', err
    code, out, err = out_of_range
    assert code == 1 and 'setting m failed' in err, (out, err)
    code, out, err = no_choice
    assert code == 1 and "'nope' not allowed" in err, err
    code, out, err = tactile('param', 'get', node, 'm')
    assert (code, out) == (0, '32\n'), err
    assert tactile('param', 'set', node, 'm', '64')[0] == 0


def test_echo_prints_every_field_with_long_arrays_cut(graph):
    code, out, err = tactile('echo', f'{NS}/tactile/image', '--count', '1')
    assert code == 0, err
    lines = out.splitlines()
    assert lines[:4] == ['header:', '  stamp:', lines[2], lines[3]]
    assert re.fullmatch(r'    sec: \d+', lines[2]) and re.fullmatch(r'    nanosec: \d+', lines[3])
    assert '  frame_id: tactile_skin' in lines
    assert {'height: 64', 'width: 64', 'encoding: 32FC1', 'is_bigendian: 0',
            'step: 256'} <= set(lines)
    data = [ln for ln in lines if ln.startswith('data: ')]
    assert data == ['data: [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, ...]  '
                    '# 16384 items, first 16 shown'], data
    assert lines[-1] == '---'
    code, out, err = tactile('echo', f'{NS}/tactile/image', '--count', '1', '--no-arr')
    assert code == 0, err
    assert "data: '<sequence type: sequence<uint8>, length: 16384>'" in out.splitlines()
    code, out, err = tactile('echo', f'{NS}/tactile/measurement_spec', '--count', '1')
    assert code == 0 and out.startswith('data: ') and '"checksum"' in out, (out, err)
    code, out, err = tactile('echo', '/diagnostics', '--count', '1', '--truncate', '2')
    assert code == 0, err
    assert 'status:\n  - level: ' in out and '    values:\n' in out, out


def test_hz_says_when_a_topic_goes_silent(graph):
    pub = graph.call(lambda n: n.create_publisher(String, 'burst', PUBLISHER_QOS))
    hz = start_inspect('hz', f'{NS}/burst', '--window', '2', '--duration', '8', '--timeout', '20')
    # hz waits for a publisher: make one that publishes at 50 Hz only once hz is subscribed
    wait_for(lambda: pub.get_subscription_count() > 0, 20, 'hz to subscribe')
    # published from this thread (rclpy's publish is thread-safe), not from a timer added to a
    # running executor
    t_end = time.monotonic() + 3.0
    while time.monotonic() < t_end:
        pub.publish(String(data='x'))
        time.sleep(0.02)
    out, err = hz.communicate(timeout=30)
    assert hz.returncode == 0, err
    lines = out.splitlines()
    rates = [float(m.group(1)) for ln in lines if (m := re.match(r'average rate: ([\d.]+) Hz', ln))]
    assert rates and 35 < max(rates) < 65, out
    silent = [i for i, ln in enumerate(lines) if ln.startswith('no message for ')]
    assert silent, f'hz never said the topic went silent:\n{out}'
    after = lines[silent[0]:]
    assert not any(ln.startswith('average rate') for ln in after), out   # no stale average
    assert float(re.match(r'no message for ([\d.]+) s', lines[-1]).group(1)) >= 2.0, out
