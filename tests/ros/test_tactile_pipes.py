"""``tactile ... | head``: a verb whose output pipe closes ends quietly (exit 0, no traceback),
and a tool whose job is not printing (record, replay) finishes that job first."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
from std_msgs.msg import String

from tactile_common.ros.qos import PUBLISHER_QOS
from tactile_tools.io.bag_record import BagRecorder

from helpers.graph import PROBE_QOS

pytestmark = [pytest.mark.processes, pytest.mark.slow]

TACTILE = str(Path(sys.executable).parent / 'tactile')
TOPIC = '/pipe/chatter'


def through_head(graph, tmp_path, command: str, lines: int, both: bool = False,
                 timeout: float = 90.0):
    """Run ``tactile COMMAND | head -n LINES`` in bash while spinning ``graph``; return the
    exit code of tactile (not of head), head's output and tactile's stderr."""
    err = tmp_path / f'err{time.monotonic_ns()}.txt'
    redirect = '2>&1' if both else f'2>{err}'
    script = (f'{TACTILE} {command} {redirect} | head -n {lines}; '
              f'echo "exit=${{PIPESTATUS[0]}}" >&2')
    proc = subprocess.Popen(['bash', '-c', script], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + timeout
    while proc.poll() is None:
        assert time.monotonic() < deadline, f'{command} | head -n {lines} still running'
        graph.spin_once(0.02)
    out, tail = proc.communicate()
    code = int(tail.strip().rsplit('exit=', 1)[1])
    return code, out, (err.read_text() if err.exists() else '') + tail


@pytest.fixture
def chatter(graph):
    node = graph.add(graph.probe({}, name='pipe_talker'))
    pub = node.create_publisher(String, TOPIC, PUBLISHER_QOS)
    node.create_timer(0.02, lambda: pub.publish(String(data='x' * 20)))
    return graph


@pytest.mark.parametrize('command, lines', [
    (f'inspect echo {TOPIC}', 3),
    (f'inspect echo {TOPIC} --summary', 1),
    (f'inspect hz {TOPIC} --window 1', 1),
    ('inspect list --all', 0),
    ('inspect node list', 0),
    ('--help', 1),
    ('inspect --help', 0),
    ('record --help', 0),
])
def test_printing_verbs_end_quietly_when_the_pipe_closes(chatter, tmp_path, command, lines):
    code, out, err = through_head(chatter, tmp_path, command, lines)
    assert code == 0, err
    assert 'Traceback' not in err and 'BrokenPipe' not in err, err
    assert len(out.splitlines()) == lines


def test_record_finishes_its_bag_when_its_summary_cannot_be_printed(chatter, tmp_path):
    bag = tmp_path / 'bag'
    code, _, err = through_head(chatter, tmp_path,
                                f'record -o {bag} --topics {TOPIC} --max-messages 5', 0,
                                both=True)
    assert code == 0, err
    assert 'Traceback' not in err, err
    assert (bag / 'metadata.yaml').is_file()


def test_replay_publishes_everything_when_its_summary_cannot_be_printed(graph, tmp_path):
    from rosbags.typesys import Stores, get_typestore
    types = get_typestore(Stores.ROS2_JAZZY)
    msg_type = types.types['std_msgs/msg/String']
    bag = tmp_path / 'chatter'
    with BagRecorder(bag) as rec:
        rec.add_topic('/pipe/replayed', 'std_msgs/msg/String')
        for i in range(20):
            cdr = bytes(types.serialize_cdr(msg_type(data=str(i)), msg_type.__msgtype__))
            rec.write('/pipe/replayed', cdr, i * 1_000_000)
    got = graph.probe({'/pipe/replayed': String}, qos=PROBE_QOS).got['/pipe/replayed']
    code, _, err = through_head(graph, tmp_path, f'replay {bag} --wait-subscribers 20', 0,
                                both=True)
    assert code == 0, err
    assert 'Traceback' not in err, err
    graph.spin_until(lambda: len(got) == 20, 10.0, 'every replayed message')
