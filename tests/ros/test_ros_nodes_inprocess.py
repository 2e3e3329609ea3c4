"""The node graph in one process: simulator -> compressor -> classifier (+ recovery), real nodes,
one SingleThreadedExecutor on a per-test context; waits are deadlines, never fixed sleeps."""


import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image
from std_msgs.msg import Header, String

from tactile_classify.core.dagsvm import DAGSVM
from tactile_classify.core.features import FeatureSpec, make_features
from tactile_classify.core.model_io import load_model, save_model
from tactile_classify.nodes.classifier_node import ClassifierNode
from tactile_common.ros.conversions import array_to_image, image_to_array, pose_yaw, stamp_to_ns
from tactile_common.ros.qos import PUBLISHER_QOS
from tactile_cs.core.sbhe import make_operator
from tactile_cs.core.spec import MeasurementSpec
from tactile_cs.nodes.compressor_node import CompressorNode
from tactile_cs.nodes.recovery_node import RecoveryNode
from tactile_sim.core.dataset import generate_dataset
from tactile_sim.core.objects import CLASS_NAMES
from tactile_sim.nodes.simulator_node import SimulatorNode

pytestmark = pytest.mark.ros

OBJECTS = ['banana', 'mustard_up', 'cracker_box', 'jello_box', 'racquetball', 'tuna_can']
PROBE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                       reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture(scope='module')
def model_file(tmp_path_factory):
    """A compressed (sbhe m=64 seed 0) DAGSVM trained on simulated frames; labels = global class
    ids."""
    ds = generate_dataset(OBJECTS, resolutions=(64,), perturbations=np.arange(0, 360, 24), seed=11,
                          progress=False)
    op = make_operator('sbhe', n=4096, m=64, block_size=32, seed=0)
    X = op.apply(ds.raw[64].reshape(len(ds), -1))
    y = np.array([CLASS_NAMES.index(ds.class_names[k]) for k in ds.labels])
    model = DAGSVM(C=0.05).fit(X, y)
    npz, _ = save_model(model, FeatureSpec.compressed(op.spec),
                        tmp_path_factory.mktemp('model') / 'sbhe64', class_names=CLASS_NAMES)
    return str(npz)


def probe_node(graph, topics):
    """A node recording every message on ``topics`` ({topic: type}) into lists."""
    return graph.probe(topics)


def params(**kw):
    return [Parameter(k, value=v) for k, v in kw.items()]


def test_pipeline_labels_every_frame_once_and_matches_offline_model(graph, model_file):
    frames = 60
    probe = probe_node(graph, {'/tactile/label': Header, '/tactile/true_label': Header,
                               '/tactile/image': Image, '/tactile/true_pose': PoseStamped})
    comp = graph.add(CompressorNode(context=graph.ctx))
    clf = graph.add(ClassifierNode(context=graph.ctx,
                                   parameter_overrides=params(model_path=model_file)))
    graph.spin_until(lambda: clf.spec_state == 'matched'
                     and comp._meas_pub.get_subscription_count() >= 1,
                     10.0, 'the classifier to accept the spec and subscribe')
    graph.add(SimulatorNode(context=graph.ctx, parameter_overrides=params(
        objects=OBJECTS, seed=5, max_frames=frames, rate_hz=100.0, wait_for_subscribers=2)))
    got = probe.got
    graph.spin_until(lambda: len(got['/tactile/label']) >= frames
                     and len(got['/tactile/true_label']) >= frames
                     and len(got['/tactile/image']) >= frames, 30.0, f'{frames} labels')
    graph.spin_for(0.3)

    labels = {stamp_to_ns(m.stamp): m.frame_id for m in got['/tactile/label']}
    truth = {stamp_to_ns(m.stamp): m.frame_id for m in got['/tactile/true_label']}
    images = {stamp_to_ns(m.header.stamp): image_to_array(m) for m in got['/tactile/image']}
    poses = {stamp_to_ns(m.header.stamp): m for m in got['/tactile/true_pose']}
    # exactly one label per frame, stamps one-to-one with the frames' acquisition stamps
    assert len(got['/tactile/label']) == len(labels) == frames
    assert len(got['/tactile/true_label']) == frames
    assert set(labels) == set(truth) == set(images) == set(poses)

    # the frames are the simulator's dataset observations (same seed): image, label and pose agree
    ref = generate_dataset(OBJECTS, resolutions=(64,), seed=5, progress=False)
    index = {(ref.class_names[lab], tuple(np.round(pose, 6))): k
             for k, (lab, pose) in enumerate(zip(ref.labels, ref.poses))}
    for ns, image in images.items():
        pose = poses[ns]
        key = (truth[ns], (round(pose.pose.position.x * 1000, 6),
                           round(pose.pose.position.y * 1000, 6),
                           round(np.degrees(pose_yaw(pose)), 6)))
        np.testing.assert_array_equal(image, ref.raw[64][index[key]])

    # every label equals the offline prediction of the same model on the same frames
    model, spec = load_model(model_file)
    op = spec.measurement.build()
    order = sorted(images)
    offline = model.predict(op.apply(np.stack([images[ns].reshape(-1) for ns in order])))
    offline_names = [model.class_names_[int(c)] for c in offline]
    assert [labels[ns] for ns in order] == offline_names
    online_acc = np.mean([labels[ns] == truth[ns] for ns in order])
    offline_acc = np.mean([name == truth[ns] for name, ns in zip(offline_names, order)])
    assert online_acc == offline_acc
    assert online_acc > 1.0 / len(OBJECTS)  # better than chance: the model is real


def test_bad_messages_are_dropped_counted_and_the_next_one_processed(graph, model_file):
    probe = probe_node(graph, {'/tactile/measurements': Image, '/tactile/label': Header,
                               '/diagnostics': DiagnosticArray})
    comp = graph.add(CompressorNode(context=graph.ctx))
    clf = graph.add(ClassifierNode(context=graph.ctx,
                                   parameter_overrides=params(model_path=model_file)))
    image_pub = probe.create_publisher(Image, '/tactile/image', PUBLISHER_QOS)
    meas_pub = probe.create_publisher(Image, '/tactile/measurements', PUBLISHER_QOS)
    graph.spin_until(lambda: clf.spec_state == 'matched' and image_pub.get_subscription_count() >= 1
                     and meas_pub.get_subscription_count() >= 1, 10.0, 'matching')

    def stamp(sec):
        return rclpy.time.Time(seconds=sec).to_msg()

    good = np.full((64, 64), 0.005, np.float32)
    wrong_encoding = array_to_image(good, stamp(1), 'tactile_skin')
    wrong_encoding.encoding = 'mono8'
    nan = good.copy()
    nan[3, 4] = np.nan
    for msg in (wrong_encoding, array_to_image(nan, stamp(2), 's'),
                array_to_image(good[:32, :32], stamp(3), 's'),
                array_to_image(good, stamp(4), 'tactile_skin')):
        image_pub.publish(msg)
    graph.spin_until(lambda: len(probe.got['/tactile/label']) >= 1, 10.0, 'the good frame\'s label')
    assert [stamp_to_ns(m.header.stamp)
            for m in probe.got['/tactile/measurements']] == [4 * 10 ** 9]
    assert dict(comp.counter.dropped) == {'encoding': 1, 'non_finite': 1, 'shape': 1}
    assert comp.counter.received == 4 and comp.counter.published == 1

    # classifier: measurements from another Phi and of the wrong width are dropped; next one
    # labelled
    y = np.ones((1, 64), np.float32)
    meas_pub.publish(array_to_image(y, stamp(5), 'sbhe-0000000000000000'))
    meas_pub.publish(array_to_image(y[:, :16], stamp(6), clf.fingerprint))
    meas_pub.publish(array_to_image(y, stamp(7), clf.fingerprint))
    graph.spin_until(lambda: len(probe.got['/tactile/label']) >= 2, 10.0,
                     'a label for the good measurement')
    assert stamp_to_ns(probe.got['/tactile/label'][-1].stamp) == 7 * 10 ** 9
    assert dict(clf.counter.dropped) == {'foreign_phi': 1, 'shape': 1}

    # /diagnostics (1 Hz) carries the per-reason counts of both nodes
    def status(name):
        for arr in reversed(probe.got['/diagnostics']):
            for s in arr.status:
                if s.name.startswith(name):
                    return {kv.key: kv.value for kv in s.values}
        return None

    graph.spin_until(lambda: (status('/compressor_node') or {}).get('dropped.shape') == '1'
                     and (status('/classifier_node') or {}).get('dropped.foreign_phi') == '1',
                     5.0, 'diagnostics with the drop counts')
    assert status('/compressor_node')['dropped'] == '3'
    assert status('/classifier_node')['published'] == '2'


def test_latched_spec_reaches_a_subscriber_created_later(graph):
    comp = graph.add(CompressorNode(context=graph.ctx, parameter_overrides=params(m=32, seed=7)))
    graph.spin_for(0.2)  # the compressor has published (in its constructor) before anyone listens
    late = probe_node(graph, {'/tactile/measurement_spec': String})
    graph.spin_until(lambda: late.got['/tactile/measurement_spec'], 10.0, 'the latched spec')
    spec = MeasurementSpec.from_json(late.got['/tactile/measurement_spec'][-1].data)
    assert spec.fingerprint == comp.fingerprint and spec.m == 32 and spec.seed == 7


def test_classifier_drops_measurements_from_another_phi_and_reaccepts(graph, model_file):
    probe = probe_node(graph, {'/tactile/label': Header})
    comp = graph.add(CompressorNode(context=graph.ctx))
    clf = graph.add(ClassifierNode(context=graph.ctx,
                                   parameter_overrides=params(model_path=model_file)))
    image_pub = probe.create_publisher(Image, '/tactile/image', PUBLISHER_QOS)
    graph.spin_until(lambda: clf.spec_state == 'matched'
                     and comp._meas_pub.get_subscription_count() >= 1
                     and image_pub.get_subscription_count() >= 1, 10.0, 'matching')
    frame = np.zeros((64, 64), np.float32)
    frame[20:40, 25:35] = 0.01

    def send(sec):
        image_pub.publish(array_to_image(frame, rclpy.time.Time(seconds=sec).to_msg(),
                                         'tactile_skin'))

    send(1)
    graph.spin_until(lambda: len(probe.got['/tactile/label']) == 1, 10.0, 'first label')
    # the compressor is reconfigured with another seed: a new Phi and a new latched spec
    assert comp.set_parameters(params(seed=1))[0].successful
    graph.spin_until(lambda: clf.spec_state == 'mismatch', 10.0,
                     'the classifier to see the foreign spec')
    send(2)
    graph.spin_until(lambda: clf.counter.dropped['foreign_phi'] == 1, 10.0,
                     'the foreign measurement drop')
    assert len(probe.got['/tactile/label']) == 1
    assert clf.startup_error is None  # a runtime change is reported, not fatal
    # back to the model's Phi: accepted again
    assert comp.set_parameters(params(seed=0))[0].successful
    graph.spin_until(lambda: clf.spec_state == 'matched', 10.0, 're-accepting the spec')
    send(3)
    graph.spin_until(lambda: len(probe.got['/tactile/label']) == 2, 10.0,
                     'label after re-accepting')
    assert stamp_to_ns(probe.got['/tactile/label'][-1].stamp) == 3 * 10 ** 9


def test_recovery_node_recovers_with_the_source_stamp(graph):
    probe = probe_node(graph, {'/tactile/recovered': Image})
    comp = graph.add(CompressorNode(context=graph.ctx, parameter_overrides=params(m=1024)))
    rec = graph.add(RecoveryNode(context=graph.ctx))
    image_pub = probe.create_publisher(Image, '/tactile/image', PUBLISHER_QOS)
    meas_pub = probe.create_publisher(Image, '/tactile/measurements', PUBLISHER_QOS)
    graph.spin_until(lambda: rec.fingerprint == comp.fingerprint
                     and image_pub.get_subscription_count() >= 1
                     and comp._meas_pub.get_subscription_count() >= 1, 10.0, 'matching')
    frame = np.zeros((64, 64), np.float32)
    frame[16:48, 16:48] = 0.01  # a flat box face: sparse in db2 wavelets
    image_pub.publish(array_to_image(frame, rclpy.time.Time(seconds=12).to_msg(), 'tactile_skin'))
    meas_pub.publish(array_to_image(np.ones((1, 1024), np.float32),
                                    rclpy.time.Time(seconds=13).to_msg(),
                                    'gaussian-ffffffffffffffff'))
    graph.spin_until(lambda: probe.got['/tactile/recovered']
                     and rec.counter.dropped['foreign_spec'] == 1,
                     20.0, 'a recovered image and the foreign drop')
    msg = probe.got['/tactile/recovered'][0]
    assert stamp_to_ns(msg.header.stamp) == 12 * 10 ** 9 and (msg.height, msg.width) == (64, 64)
    recovered = image_to_array(msg)
    # a real recovery (a wrong Phi or no recovery at all gives a relative error near 1 or above)
    assert np.linalg.norm(recovered - frame) < 0.5 * np.linalg.norm(frame)


def test_press_sequence_mode_presses_deeper_frame_by_frame(graph):
    probe = probe_node(graph, {'/tactile/image': Image, '/tactile/true_label': Header})
    graph.add(SimulatorNode(context=graph.ctx, parameter_overrides=params(
        objects=['racquetball'], mode='press_sequence', press_steps=5, noise_sigma=0.0,
        max_frames=5, rate_hz=200.0, wait_for_subscribers=1)))
    graph.spin_until(lambda: len(probe.got['/tactile/image']) >= 5, 10.0, '5 frames')
    totals = [float(image_to_array(m).sum()) for m in probe.got['/tactile/image']]
    assert all(b > a for a, b in zip(totals, totals[1:])) and totals[0] > 0, totals
    assert {m.frame_id for m in probe.got['/tactile/true_label']} == {'racquetball'}


def test_late_timer_catches_up_on_the_schedule_or_skips_a_long_backlog(graph):
    sim = graph.add(SimulatorNode(context=graph.ctx, parameter_overrides=params(
        objects=['cup'], poses_per_object=3, rate_hz=1000.0)))
    sim._timer.cancel()  # drive the callback by hand
    now = sim.get_clock().now().nanoseconds
    sim._t0_ns, sim._k = now - 20_000_000, 0  # the timer is 20 ms late: 21 frames are due
    sim._tick()
    assert 21 <= sim.counter.published <= 23 and not sim.counter.dropped
    stamps = [stamp_to_ns(m[0].header.stamp) for m in sim._messages]  # last stamps written
    assert min(stamps) >= now - 20_000_000
    published = sim.counter.published
    sim._t0_ns, sim._k = sim.get_clock().now().nanoseconds - 1_000_000_000, 0  # 1 s late: skip
    sim._tick()
    assert sim.counter.published == published + 1
    assert 990 <= sim.counter.dropped['overrun'] <= 1010


@pytest.mark.parametrize('kind, n_side, resolution', [('raw', 16, 16), ('block_average', 8, 64)])
def test_image_models_classify_the_image_stream_directly(graph, tmp_path, kind, n_side, resolution):
    objects = OBJECTS[:4]
    train = generate_dataset(objects, resolutions=(resolution,),
                             perturbations=np.arange(0, 360, 30), seed=3, progress=False)
    spec = FeatureSpec(kind=kind, n_side=n_side)
    y = np.array([CLASS_NAMES.index(train.class_names[k]) for k in train.labels])
    model = DAGSVM(C=1.0).fit(make_features(train, spec), y)
    npz, _ = save_model(model, spec, tmp_path / kind, class_names=CLASS_NAMES)
    probe = probe_node(graph, {'/tactile/label': Header, '/tactile/image': Image})
    clf = graph.add(ClassifierNode(context=graph.ctx,
                                   parameter_overrides=params(model_path=str(npz))))
    assert clf.spec_state == 'matched'  # no measurement spec needed
    frames = 20
    graph.add(SimulatorNode(context=graph.ctx, parameter_overrides=params(
        objects=objects, resolution=resolution, poses_per_object=5, seed=8, max_frames=frames,
        rate_hz=200.0, wait_for_subscribers=2)))
    graph.spin_until(lambda: len(probe.got['/tactile/label']) >= frames
                     and len(probe.got['/tactile/image']) >= frames,
                     20.0, f'{frames} labels')
    images = {stamp_to_ns(m.header.stamp): image_to_array(m) for m in probe.got['/tactile/image']}
    labels = {stamp_to_ns(m.stamp): m.frame_id for m in probe.got['/tactile/label']}
    assert set(labels) == set(images) and len(probe.got['/tactile/label']) == frames
    order = sorted(images)
    X = make_features(type('D', (),
                           {'raw': {resolution: np.stack([images[ns] for ns in order])}})(), spec)
    assert [labels[ns] for ns in order] == [CLASS_NAMES[int(c)] for c in model.predict(X)]
