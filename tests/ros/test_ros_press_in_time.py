"""Presses in time through the node graph, in one process: the simulator's press_in_time mode
publishes each frame's press id and contact onset on tactile/true_press; a classifier whose model
carries a calibrator publishes class probabilities per frame and one decision per press.
Real nodes on one executor; waits are deadlines, never fixed sleeps."""

import json

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import Image, TimeReference
from std_msgs.msg import Header, String

from tactile_classify.core.model_io import load_model
from tactile_classify.nodes.classifier_node import ClassifierNode
from tactile_common.ros.conversions import image_to_array, stamp_to_ns
from tactile_common.ros.qos import PUBLISHER_QOS
from tactile_sim.core.press import generate_press_dataset, press_schedule
from tactile_sim.nodes.simulator_node import SimulatorNode

from helpers.chains import params, start_compressor_and_classifier
from helpers.models import calibrated_model
from helpers.presses import OBJECTS, PRESS, RATE, press_profile

pytestmark = pytest.mark.ros

PROFILE = press_profile()
SIGMA = 0.001   # the simulator's default taxel noise, newtons




def simulator(graph, perturbations, wait_for_subscribers=1, **extra):
    frames = len(OBJECTS) * len(perturbations) * len(press_schedule(PROFILE, RATE))
    return graph.add(SimulatorNode(context=graph.ctx, parameter_overrides=params(
        objects=OBJECTS, mode='press_in_time', perturbations=list(perturbations), rate_hz=RATE,
        seed=3, max_frames=frames, wait_for_subscribers=wait_for_subscribers, **PRESS, **extra)))


@pytest.fixture(scope='module')
def model_file(tmp_path_factory):
    return calibrated_model(tmp_path_factory.mktemp('calibrated'), OBJECTS)


def by_stamp(msgs, stamp=lambda m: m.header.stamp):
    return {stamp_to_ns(stamp(m)): m for m in msgs}




def test_press_in_time_publishes_each_frames_press_id_and_contact_onset(graph):
    perturbations = [0, 100]
    per_press = len(press_schedule(PROFILE, RATE))
    frames = len(OBJECTS) * len(perturbations) * per_press
    probe = graph.probe({'/tactile/image': Image, '/tactile/true_press': TimeReference,
                         '/tactile/true_label': Header})
    sim = simulator(graph, perturbations)
    got = probe.got
    graph.spin_until(lambda: all(len(got[t]) >= frames for t in got), 30.0, f'{frames} frames')
    graph.spin_for(0.2)
    images, presses = by_stamp(got['/tactile/image']), by_stamp(got['/tactile/true_press'])
    labels = by_stamp(got['/tactile/true_label'], lambda m: m.stamp)
    assert len(got['/tactile/true_press']) == frames and set(presses) == set(images) == set(labels)
    stamps = sorted(images)
    ids = [int(presses[s].source) for s in stamps]
    # press ids count up from 0, one per press of per_press consecutive frames
    assert ids == [k for k in range(len(OBJECTS) * len(perturbations)) for _ in range(per_press)]
    assert {presses[s].header.frame_id for s in stamps} == {images[stamps[0]].header.frame_id}

    # the same presses, simulated offline, in the node's publishing order
    ds = generate_press_dataset(OBJECTS, press_schedule(PROFILE, RATE), perturbations=perturbations,
                                noise_sigma=SIGMA, seed=3, progress=False)
    seen_classes = set()
    for press in range(len(ids) // per_press):
        own = stamps[press * per_press:(press + 1) * per_press]
        onsets = {stamp_to_ns(presses[s].time_ref) for s in own}
        assert len(onsets) == 1, 'one contact onset per press'
        onset = onsets.pop()
        assert own[0] < onset < own[-1]
        (truth,) = {labels[s].frame_id for s in own}
        seen_classes.add(truth)
        # the onset is on the press's timeline: its first frame's stamp + the schedule's onset
        matches = [k for k in range(len(ds)) if ds.class_names[ds.labels[k]] == truth
                   and np.allclose(image_to_array(images[own[-2]]).reshape(-1), ds.frames[k, -2])]
        assert len(matches) == 1, f'press {press} is not one of the simulated presses'
        after_ns = (ds.onset_time[matches[0]] - ds.schedule.times[0]) * 1e9
        assert abs(onset - own[0] - after_ns) <= 1
        # before the onset the skin reads noise only; at full depth the object presses on it
        # (frames by index, not stamp: a late timer's burst stamps them closer than nominal)
        t_onset = ds.onset_time[matches[0]]
        before = [image_to_array(images[s]).max() for j, s in enumerate(own)
                  if ds.schedule.times[j] < t_onset]
        assert before and max(before) < 6 * SIGMA
        assert image_to_array(images[own[per_press // 2 + 5]]).max() > 1.5 * max(before)
    assert seen_classes == set(OBJECTS)
    assert not sim.counter.dropped


def test_press_in_time_holds_the_first_frame_until_the_press_truth_has_its_subscribers(graph):
    images = graph.probe({'/tactile/image': Image}, name='images')
    sim = simulator(graph, [0], wait_for_subscribers=1, wait_for_press_subscribers=1)
    graph.spin_until(lambda: sim._image_pub.get_subscription_count() >= 1, 10.0, 'the image probe')
    graph.spin_for(0.3)
    assert images.got['/tactile/image'] == [] and sim.counter.published == 0
    truths = graph.probe({'/tactile/true_press': TimeReference}, name='truths')
    graph.spin_until(lambda: len(truths.got['/tactile/true_press']) >= 5, 10.0, '5 press truths')
    first = min(stamp_to_ns(m.header.stamp) for m in images.got['/tactile/image'])
    assert first == min(stamp_to_ns(m.header.stamp) for m in truths.got['/tactile/true_press'])
    assert truths.got['/tactile/true_press'][0].source == '0'


def test_poses_mode_publishes_no_press_truth(graph):
    probe = graph.probe({'/tactile/image': Image, '/tactile/true_press': TimeReference})
    graph.add(SimulatorNode(context=graph.ctx, parameter_overrides=params(
        objects=['cup'], poses_per_object=3, max_frames=3, rate_hz=200.0, wait_for_subscribers=1)))
    graph.spin_until(lambda: len(probe.got['/tactile/image']) >= 3, 10.0, '3 frames')
    graph.spin_for(0.2)
    assert probe.got['/tactile/true_press'] == []
    assert graph.nodes[-1].count_publishers('/tactile/true_press') == 0


def test_calibrated_classifier_publishes_probabilities_per_frame_and_one_decision_per_press(
        graph, model_file):
    perturbations = [7, 222]
    per_press = len(press_schedule(PROFILE, RATE))
    n_presses = len(OBJECTS) * len(perturbations)
    frames = n_presses * per_press
    probe = graph.probe({'/tactile/label': Header, '/tactile/class_probabilities': Image,
                         '/tactile/decision': String, '/tactile/true_press': TimeReference,
                         '/tactile/true_label': Header})
    clf = start_compressor_and_classifier(graph, model_file, decision_rule='consecutive',
                                          decision_threshold=0.6, decision_frames=2)
    simulator(graph, perturbations)
    got = probe.got
    graph.spin_until(lambda: len(got['/tactile/label']) >= frames
                     and len(got['/tactile/class_probabilities']) >= frames
                     and len(got['/tactile/decision']) >= n_presses, 30.0,
                     f'{frames} labels and probabilities, {n_presses} decisions')
    graph.spin_for(0.3)   # any extra decision would arrive now

    model, _ = load_model(model_file)
    order = [model.class_names_[int(c)] for c in model.classes_]
    labels = by_stamp(got['/tactile/label'], lambda m: m.stamp)
    proba = by_stamp(got['/tactile/class_probabilities'])
    assert len(got['/tactile/class_probabilities']) == frames and set(proba) == set(labels)
    for msg in proba.values():
        p = image_to_array(msg)
        assert msg.encoding == '32FC1' and p.shape == (1, len(order))
        assert msg.header.frame_id == ','.join(order)
        assert np.all(p >= 0) and abs(float(p.sum()) - 1.0) < 1e-5

    truth = by_stamp(got['/tactile/true_label'], lambda m: m.stamp)
    press_of = {s: int(m.source) for s, m in by_stamp(got['/tactile/true_press']).items()}
    onset_of = {int(m.source): stamp_to_ns(m.time_ref) for m in got['/tactile/true_press']}
    decisions = [json.loads(m.data) for m in got['/tactile/decision']]
    assert sorted(d['press'] for d in decisions) == list(range(n_presses)), decisions
    for d in decisions:
        stamp = d['stamp']['sec'] * 10 ** 9 + d['stamp']['nanosec']
        onset = d['onset']['sec'] * 10 ** 9 + d['onset']['nanosec']
        assert press_of[stamp] == d['press'] and onset == onset_of[d['press']]
        assert d['time_since_onset_s'] == pytest.approx((stamp - onset) / 1e9, abs=1e-9)
        assert d['rule'] == 'consecutive' and d['confidence'] >= 0.6
        assert d['class'] in OBJECTS and truth[stamp].frame_id in OBJECTS
        # the rule fired on the first frame since contact onset that makes two in a row with
        # the same most probable class at probability >= 0.6
        own = sorted(s for s in proba if press_of[s] == d['press'] and s >= onset)
        top = [(int(np.argmax(image_to_array(proba[s]))), float(image_to_array(proba[s]).max()))
               for s in own]
        fired = next(i for i in range(1, len(own)) if top[i][0] == top[i - 1][0]
                     and min(top[i][1], top[i - 1][1]) >= 0.6)
        assert own[fired] == stamp and d['frames'] == fired + 1
        assert d['class'] == order[top[fired][0]]
        assert d['confidence'] == pytest.approx(top[fired][1], abs=1e-6)
    assert clf.decisions == n_presses and not clf.counter.dropped


def test_bad_press_truth_is_dropped_and_counted(graph, model_file):
    clf = graph.add(ClassifierNode(context=graph.ctx, parameter_overrides=params(
        model_path=model_file)))
    node = graph.add(rclpy_node(graph, 'bad_truth'))
    pub = node.create_publisher(TimeReference, '/tactile/true_press', PUBLISHER_QOS)
    graph.spin_until(lambda: pub.get_subscription_count() >= 1, 10.0, 'the classifier to subscribe')
    bad = TimeReference()
    bad.source = 'not a press id'
    pub.publish(bad)
    graph.spin_until(lambda: clf.counter.dropped.get('bad_press_truth') == 1, 10.0,
                     'the bad press truth to be counted')
    good = TimeReference()
    good.header.stamp.sec, good.source = 5, '0'
    pub.publish(good)
    graph.spin_until(lambda: len(clf._press_truths) == 1, 10.0, 'the next press truth')


def rclpy_node(graph, name):
    from rclpy.node import Node
    return Node(name, context=graph.ctx)


def test_sequential_rule_decides_each_press_once_and_the_monitor_matches_its_true_class(
        graph, model_file):
    from tactile_classify.nodes.label_monitor import LabelMonitor
    perturbations = [31]
    n_presses = len(OBJECTS) * len(perturbations)
    frames = n_presses * len(press_schedule(PROFILE, RATE))
    probe = graph.probe({'/tactile/decision': String, '/tactile/true_label': Header,
                         '/tactile/true_press': TimeReference})
    monitor = graph.add(LabelMonitor(context=graph.ctx, decisions=True))
    start_compressor_and_classifier(graph, model_file, decision_rule='sequential',
                                    decision_threshold=0.99, decision_frames=3)
    simulator(graph, perturbations)
    graph.spin_until(lambda: len(monitor.decisions) >= n_presses and monitor.matched >= frames,
                     30.0, f'{n_presses} decisions at the monitor')
    graph.spin_for(0.3)
    decisions = [json.loads(m.data) for m in probe.got['/tactile/decision']]
    assert sorted(d['press'] for d in decisions) == list(range(n_presses)), decisions
    assert all(d['rule'] == 'sequential' and d['frames'] >= 3 and d['confidence'] >= 0.99
               for d in decisions)
    truth = by_stamp(probe.got['/tactile/true_label'], lambda m: m.stamp)
    press_class = {int(m.source): truth[stamp_to_ns(m.header.stamp)].frame_id
                   for m in probe.got['/tactile/true_press']}
    assert sorted(press_class.values()) == sorted(OBJECTS)
    assert [(d.press, d.truth, d.decided) for d in monitor.decisions] == \
        [(d['press'], press_class[d['press']], d['class']) for d in decisions]
    report = monitor.report()
    assert report.presses == n_presses and len(report.decisions) == n_presses
    assert report.press_accuracy == sum(d.correct for d in monitor.decisions) / n_presses


def test_monitor_drops_and_counts_a_decision_that_is_not_a_decision(graph):
    from rclpy.node import Node

    from tactile_classify.nodes.label_monitor import LabelMonitor
    monitor = graph.add(LabelMonitor(context=graph.ctx, decisions=True))
    node = graph.add(Node('bad_decision', context=graph.ctx))
    pub = node.create_publisher(String, '/tactile/decision', PUBLISHER_QOS)
    graph.spin_until(lambda: pub.get_subscription_count() >= 1, 10.0, 'the monitor to subscribe')
    for text in ('not json', '{"press": "x", "class": "cup"}', '[1]', '[' * 100000):
        pub.publish(String(data=text))
    pub.publish(String(data=json.dumps({'press': 0, 'class': 'cup', 'confidence': 0.95,
                                        'time_since_onset_s': 0.01})))
    graph.spin_until(lambda: len(monitor.decisions) == 1, 10.0, 'the good decision')
    assert monitor.counter.dropped['bad_decision'] == 4
    assert monitor.decisions[0].decided == 'cup' and monitor.decisions[0].truth is None


def test_calibrated_classifier_is_healthy_without_press_truths_in_poses_mode(graph, model_file):
    from helpers.graph import DiagnosticsProbe
    diag = DiagnosticsProbe(graph.probe({}, name='diag'))
    probe = graph.probe({'/tactile/label': Header, '/tactile/class_probabilities': Image})
    clf = start_compressor_and_classifier(graph, model_file, stale_timeout_s=0.3)
    graph.add(SimulatorNode(context=graph.ctx, parameter_overrides=params(
        objects=OBJECTS, poses_per_object=20, rate_hz=50.0, wait_for_subscribers=1)))
    # the probabilities of a frame may arrive after its label: wait for both
    graph.spin_until(lambda: min(len(probe.got['/tactile/label']),
                                 len(probe.got['/tactile/class_probabilities'])) >= 40, 20.0,
                     '40 labels and 40 probability vectors')
    graph.spin_until(lambda: (diag.latest('/classifier_node') is not None
                              and float(diag.values('/classifier_node').get(
                                  'silent_s./tactile/measurements', 'inf')) < 0.3), 10.0,
                     'a classifier status while frames flow')
    status = diag.latest('/classifier_node')
    assert status.level == DiagnosticStatus.OK and status.message == 'ok', status.message
    assert not any(kv.key.endswith('true_press') for kv in status.values)
    assert clf.decisions == 0
