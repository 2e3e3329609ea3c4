"""The node executables as separate processes (.venv/bin/<exe> --ros-args ...), a probe node here.

Every subprocess gets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, this test's ROS_DOMAIN_ID and a
ROS_LOG_DIR, logs to a file of the test's directory and is stopped in teardown. Cross-process
discovery can stall ~3 s, so every wait is a deadline of at least 10 s.
"""

import numpy as np
import pytest
from sensor_msgs.msg import Image
from std_msgs.msg import Header

from tactile_classify.core.model_io import load_model
from tactile_common.ros.conversions import image_to_array, stamp_to_ns
from tactile_cs.core.sbhe import make_operator

from helpers.graph import PROBE_QOS
from helpers.models import trained_model
from helpers.processes import Processes, wait_for_output

pytestmark = pytest.mark.processes

OBJECTS = ['cup', 'drill', 'cereal_box', 'volleyball', 'gravy_can']


@pytest.fixture(scope='module')
def model_file(tmp_path_factory):
    return trained_model(tmp_path_factory.mktemp('model'), OBJECTS, seed=21)


@pytest.fixture
def procs(tmp_path):
    """Start node executables (each logs to a file); stopped in teardown."""
    ps = Processes(tmp_path)

    def start(exe, env_extra=None, **params):
        return ps.start(exe, *(f'{k}:={v}' for k, v in params.items()), env_extra=env_extra)
    yield start
    ps.close()


@pytest.fixture
def probe(graph):
    """A node of this process recording topics (``probe.record``) into ``probe.got``."""
    node = graph.probe({})

    def record(topic, msg_type):
        node.got[topic] = []
        node.create_subscription(msg_type, topic, node.got[topic].append, PROBE_QOS)

    node.record, node.spin_until, node.spin_for = record, graph.spin_until, graph.spin_for
    return node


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
    probe.spin_until(lambda: len(got['/tactile/label']) >= frames
                     and len(got['/tactile/true_label']) >= frames
                     and len(got['/tactile/image']) >= frames, 40.0, f'{frames} labels',
                     (comp, clf, sim))
    probe.spin_for(0.5)  # nothing more may arrive

    labels = {stamp_to_ns(m.stamp): m.frame_id for m in got['/tactile/label']}
    truth = {stamp_to_ns(m.stamp): m.frame_id for m in got['/tactile/true_label']}
    images = {stamp_to_ns(m.header.stamp): image_to_array(m).copy() for m in got['/tactile/image']}
    assert len(got['/tactile/label']) == len(labels) == frames
    assert set(labels) == set(truth) == set(images)
    model, spec = load_model(model_file)
    order = sorted(images)
    offline = model.predict(spec.measurement.build().apply(np.stack([images[ns].reshape(-1)
                                                                     for ns in order])))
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

    for proc in (mismatch, no_file, no_spec):
        proc.wait(timeout=60)
    err = mismatch.log_path.read_text()
    assert mismatch.returncode == 3, err
    assert 'mismatch' in err and 'refusing to start' in err
    assert spec.measurement.fingerprint in err and theirs in err
    assert 'seed 0 vs 1' in err
    err = no_file.log_path.read_text()
    assert no_file.returncode == 2 and str(tmp_path / 'nope') in err, err
    err = no_spec.log_path.read_text()
    assert (no_spec.returncode == 3
            and 'no /tactile/measurement_spec within spec_timeout_s = 1 s' in err), err


def test_classifier_process_started_first_waits_for_the_spec_then_classifies(procs, probe,
                                                                             model_file):
    """Start order: the classifier executable starts alone (default spec_timeout_s = 0: it waits
    indefinitely, saying so every 5 s; that it is still waiting after two such reports, > 10 s, is
    test_ros_names); then the compressor and the simulator start and labels flow."""
    probe.record('/tactile/label', Header)
    clf = procs('classifier_node', model_path=model_file)
    line = 'still waiting for the latched measurement spec'
    rest = wait_for_output(clf, line, 60.0).split(line, 1)[1].split('\n', 1)[0]
    assert 'on /tactile/measurement_spec' in rest and 'waiting indefinitely' in rest, rest
    comp = procs('compressor_node')
    sim = procs('simulator_node', objects=f'[{",".join(OBJECTS)}]', poses_per_object=2,
                rate_hz=50.0)
    probe.spin_until(lambda: len(probe.got['/tactile/label']) >= 5, 40.0, 'labels',
                     (clf, comp, sim))
