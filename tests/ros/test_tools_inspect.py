"""inspect list / echo / hz / view as subprocesses against an in-process publisher node."""

import math
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import Image
from std_msgs.msg import Header, String

from tactile_common.ros.conversions import array_to_image, label_header, ns_to_stamp, pose_stamped
from tactile_common.ros.qos import PUBLISHER_QOS
from tactile_tools.inspect_graph import RateMeter, summarize

pytestmark = pytest.mark.processes

RATE_HZ = 50.0


@pytest.fixture
def graph():
    """A node publishing image + predicted/true labels + text + diagnostics at 50 Hz."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    node = rclpy.create_node('inspect_test_pub', context=ctx)
    pubs = {name: node.create_publisher(cls, f'/ti/{name}', PUBLISHER_QOS) for name, cls in
            [('image', Image), ('label', Header), ('truth', Header), ('text', String),
             ('diag', DiagnosticArray)]}
    count = [0]
    img = np.zeros((16, 16), dtype=np.float32)
    img[4:8, 4:8] = 0.01

    def tick():
        count[0] += 1
        stamp = ns_to_stamp(count[0] * 20_000_000)
        pubs['image'].publish(array_to_image(img, stamp, 'tactile_skin'))
        pubs['label'].publish(label_header(stamp, 'banana'))
        pubs['truth'].publish(label_header(stamp, 'banana'))
        pubs['text'].publish(String(data='{"kind": "sbhe"}'))
        pubs['diag'].publish(DiagnosticArray(status=[DiagnosticStatus(
            name='compressor', message='ok', values=[KeyValue(key='dropped', value='0')])]))
    node.create_timer(1.0 / RATE_HZ, tick)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    yield executor
    executor.shutdown()
    node.destroy_node()
    ctx.try_shutdown()


def test_commands_against_a_live_publisher(graph):
    commands = {
        'list': ['list', '--wait', '20'],
        'echo_image': ['echo', '/ti/image', '--count', '3', '--summary'],
        'echo_label': ['echo', '/ti/label', '--count', '2', '--summary'],
        'echo_text': ['echo', '/ti/text', '--count', '1', '--summary'],
        'echo_diag': ['echo', '/ti/diag', '--count', '1', '--summary'],
        'hz': ['hz', '/ti/image', '--duration', '4', '--window', '2'],
        'view_plain': ['view', '--image', '/ti/image', '--label', '/ti/label',
                       '--truth', '/ti/truth', '--once', '--plain'],
        'view_auto': ['view', '--image', '/ti/image', '--label', '/ti/label',
                      '--truth', '/ti/truth', '--once'],
        'view_colour': ['view', '--image', '/ti/image', '--label', '/ti/label',
                        '--truth', '/ti/truth', '--once', '--colour', 'always'],
    }
    env = dict(os.environ, COLUMNS='80', LINES='30')
    procs = {k: subprocess.Popen([sys.executable, '-m', 'tactile_tools.inspect_graph', *a],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                 env=env) for k, a in commands.items()}
    try:
        deadline = time.monotonic() + 40.0
        while any(p.poll() is None for p in procs.values()):
            if time.monotonic() >= deadline:
                # say which ones are stuck and what they printed
                stuck = {k: p for k, p in procs.items() if p.poll() is None}
                for p in stuck.values():
                    p.send_signal(signal.SIGINT)
                report = {k: p.communicate(timeout=15) for k, p in stuck.items()}
                raise AssertionError(f'inspect commands did not finish in 40 s: {report}')
            graph.spin_once(timeout_sec=0.01)
        out = {}
        for k, p in procs.items():
            stdout, stderr = p.communicate()
            assert p.returncode == 0, f'{k}: {stderr}'
            out[k] = stdout
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
            p.wait(timeout=10)

    assert re.search(r'^  /ti/image  sensor_msgs/msg/Image  publishers=1 subscribers=\d+\n'
                     r'    publishers:  /inspect_test_pub$', out['list'], re.M), out['list']
    assert '  /ti/diag  diagnostic_msgs/msg/DiagnosticArray  publishers=1' in out['list']
    assert '/rosout' not in out['list']

    lines = out['echo_image'].splitlines()
    assert len(lines) == 3
    assert re.fullmatch(r'stamp=\d+\.\d{9} frame_id=tactile_skin encoding=32FC1 shape=16x16 '
                        r'min=0 max=0\.01 sum=0\.16', lines[0]), lines[0]
    assert re.fullmatch(r'(stamp=\d+\.\d{9} class=banana\n){2}', out['echo_label'])
    assert out['echo_text'] == '{"kind": "sbhe"}\n'
    assert out['echo_diag'].endswith('compressor [0] ok dropped=0\n')

    rate = float(re.findall(r'average rate: ([\d.]+) Hz', out['hz'])[-1])
    assert 0.7 * RATE_HZ < rate < 1.3 * RATE_HZ, out['hz']

    view = out['view_plain'].splitlines()
    assert any(ln.rstrip().endswith('predicted banana') for ln in view), out['view_plain']
    assert any(ln.rstrip().endswith('true      banana') for ln in view)
    assert any('correct' in ln for ln in view)
    assert sum('@' in ln for ln in view) == 4       # the 4 x 4 pressed patch at full scale
    assert '\x1b[38;5;231m' in out['view_colour']   # brightest palette colour present
    # stdout is a pipe here: no ANSI escapes unless asked for
    assert ('\x1b' not in out['view_auto']
            and sum('@' in ln for ln in out['view_auto'].splitlines()) == 4)


def test_topic_errors_are_reported_without_traceback():
    res = subprocess.run([sys.executable, '-m', 'tactile_tools.inspect_graph', 'echo',
                          '/ti/nobody', '--timeout', '1'], capture_output=True, text=True)
    assert res.returncode == 2
    assert 'no publisher on /ti/nobody after 1 s' in res.stderr
    assert 'Traceback' not in res.stderr
    res = subprocess.run([sys.executable, '-m', 'tactile_tools.inspect_graph', 'hz', 'rel'],
                         capture_output=True, text=True)
    assert res.returncode == 2 and 'must be absolute' in res.stderr


@pytest.mark.pure
def test_summaries_of_tactile_message_types():
    stamp = Time(sec=3, nanosec=5)
    pose = pose_stamped(stamp, 'tactile_skin', 0.002, -0.001, math.radians(45))
    assert summarize(pose) == ('stamp=3.000000005 frame_id=tactile_skin x=2.000mm y=-1.000mm '
                               'yaw=45.00deg')
    assert summarize(Header(stamp=stamp, frame_id='cup')) == 'stamp=3.000000005 class=cup'
    meas = array_to_image(np.array([[1.0, -2.0, 3.5]]), stamp, 'sbhe-1a2b')
    assert summarize(meas).endswith('encoding=32FC1 shape=1x3 min=-2 max=3.5 sum=2.5')
    diag = DiagnosticArray(status=[
        DiagnosticStatus(level=DiagnosticStatus.WARN, name='sim', message='slow',
                         values=[KeyValue(key='dropped', value='3'),
                                 KeyValue(key='rate', value='990')]),
        DiagnosticStatus(name='clf', message='ok')])
    assert summarize(diag) == 'stamp=0.000000000 sim [1] slow dropped=3 rate=990 | clf [0] ok'


@pytest.mark.pure
def test_rate_meter_window():
    meter = RateMeter(window_s=1.0)
    assert meter.report() == 'no message yet'
    for i in range(300):                  # 100 Hz for 3 s; only the last second counts
        meter.add(i * 10_000_000)
    assert len(meter.times) == 101
    assert meter.report().startswith('average rate: 100.000 Hz')


@pytest.mark.pure
def test_rate_meter_reports_silence_not_the_stale_average():
    meter = RateMeter(window_s=2.0, silence_s=1.0)
    assert meter.report(0) == 'no message yet'
    for i in range(100):                  # 50 Hz for 2 s, then nothing
        meter.add(i * 20_000_000)
    last = 99 * 20_000_000
    assert meter.report(last + 500_000_000).startswith('average rate: 50.000 Hz')
    assert meter.report(last + 1_500_000_000) == 'no message for 1.5 s'
    assert meter.report(last + 10_000_000_000) == 'no message for 10.0 s'
    slow = RateMeter(window_s=30.0, silence_s=1.0)   # 0.5 Hz: silent only after 3 periods
    for i in range(5):
        slow.add(i * 2_000_000_000)
    assert slow.report(8_000_000_000 + 5_000_000_000).startswith('average rate: 0.500 Hz')
    assert slow.report(8_000_000_000 + 6_500_000_000) == 'no message for 6.5 s'
