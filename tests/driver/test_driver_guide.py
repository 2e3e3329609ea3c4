"""docs/bring_your_own_skin.md end to end: every command of the guide, verbatim, as separate
processes (one per terminal) with the fake skin: check the stream, tare, record touches of three
objects, train on the recorded bag, run driver -> compressor -> classifier, then the
measurements mode. Each command string below must appear in the guide as written."""

import json
import os
import shlex
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.node import Node

pytestmark = pytest.mark.processes

GUIDE = Path(__file__).resolve().parents[2] / 'docs' / 'bring_your_own_skin.md'
OBJECTS = ('banana', 'cracker_box', 'racquetball')

CHECK = ['tactile fake-device --pty --link skin0 --objects racquetball',
         'serial_driver_node --ros-args -p port:=skin0',
         'tactile inspect echo /tactile/image --count 3 --summary']
TARE = ['tactile fake-device --pty --link skin0 --rest-frames 3000 --zero-offset 0.001',
        'serial_driver_node --ros-args -p port:=skin0 '
        '-p calibration_path:=skin0_calibration.json',
        'tactile tare']
RECORD = ('tactile record -o bags/touches --topics /tactile/image '
          '/tactile/true_label --discovery-timeout 600')
TOUCH = ['tactile fake-device --pty --link skin0 --zero-offset 0.001 '
         '--objects banana --poses-per-object 30 --max-frames 30',
         'serial_driver_node --ros-args -p port:=skin0 '
         '-p calibration_path:=skin0_calibration.json -p label:=banana -p label_min_force:=0.002 '
         '-p wait_for_subscribers:=1']
TRAIN = ('tactile train --dataset bags/touches --out models/my_skin --m 64 '
         '--catalogue my_objects.yaml')
RUN = ['tactile fake-device --pty --link skin0 --zero-offset 0.001 '
       '--objects racquetball --seed 7',
       'serial_driver_node --ros-args -p port:=skin0 '
       '-p calibration_path:=skin0_calibration.json',
       'compressor_node --ros-args -p m:=64 -p seed:=0',
       'classifier_node --ros-args -p model_path:=models/my_skin.json '
       '-p catalogue:=my_objects.yaml',
       'tactile inspect echo /tactile/label --count 20 --timeout 60 --summary']
MEASURE = ['tactile fake-device --pty --link skin0 '
           '--objects racquetball --seed 7 --measurements 64 --phi-seed 0',
           'serial_driver_node --ros-args -p port:=skin0',
           'classifier_node --ros-args -p model_path:=models/my_skin.json '
       '-p catalogue:=my_objects.yaml',
           'tactile inspect echo /tactile/label --count 20 --timeout 60 --summary']


@pytest.mark.pure
def test_every_command_is_in_the_guide_verbatim():
    text = ' '.join(GUIDE.read_text().replace('\\\n', ' ').split())
    for cmd in CHECK + TARE + [RECORD] + TOUCH + [TRAIN] + RUN + MEASURE:
        assert ' '.join(cmd.split()) in text, f'not in {GUIDE.name}: {cmd}'


class Terminal:
    """One command of the guide in its own process, stdout+stderr collected."""

    def __init__(self, cmd, cwd, env):
        argv = shlex.split(cmd)
        exe = Path(sys.executable).parent / argv[0]  # what the user runs: the venv's executables
        assert exe.is_file(), f'{argv[0]} is not an executable of the venv'
        self.cmd = cmd
        self.proc = subprocess.Popen([str(exe)] + argv[1:], cwd=cwd, env=env, text=True,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        self.lines = []
        self._t = threading.Thread(target=self._read, daemon=True)
        self._t.start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line.rstrip('\n'))

    @property
    def output(self):
        return '\n'.join(self.lines)

    def wait_for(self, text, timeout=60.0):
        deadline = time.monotonic() + timeout
        while not any(text in line for line in self.lines):
            assert self.proc.poll() is None or any(text in line for line in self.lines), \
                f'{self.cmd} exited ({self.proc.returncode}) before {text!r}:\n{self.output}'
            assert time.monotonic() < deadline, f'no {text!r} from {self.cmd}:\n{self.output}'
            time.sleep(0.05)

    def finish(self, timeout=120.0):
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired as exc:
            self.proc.kill()
            raise AssertionError(f'{self.cmd} did not finish:\n{self.output}') from exc
        self._t.join(5)
        return self.proc.returncode

    def ctrl_c(self, timeout=20.0):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._t.join(5)


@pytest.fixture
def shell(tmp_path):
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / 'ros_log'), PYTHONUNBUFFERED='1')
    started = []

    def run(cmd):
        term = Terminal(cmd, tmp_path, env)
        started.append(term)
        return term
    yield run
    for term in started:
        term.ctrl_c()


@pytest.fixture
def diagnostics_probe():
    """Latest /diagnostics counts of serial_driver_node (1 Hz, so a late match loses nothing)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = Node('guide_probe', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    latest = {}

    def on_diag(msg):
        for st in msg.status:
            if st.name.startswith('/serial_driver_node'):
                latest.clear()
                latest.update({kv.key: kv.value for kv in st.values})
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 100)

    def wait_published(n, timeout, terms=()):
        deadline = time.monotonic() + timeout
        while int(latest.get('published', -1)) < n:
            assert time.monotonic() < deadline, f'driver never reported {n} published:\n' + \
                '\n'.join(f'$ {t.cmd}\n{t.output}' for t in terms)
            executor.spin_once(timeout_sec=0.05)
        latest.clear()
    yield wait_published
    executor.shutdown()
    node.destroy_node()
    ctx.try_shutdown()


def echoed_classes(term):
    return [line.split('class=')[1].split()[0] for line in term.lines if 'class=' in line]


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_the_guide_end_to_end_with_the_fake_skin(shell, diagnostics_probe, tmp_path):
    wait_published = diagnostics_probe

    # 1. the skin streams
    device = shell(CHECK[0])
    device.wait_for('fake_device: /dev/pts/')
    driver = shell(CHECK[1])
    echo = shell(CHECK[2])
    assert echo.finish() == 0, echo.output
    assert echo.output.count('encoding=32FC1 shape=64x64') >= 3, echo.output
    for term in (driver, device):
        term.ctrl_c()

    # 2. tare the untouched skin
    device = shell(TARE[0])
    device.wait_for('fake_device: /dev/pts/')
    driver = shell(TARE[1])
    driver.wait_for('connected')
    tare = shell(TARE[2])
    assert tare.finish() == 0, tare.output + driver.output
    assert 'tared 64 x 64 taxels' in tare.output and (tmp_path / 'skin0_calibration.json').is_file()
    for term in (driver, device):
        term.ctrl_c()

    # 3. record 30 touches of each object
    recorder = shell(RECORD)
    for obj in OBJECTS:
        device = shell(TOUCH[0].replace('banana', obj))
        device.wait_for('fake_device: /dev/pts/')
        driver = shell(TOUCH[1].replace('banana', obj))
        device.wait_for('sent 30 frames')
        wait_published(30, 60.0, (recorder, device, driver))
        for term in (driver, device):
            term.ctrl_c()
    recorder.ctrl_c(60.0)
    assert 'record: wrote' in recorder.output, recorder.output
    from tactile_sim.io.recorded_bag import read_recorded_bag
    ds = read_recorded_bag(tmp_path / 'bags/touches')
    counts = {ds.class_names[k]: int(n) for k, n in zip(*np.unique(ds.labels, return_counts=True))}
    # wait_for_subscribers: the driver opened the skin only once the recorder had subscribed
    assert all(counts.get(obj, 0) == 30 for obj in OBJECTS), counts

    # 4. train on the recorded bag with the guide's catalogue (its yaml block, verbatim)
    text = GUIDE.read_text()
    (tmp_path / 'my_objects.yaml').write_text(text.split('```yaml\n', 1)[1].split('```', 1)[0])
    train = shell(TRAIN)
    assert train.finish(300) == 0, train.output
    assert 'held-out accuracy' in train.output and (tmp_path / 'models/my_skin.json').is_file()
    model = json.loads((tmp_path / 'models/my_skin.json').read_text())
    assert model['class_names'] == list(OBJECTS)

    # 5. run: driver -> compressor -> classifier on a racquetball
    device = shell(RUN[0])
    device.wait_for('fake_device: /dev/pts/')
    procs = [shell(cmd) for cmd in RUN[1:4]]
    echo = shell(RUN[4])
    assert echo.finish(120) == 0, echo.output + '\n'.join(p.output for p in procs)
    classes = echoed_classes(echo)
    assert len(classes) == 20 and np.mean([c == 'racquetball' for c in classes]) >= 0.9, classes
    for term in procs + [device]:
        term.ctrl_c()

    # 6. measurements mode: the skin compresses, no compressor_node
    device = shell(MEASURE[0])
    device.wait_for('fake_device: /dev/pts/')
    driver = shell(MEASURE[1])
    driver.wait_for('device measurement spec')
    classifier = shell(MEASURE[2])
    echo = shell(MEASURE[3])
    assert echo.finish(120) == 0, echo.output + driver.output + classifier.output
    classes = echoed_classes(echo)
    assert len(classes) == 20 and np.mean([c == 'racquetball' for c in classes]) >= 0.9, classes
