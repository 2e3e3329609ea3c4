"""An empty Fast DDS port file, left by a process killed while creating it, must not hang a node:
plain rclpy hangs for good on one (in ``Node()``, deaf to SIGINT; docs/reliability.md), so every
entry point removes the stale empty port files of its domain before rclpy starts
(tactile_common.ros.middleware.fastdds, called by ``apply_ros_defaults``), and the suite does
so before each test.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tactile_common.ros.middleware.fastdds import (
    DOMAIN_GAIN,
    PORT_BASE,
    port_domain,
    remove_stale_empty_ports,
)

from helpers.processes import BIN, stacks_of

pytestmark = pytest.mark.processes

RAW_NODE = "import rclpy; rclpy.init(); from rclpy.node import Node; Node('raw'); print('created')"


@pytest.mark.pure
def test_only_stale_empty_port_segments_of_the_domain_are_removed(tmp_path):
    now = time.time()
    files = {'fastrtps_port7411': b'',            # domain 0, empty, old: left by a dead creator
             'fastrtps_port7413': b'',            # empty but 0.5 s old: being created right now
             'fastrtps_port7415': b'x',           # a real segment
             'fastrtps_port7661': b'',            # domain 1
             'fastrtps_port7411_el': b'',         # lock files are empty by design
             'fastrtps_0123abcd': b'', 'sem.fastrtps_port7411_mutex': b''}
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
        os.utime(tmp_path / name, (now - 10, now - 10))
    os.utime(tmp_path / 'fastrtps_port7413', (now - 0.5, now - 0.5))

    assert remove_stale_empty_ports(0, str(tmp_path), now=now) == ['fastrtps_port7411']
    assert remove_stale_empty_ports(None, str(tmp_path), now=now) == ['fastrtps_port7661']
    assert sorted(os.listdir(tmp_path)) == sorted(set(files) - {'fastrtps_port7411',
                                                                'fastrtps_port7661'})
    assert remove_stale_empty_ports(0, str(tmp_path / 'missing')) == []
    assert [port_domain(p) for p in (7000, 7400, 7649, 7650, 32411)] == [None, 0, 0, 1, 100]


@pytest.fixture
def empty_port_file():
    """A fresh domain of this worker (no participant in it) whose first participant's user-data
    port file (participant id 0: port base + 11) is empty, as a creator killed between creating and
    sizing it leaves it: without a lock file (``_el``; a stale one makes Fast DDS treat the port as
    a zombie and recreate it). Its mtime is an hour ahead, so no other process's clean-up touches it
    until the test makes it stale."""
    domain = (int(os.environ['ROS_DOMAIN_ID']) + 50) % 101
    path = Path('/dev/shm') / f'fastrtps_port{PORT_BASE + DOMAIN_GAIN * domain + 11}'
    Path(f'{path}_el').unlink(missing_ok=True)
    path.write_bytes(b'')
    os.utime(path, (time.time() + 3600, time.time() + 3600))
    yield domain, path
    path.unlink(missing_ok=True)


def _age(path: Path, seconds: float):
    os.utime(path, (time.time() - seconds, time.time() - seconds))


def test_a_node_removes_the_empty_port_file_that_hangs_a_raw_participant(empty_port_file, tmp_path):
    domain, path = empty_port_file
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))

    # the hazard on these wheels: plain rclpy never gets its node (and SIGINT cannot stop it)
    raw = subprocess.Popen([sys.executable, '-c', RAW_NODE], env=env, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    try:
        out, err = raw.communicate(timeout=5)
        pytest.fail(f'plain rclpy created its node despite the empty {path.name} (rc '
                    f'{raw.returncode}): these wheels no longer hang, see '
                    f'tactile_common.ros.middleware.fastdds\n{out}\n{err}')
    except subprocess.TimeoutExpired:
        pass
    finally:
        raw.kill()
        raw.communicate()
    assert path.exists() and path.stat().st_size == 0

    # the cure: a node's entry point removes the stale file and starts
    _age(path, 10)
    log = tmp_path / 'compressor.log'
    with open(log, 'w') as f:
        node = subprocess.Popen([str(BIN / 'compressor_node')], env=env, stdout=f,
                                stderr=subprocess.STDOUT)
    node.log_path = log
    try:
        deadline = time.monotonic() + 30
        while 'spec latched on' not in log.read_text():
            assert node.poll() is None, f'compressor_node died: {log.read_text()[-3000:]}'
            if time.monotonic() > deadline:
                pytest.fail(f'compressor_node did not start within 30 s{stacks_of([node])}')
            time.sleep(0.05)
        assert f'removed /dev/shm/{path.name}: an empty Fast DDS port file' in log.read_text()
        assert path.stat().st_size > 0     # the node's own port, created afresh
        node.send_signal(signal.SIGINT)
        assert node.wait(timeout=30) == 0, log.read_text()[-3000:]
    finally:
        if node.poll() is None:
            node.kill()
            node.wait(timeout=10)
