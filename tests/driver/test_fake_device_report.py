"""``tactile fake-device`` says what it sent and what it corrupted when it ends, also on Ctrl-C,
so its counts can be held against the driver's /diagnostics."""

from __future__ import annotations

import fcntl
import json
import os
import re
import signal
import struct
import subprocess
import sys
import termios
import threading
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from helpers.graph import spin_until

pytestmark = pytest.mark.processes

BIN = Path(sys.executable).parent
FAULTS = ['--drop', '0.1', '--bit-flips', '0.1', '--truncate', '0.1', '--garbage', '0.2',
          '--fault-seed', '3']
QUICK = ['--objects', 'banana', '--poses-per-object', '2', '--resolution', '16']


def fake_device(*args):
    return subprocess.Popen([str(BIN / 'tactile'), 'fake-device', '--pty', *QUICK, *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def pty_path(proc) -> str:
    line = proc.stdout.readline()
    m = re.match(r'fake_device: (/dev/pts/\d+)', line)
    assert m, f'no pty path: {line!r} {proc.stderr.read() if proc.poll() is not None else ""}'
    return m.group(1)


def counts(err: str) -> dict:
    """The ``fake_device: counts {...}`` line of its stderr."""
    m = re.search(r'^fake_device: counts (\{.*\})$', err, re.M)
    assert m, err
    return json.loads(m.group(1))


def interrupted_counts(proc, fd: int) -> dict:
    """SIGINT ``proc``, close the reader ``fd``; -> the counts of a clean, interrupted end
    whose counts add up."""
    try:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
        os.close(fd)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert 'Traceback' not in err, err
    c = counts(err)
    assert c['intact'] == c['frames'] - c['drop'] - c['bit_flip'] - c['truncate'], c
    assert re.search(rf'interrupted \(SIGINT\): sent {c["frames"]} frames', err), err
    return c


def test_ctrl_c_while_streaming_reports_what_was_sent_and_corrupted():
    proc = fake_device('--rate', '1000', *FAULTS)
    try:
        fd = os.open(pty_path(proc), os.O_RDONLY | os.O_NOCTTY)   # a reader: it streams
        got = bytearray()

        def read():
            while True:
                try:
                    chunk = os.read(fd, 65536)
                except OSError:
                    return
                if not chunk:
                    return
                got.extend(chunk)
        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        deadline = time.monotonic() + 30.0
        while len(got) < 200_000 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
    except BaseException:
        proc.kill()
        raise
    c = interrupted_counts(proc, fd)
    assert c['frames'] > 50, c
    assert c['drop'] > 0 and c['bit_flip'] > 0 and c['truncate'] > 0 and c['garbage'] > 0, c
    assert len(got) <= c['bytes'], c


def wait_until_full(fd: int, deadline_s: float = 30.0) -> bool:
    """Poll the bytes waiting on the pty ``fd`` (FIONREAD) until they stop growing."""
    def waiting() -> int:
        return struct.unpack('i', fcntl.ioctl(fd, termios.FIONREAD, b'\0' * 4))[0]
    deadline, last = time.monotonic() + deadline_s, -1
    while time.monotonic() < deadline:
        now = waiting()
        if now > 0 and now == last:
            return True
        last = now
        time.sleep(0.2)
    return False


def test_ctrl_c_while_nobody_reads_the_line_ends_it_with_consistent_counts():
    proc = fake_device('--rate', '0', *FAULTS)
    try:
        fd = os.open(pty_path(proc), os.O_RDONLY | os.O_NOCTTY)   # opened, never read: it fills
        assert wait_until_full(fd), 'the line never filled'
    except BaseException:
        proc.kill()
        raise
    c = interrupted_counts(proc, fd)
    assert c['frames'] > 0 and c['bytes'] > 0, c


def test_its_counts_match_the_drivers_diagnostics(graph):
    frames = 200
    device = fake_device('--rate', '500', '--max-frames', str(frames), *FAULTS)
    driver = None
    statuses = []
    probe = graph.add(Node('fd_probe', context=graph.ctx))
    probe.create_subscription(DiagnosticArray, '/diagnostics',
                              lambda m: statuses.extend(m.status), 1000)
    try:
        path = pty_path(device)
        driver = subprocess.Popen([str(BIN / 'serial_driver_node'), '--ros-args', '-r',
                                   '__ns:=/fd_report', '-p', f'port:={path}'],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

        def driver_values():
            for s in reversed(statuses):
                if s.name.startswith('/fd_report/serial_driver_node'):
                    return {kv.key: kv.value for kv in s.values}
            return {}
        spin_until(graph.executor, lambda: int(driver_values().get('bytes_read', 0)) > 0, 60.0,
                   'the driver reading the fake skin', alive=[device, driver])
        # every frame sent (the device keeps the pty open), and the driver has read all of it
        last = [None, time.monotonic()]

        def settled():
            v = driver_values()
            if v.get('bytes_read') != last[0]:
                last[:] = [v.get('bytes_read'), time.monotonic()]
            return time.monotonic() - last[1] > 2.0
        spin_until(graph.executor, settled, 60.0, 'the driver to read everything',
                   alive=[device, driver])
        device.send_signal(signal.SIGINT)
        _, err = device.communicate(timeout=30)
        values = driver_values()
    finally:
        for p in (device, driver):
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.communicate(timeout=20)
                except subprocess.TimeoutExpired:
                    p.kill()
    c = counts(err)
    assert c['frames'] == frames, c
    assert int(values['bytes_read']) == c['bytes'], (values, c)
    assert int(values['published']) == c['intact'], (values, c)   # every intact frame, no other
    corrupted = c['drop'] + c['bit_flip'] + c['truncate']
    refused = sum(int(v) for k, v in values.items()
                  if k in ('dropped.crc', 'dropped.header_crc', 'dropped.truncated')
                  or k.startswith('dropped.bad_header.'))
    assert 0 < refused <= c['bit_flip'] + c['truncate'], (values, c)
    assert int(values['frames_missed']) <= corrupted, (values, c)   # a corrupt tail leaves no gap


def test_the_chain_option_sends_a_spec_naming_it_then_adc_counts(tmp_path):
    from tactile_cs.core.chain import ChainSpec, MeasurementChain
    from tactile_cs.core.spec import MeasurementSpec
    from tactile_driver.core import frame as fmt
    out = tmp_path / 'wire.bin'
    out.write_bytes(b'')
    res = subprocess.run([str(BIN / 'tactile'), 'fake-device', '--port', str(out), *QUICK,
                          '--measurements', '16', '--block-size', '16', '--max-frames', '3',
                          '--rate', '1000', '--chain', 'bits=8,full_scale=0.16,sigma_y=0.001'],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    got = fmt.FrameDecoder().feed(out.read_bytes())
    assert [f.kind for f in got] == ['spec_json'] + ['measurements_i16'] * 3
    spec = MeasurementSpec.from_json(got[0].data.decode())
    chain = ChainSpec(bits=8, full_scale=0.16, sigma_y=0.001)
    assert spec.chain == chain and all(f.bits == 8 for f in got[1:])
    chained = MeasurementChain(chain, spec.build())
    assert all(f.scale == chained.scale for f in got[1:])


@pytest.mark.parametrize('args, message', [
    (['--chain', 'bits=8,full_scale=0.16'], '--chain needs --measurements M'),
    (['--measurements', '16', '--chain', 'bits=8'], 'bits needs a full_scale'),
])
def test_a_bad_chain_option_is_refused_before_simulating(tmp_path, args, message):
    res = subprocess.run([str(BIN / 'tactile'), 'fake-device', '--port', str(tmp_path / 'x'),
                          *QUICK, *args], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and message in res.stderr
