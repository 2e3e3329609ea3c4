"""A depth-binned classifier in the node graph, in one process: the simulator (press_in_time)
publishes each frame's travel past the object's top on tactile/press_travel; the classifier
matches each measurement frame to its travel by stamp, labels it with its bin's model and
decides each press once. Real nodes on one executor; waits are deadlines, never fixed sleeps."""

import json

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from sensor_msgs.msg import Image, TimeReference
from std_msgs.msg import Header, String

from tactile_common.ros.conversions import array_to_image, stamp_to_ns
from tactile_common.ros.qos import PUBLISHER_QOS
from tactile_cs.core.sbhe import make_operator
from tactile_sim.core.press import press_schedule
from tactile_sim.nodes.simulator_node import SimulatorNode

from helpers.chains import params, start_compressor_and_classifier
from helpers.graph import DiagnosticsProbe
from helpers.models import depth_binned_model
from helpers.presses import OBJECTS, PRESS, RATE, press_profile

pytestmark = pytest.mark.ros

PROFILE = press_profile()
# one frame per mm at this speed: bins a few frames wide
EDGES_MM = (0.0, 2.0, 4.0, 6.0, 8.0, 9.95, 10.0)
TRAIN_POSES = list(range(0, 360, 6))
TEST_POSES = [7, 133, 251]   # none of them trained on




@pytest.fixture(scope='module')
def binned(tmp_path_factory):
    return depth_binned_model(tmp_path_factory.mktemp('binned'), OBJECTS, PROFILE, RATE,
                              TRAIN_POSES, EDGES_MM)




def test_simulator_publishes_each_frames_travel_with_its_stamp(graph):
    probe = graph.probe({'/tactile/image': Image, '/tactile/press_travel': PointStamped})
    per_press = len(press_schedule(PROFILE, RATE))
    graph.add(SimulatorNode(context=graph.ctx, parameter_overrides=params(
        objects=OBJECTS[:1], mode='press_in_time', perturbations=[0, 1], rate_hz=RATE,
        max_frames=2 * per_press, wait_for_subscribers=1, **PRESS)))
    got = probe.got
    graph.spin_until(lambda: all(len(v) >= 2 * per_press for v in got.values()), 20.0,
                     'every frame and its travel')
    images = {stamp_to_ns(m.header.stamp): m for m in got['/tactile/image']}
    travel = {stamp_to_ns(m.header.stamp): m for m in got['/tactile/press_travel']}
    assert set(travel) == set(images)
    z = [travel[s].point.z for s in sorted(travel)]
    # the schedule's travel past the top, twice (two presses), in frame order
    np.testing.assert_allclose(z, np.tile(press_schedule(PROFILE, RATE).depths, 2), atol=1e-12)
    assert {m.header.frame_id for m in travel.values()} == {images[min(images)].header.frame_id}
    assert all(m.point.x == 0 and m.point.y == 0 for m in travel.values())


def test_depth_binned_classifier_decides_each_press_from_frames_and_travel(graph, binned):
    model_file, summary = binned
    per_press = len(press_schedule(PROFILE, RATE))
    n_presses = len(OBJECTS) * len(TEST_POSES)
    frames = n_presses * per_press
    probe = graph.probe({'/tactile/label': Header, '/tactile/class_probabilities': Image,
                         '/tactile/decision': String, '/tactile/true_press': TimeReference,
                         '/tactile/true_label': Header})
    clf = start_compressor_and_classifier(graph, model_file, decision_rule='sequential',
                                          decision_threshold=0.98,
                                          evidence_weight=summary['evidence_weight'])
    assert clf.binned and clf._travel_sub.topic_name == '/tactile/press_travel'
    graph.add(SimulatorNode(context=graph.ctx, parameter_overrides=params(
        objects=OBJECTS, mode='press_in_time', perturbations=TEST_POSES, rate_hz=RATE, seed=3,
        max_frames=frames, wait_for_subscribers=1, **PRESS)))
    got = probe.got
    graph.spin_until(lambda: len(got['/tactile/label']) >= frames
                     and len(got['/tactile/decision']) >= n_presses, 30.0,
                     f'{frames} labels and {n_presses} decisions')
    graph.spin_for(0.3)   # any extra decision would arrive now
    assert len(got['/tactile/label']) == frames == len(got['/tactile/class_probabilities'])
    assert 'no_travel' not in clf.counter.dropped and clf.unmatched_run == 0
    truth = {stamp_to_ns(m.stamp): m.frame_id for m in got['/tactile/true_label']}
    press_class = {int(m.source): truth[stamp_to_ns(m.header.stamp)]
                   for m in got['/tactile/true_press']}
    decisions = [json.loads(m.data) for m in got['/tactile/decision']]
    assert sorted(d['press'] for d in decisions) == list(range(n_presses)), decisions
    correct = sum(d['class'] == press_class[d['press']] for d in decisions)
    # chance is 1/3; the offline decisions of the same model on its held-out presses
    assert correct >= n_presses - 2, (correct, summary['test'], decisions)
    assert all(d['rule'] == 'sequential' and d['confidence'] >= 0.98 for d in decisions)
    # decided after the onset, within the press's own frames (a late timer's burst of frames
    # moves stamps, not frame counts)
    assert all(d['time_since_onset_s'] >= 0 and d['frames'] < per_press for d in decisions)
    labels_ok = np.mean([truth[stamp_to_ns(m.stamp)] == m.frame_id for m in got['/tactile/label']])
    assert labels_ok > 0.5


def test_frames_without_travel_are_dropped_counted_and_reported(graph, binned):
    model_file, _ = binned
    diag = DiagnosticsProbe(graph.probe({}, name='diag'))
    labels = graph.probe({'/tactile/label': Header}, name='labels')
    clf = start_compressor_and_classifier(graph, model_file, decision_rule='none')
    node = graph.add(Node('arm_and_skin', context=graph.ctx))
    travel_pub = node.create_publisher(PointStamped, '/tactile/press_travel', PUBLISHER_QOS)
    meas_pub = node.create_publisher(Image, '/tactile/measurements', PUBLISHER_QOS)
    graph.spin_until(lambda: travel_pub.get_subscription_count() >= 1
                     and meas_pub.get_subscription_count() >= 1, 10.0, 'the classifier')
    fingerprint = make_operator('sbhe', 4096, 64, 32, 0).spec.fingerprint
    stamps = [(100, k * 1_000_000) for k in range(10)]

    def travel(sec, ns):
        msg = PointStamped()
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, ns
        msg.point.z = 0.005
        travel_pub.publish(msg)
    for sec, ns in stamps[::2]:   # the arm reports every other frame only
        travel(sec, ns)
    graph.spin_until(lambda: len(clf._travel) == 5, 10.0, 'five travels')
    for sec, ns in stamps:
        stamp = Header().stamp
        stamp.sec, stamp.nanosec = sec, ns
        meas_pub.publish(array_to_image(np.zeros((1, 64), np.float32), stamp, fingerprint))
    # frames 1, 3, 5, 7 were passed by a newer travel: dropped; frame 9 waits for its own
    graph.spin_until(lambda: clf.counter.received >= 10 and len(labels.got['/tactile/label']) >= 5
                     and clf.counter.dropped.get('no_travel', 0) >= 4, 10.0,
                     'ten frames in, five labels and four frames dropped')
    assert len(clf._waiting) == 1 and clf.counter.dropped['no_travel'] == 4
    travel(100, 10_000_000)   # the arm's next report: frame 9 has none
    graph.spin_until(lambda: clf.counter.dropped.get('no_travel', 0) >= 5, 10.0,
                     'the last frame dropped')
    assert sorted(stamp_to_ns(m.stamp) for m in labels.got['/tactile/label']) == \
        [sec * 10 ** 9 + ns for sec, ns in stamps[::2]]
    assert clf.unmatched_run == 1   # the last frame had no travel
    graph.spin_until(lambda: diag.values('/classifier_node').get('dropped.no_travel') == '5',
                     10.0, 'dropped.no_travel = 5 on /diagnostics')
    status = diag.latest('/classifier_node')
    assert status.level == DiagnosticStatus.WARN
    graph.spin_until(lambda: 'no travel on /tactile/press_travel' in (
        diag.latest('/classifier_node').message), 10.0, 'the no-travel warning')


def test_depth_binned_classifier_warns_when_no_travel_is_published(graph, binned):
    model_file, _ = binned
    diag = DiagnosticsProbe(graph.probe({}, name='diag'))
    clf = start_compressor_and_classifier(graph, model_file, stale_timeout_s=0.3)
    # poses mode: frames, but no travel
    graph.add(SimulatorNode(context=graph.ctx, parameter_overrides=params(
        objects=OBJECTS, poses_per_object=30, rate_hz=200.0, wait_for_subscribers=1)))
    graph.spin_until(lambda: clf.counter.dropped.get('no_travel', 0) >= 5, 20.0,
                     'frames dropped for want of travel')
    graph.spin_until(lambda: (diag.latest('/classifier_node') is not None
                              and diag.latest('/classifier_node').level == DiagnosticStatus.WARN
                              and 'travel' in diag.latest('/classifier_node').message), 10.0,
                     'a WARN about the travel')
    assert clf.counter.published == 0
