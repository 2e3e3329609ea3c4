"""The node executables as separate processes (.venv/bin/<exe> --ros-args ...), a probe node here.

Every subprocess gets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, this test's ROS_DOMAIN_ID and a
ROS_LOG_DIR, and is killed in teardown. Cross-process discovery can stall ~3 s, so every wait is
a deadline of at least 10 s.
"""

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image
from std_msgs.msg import Header

from tactile_classify.core.dagsvm import DAGSVM
from tactile_classify.core.features import FeatureSpec
from tactile_classify.core.model_io import load_model, save_model
from tactile_cs.core.sbhe import make_operator
from tactile_sim.core.dataset import generate_dataset
from tactile_sim.core.objects import CLASS_NAMES
from tactile_common.ros.conversions import image_to_array, stamp_to_ns

from helpers.graph import spin_until

BIN = Path(sys.executable).parent
OBJECTS = ['cup', 'drill', 'cereal_box', 'volleyball', 'gravy_can']
PROBE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture(scope='module')
def model_file(tmp_path_factory):
    ds = generate_dataset(OBJECTS, resolutions=(64,), perturbations=np.arange(0, 360, 24), seed=21,
                          progress=False)
    op = make_operator('sbhe', n=4096, m=64, block_size=32, seed=0)
    y = np.array([CLASS_NAMES.index(ds.class_names[k]) for k in ds.labels])
    model = DAGSVM(C=0.05).fit(op.apply(ds.raw[64].reshape(len(ds), -1)), y)
    npz, _ = save_model(model, FeatureSpec.compressed(op.spec), tmp_path_factory.mktemp('model') / 'm',
                        class_names=CLASS_NAMES)
    return str(npz)


@pytest.fixture
def procs(tmp_path):
    """Start node executables; all are killed (and reaped) in teardown."""
    started = []
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=os.environ['ROS_DOMAIN_ID'], ROS_LOG_DIR=str(tmp_path / 'ros_log'))

    def start(exe, env_extra=None, **params):
        args = [str(BIN / exe), '--ros-args']
        for k, v in params.items():
            args += ['-p', f'{k}:={v}']
        p = subprocess.Popen(args, env=dict(env, **(env_extra or {})), stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
        started.append(p)
        return p

    yield start
    for p in started:
        if p.poll() is None:
            p.kill()
        try:
            p.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            pass


@pytest.fixture
def probe():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = Node('process_probe', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    node.got = {}

    def record(topic, msg_type):
        node.got[topic] = []
        node.create_subscription(msg_type, topic, node.got[topic].append, PROBE_QOS)

    def spin_until_(cond, timeout, what, procs=()):
        spin_until(executor, cond, timeout, what, alive=procs, period=0.02)

    def drain(seconds):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.02)

    node.record, node.spin_until, node.drain = record, spin_until_, drain
    yield node
    executor.remove_node(node)
    node.destroy_node()
    executor.shutdown()
    ctx.try_shutdown()


def test_three_executables_label_every_frame(procs, probe, model_file):
    frames = 40
    for topic, msg_type in (('/tactile/label', Header), ('/tactile/true_label', Header),
                            ('/tactile/image', Image)):
        probe.record(topic, msg_type)
    comp = procs('compressor_node')
    clf = procs('classifier_node', model_path=model_file, spec_timeout_s=30.0)
    # the classifier subscribes to the measurements only once it has accepted the latched spec
    probe.spin_until(lambda: probe.count_subscribers('/tactile/measurements') >= 1
                     and probe.count_publishers('/tactile/measurements') >= 1, 30.0,
                     'the classifier to accept the spec', (comp, clf))
    sim = procs('simulator_node', objects=f'[{",".join(OBJECTS)}]', seed=9, max_frames=frames,
                rate_hz=50.0, wait_for_subscribers=2)  # the compressor + this probe
    got = probe.got
    probe.spin_until(lambda: len(got['/tactile/label']) >= frames and len(got['/tactile/true_label']) >= frames
                     and len(got['/tactile/image']) >= frames, 40.0, f'{frames} labels', (comp, clf, sim))
    probe.drain(0.5)  # nothing more may arrive

    labels = {stamp_to_ns(m.stamp): m.frame_id for m in got['/tactile/label']}
    truth = {stamp_to_ns(m.stamp): m.frame_id for m in got['/tactile/true_label']}
    images = {stamp_to_ns(m.header.stamp): image_to_array(m).copy() for m in got['/tactile/image']}
    assert len(got['/tactile/label']) == len(labels) == frames
    assert set(labels) == set(truth) == set(images)
    model, spec = load_model(model_file)
    order = sorted(images)
    offline = model.predict(spec.measurement.build().apply(np.stack([images[ns].reshape(-1) for ns in order])))
    assert [labels[ns] for ns in order] == [model.class_names_[int(c)] for c in offline]
    assert set(truth.values()) <= set(OBJECTS)
    for p in (comp, clf, sim):
        assert p.poll() is None, f'{p.args[0]} died'


def test_classifier_startup_failures_exit_nonzero_naming_the_problem(procs, tmp_path, model_file):
    """A compressor with another seed (refuse to start, name both fingerprints and the field that
    differs), a missing model file (exit 2), no spec within spec_timeout_s. Started together: each
    executable pays ~2-3 s of imports. (No model_path at all: test_ros_params.)"""
    model, spec = load_model(model_file)
    theirs = make_operator('sbhe', n=4096, m=64, block_size=32, seed=1).spec.fingerprint
    procs('compressor_node', seed=1)
    mismatch = procs('classifier_node', model_path=model_file, spec_timeout_s=30.0)
    no_file = procs('classifier_node', model_path=str(tmp_path / 'nope.npz'))
    # discovery OFF: this one can never see the seed-1 compressor (or any other)
    no_spec = procs('classifier_node', {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'OFF'},
                    model_path=model_file, spec_timeout_s=1.0)

    _, err = mismatch.communicate(timeout=60)
    assert mismatch.returncode == 3, err
    assert 'mismatch' in err and 'refusing to start' in err
    assert spec.measurement.fingerprint in err and theirs in err
    assert 'seed 0 vs 1' in err
    _, err = no_file.communicate(timeout=60)
    assert no_file.returncode == 2 and str(tmp_path / 'nope') in err, err
    _, err = no_spec.communicate(timeout=60)
    assert no_spec.returncode == 3 and 'no /tactile/measurement_spec within spec_timeout_s = 1 s' in err, err


def test_classifier_process_started_first_outlives_the_old_timeout_and_classifies(procs, probe, model_file):
    """Start order: the classifier executable starts alone (default spec_timeout_s = 0) and is
    still running 11 s later (the old default exited with code 3 after 10 s); then the compressor
    and the simulator start and labels flow."""
    probe.record('/tactile/label', Header)
    clf = procs('classifier_node', model_path=model_file)
    # the node is up (its label publisher is in the graph); from then on it waits alone for 11 s
    probe.spin_until(lambda: probe.count_publishers('/tactile/label') >= 1, 60.0, 'the classifier', (clf,))
    alone_until = time.monotonic() + 11.0
    probe.spin_until(lambda: time.monotonic() > alone_until, 20.0, 'the old spec timeout to pass', (clf,))
    comp = procs('compressor_node')
    sim = procs('simulator_node', objects=f'[{",".join(OBJECTS)}]', poses_per_object=2, rate_hz=50.0)
    probe.spin_until(lambda: len(probe.got['/tactile/label']) >= 5, 40.0, 'labels', (clf, comp, sim))
    clf.terminate()
    _, err = clf.communicate(timeout=30)
    assert 'still waiting for the latched measurement spec' in err and 'on /tactile/measurement_spec' in err
