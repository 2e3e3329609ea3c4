"""Reliability: every subscribed topic survives bad messages.

For each node and each subscribed topic a malformed message is published, then a good one. The
bad one must be dropped AND counted (the node's DropCounter and, once per node, the /diagnostics
KeyValues), no callback may raise (a raising callback kills ``rclpy.spin`` in the real process),
and the NEXT good message must be processed: its output arrives with the good message's stamp.

Nodes run in this process on one SingleThreadedExecutor with a per-test rclpy.Context; the probe
node publishes the inputs itself (the latched spec too), so no compressor is needed for the
classifier / recovery cases. All waits are deadlines.
"""

from __future__ import annotations

import array
import json

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image
from std_msgs.msg import Header, String

from tactile_classify.core.dagsvm import DAGSVM
from tactile_classify.core.features import FeatureSpec
from tactile_classify.core.model_io import save_model
from tactile_classify.nodes.classifier_node import ClassifierNode
from tactile_common.ros.conversions import array_to_image, image_to_array, stamp_to_ns
from tactile_common.ros.qos import LATCHED_QOS, PUBLISHER_QOS
from tactile_cs.core.sbhe import make_operator
from tactile_cs.nodes.compressor_node import CompressorNode
from tactile_cs.nodes.recovery_node import RecoveryNode
from tactile_sim.core.objects import CLASS_NAMES

pytestmark = pytest.mark.ros

PROBE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                       reliability=ReliabilityPolicy.RELIABLE)
M = 64
GOOD_SEC = 77
BAD_SEC = 11
RAW_SIDE = 8
REC_SIDE = 32  # recovery cases use a 32 x 32 skin (n = 1024) to keep FISTA fast


def stamp(sec: float):
    return rclpy.time.Time(seconds=sec).to_msg()


# --------------------------------------------------------------------------- models (no ROS)

def _train(dim: int, seed: int = 0) -> DAGSVM:
    rng = np.random.default_rng(seed)
    y = np.repeat([0, 1, 2], 30)
    X = rng.normal(0, 1e-3, (y.size, dim))
    X[:, 0] += 0.01 * y
    return DAGSVM(C=1.0).fit(X, y)


@pytest.fixture(scope='module')
def compressed_model(tmp_path_factory):
    op = make_operator('sbhe', n=4096, m=M, block_size=32, seed=0)
    npz, _ = save_model(_train(M), FeatureSpec.compressed(op.spec),
                        tmp_path_factory.mktemp('m') / 'sbhe', class_names=CLASS_NAMES)
    return str(npz), op.spec


@pytest.fixture(scope='module')
def raw_model(tmp_path_factory):
    npz, _ = save_model(_train(RAW_SIDE * RAW_SIDE), FeatureSpec('raw', RAW_SIDE),
                        tmp_path_factory.mktemp('m') / 'raw', class_names=CLASS_NAMES)
    return str(npz)


# --------------------------------------------------------------------------- graph fixture

def probe(graph, topics):
    node = graph.add(Node('rel_probe', context=graph.ctx))
    node.got = {}
    for topic, msg_type in topics.items():
        node.got[topic] = []
        node.create_subscription(msg_type, topic, node.got[topic].append, PROBE_QOS)
    return node


def params(**kw):
    return [Parameter(k, value=v) for k, v in kw.items()]


# --------------------------------------------------------------------------- bad messages

def image_msg(values, sec, frame_id='tactile_skin'):
    return array_to_image(np.asarray(values, np.float32), stamp(sec), frame_id)


def bad_images(shape, frame_id='tactile_skin'):
    """(case id, message, acceptable drop reasons) for an input that expects ``shape`` float32."""
    h, w = shape
    good = np.full(shape, 0.005, np.float32)
    cases = []

    def add(name, msg, reasons):
        cases.append((name, msg, reasons))

    m = image_msg(good, BAD_SEC, frame_id)
    m.encoding = 'mono8'
    add('encoding_mono8', m, {'encoding'})
    m = image_msg(good, BAD_SEC, frame_id)
    m.encoding = '64FC1'
    add('encoding_64FC1', m, {'encoding'})
    m = image_msg(good, BAD_SEC, frame_id)
    m.is_bigendian = 1   # big endian is valid: a big-endian NaN is dropped for its value
    m.data = array.array('B', np.full(shape, np.nan, '<f4').astype('>f4').tobytes())
    add('big_endian_nan', m, {'non_finite'})
    m = image_msg(good, BAD_SEC, frame_id)
    if h == 1:
        m.height, m.width = 2, w // 2
    else:
        m.height, m.width = h // 2, w * 2
    m.step = 4 * m.width
    add('wrong_height_width_same_bytes', m, {'shape', 'layout'})
    m = image_msg(good, BAD_SEC, frame_id)
    m.data = array.array('B', bytes(len(m.data) - 4))
    add('data_too_short', m, {'layout', 'shape'})
    m = image_msg(good, BAD_SEC, frame_id)
    m.data = array.array('B', bytes(len(m.data) + 7))
    add('data_too_long', m, {'layout', 'shape'})
    m = image_msg(good, BAD_SEC, frame_id)
    m.step = 4 * w + 4
    add('wrong_step', m, {'layout', 'shape'})
    for name, value in (('nan', np.nan), ('inf', np.inf), ('minus_inf', -np.inf)):
        a = good.copy()
        a.reshape(-1)[a.size // 2] = value
        add(name, image_msg(a, BAD_SEC, frame_id), {'non_finite'})
    m = Image()
    m.header.stamp = stamp(BAD_SEC)
    m.header.frame_id = frame_id
    add('empty_message', m, {'encoding', 'shape', 'layout'})
    m = image_msg(good, BAD_SEC, frame_id)
    m.height, m.width, m.step = 4096, 4096, 4 * 4096   # declares 64 MB, carries a few bytes
    add('declares_4096x4096', m, {'shape', 'layout'})
    add('wrong_shape_other_size', image_msg(np.full((h + 1, w + 1), 0.005), BAD_SEC, frame_id),
        {'shape'})
    return cases


IMAGE_CASES = bad_images((64, 64))
RAW_CASES = bad_images((RAW_SIDE, RAW_SIDE))
MEAS_CASES = bad_images((1, M), frame_id='FINGERPRINT')


def _fix_frame(msg, fingerprint):
    if msg.header.frame_id == 'FINGERPRINT':
        msg.header.frame_id = fingerprint
    return msg


def _assert_dropped(node, before_dropped, before_received, reasons, case):
    drops = {k: v - before_dropped.get(k, 0) for k, v in node.counter.dropped.items()}
    drops = {k: v for k, v in drops.items() if v}
    assert node.counter.received == before_received + 2, f'{case}: both messages should be received'
    assert sum(drops.values()) == 1, f'{case}: expected exactly one drop, got {drops}'
    assert set(drops) <= reasons, f'{case}: dropped as {drops}, expected one of {sorted(reasons)}'


# --------------------------------------------------------------------------- compressor

@pytest.fixture
def compressor_graph(graph):
    p = probe(graph, {'/tactile/measurements': Image})
    comp = graph.add(CompressorNode(context=graph.ctx, parameter_overrides=params(m=M)))
    pub = p.create_publisher(Image, '/tactile/image', PUBLISHER_QOS)
    graph.spin_until(lambda: pub.get_subscription_count() >= 1
                     and comp._meas_pub.get_subscription_count() >= 1, 10.0, 'matching')
    return p, comp, pub


@pytest.mark.parametrize('case,bad,reasons', IMAGE_CASES, ids=[c[0] for c in IMAGE_CASES])
def test_compressor_drops_bad_image_and_processes_the_next(graph, compressor_graph, case, bad,
                                                           reasons):
    p, comp, pub = compressor_graph
    good = np.zeros((64, 64), np.float32)
    good[10:20, 30:40] = 0.01
    pub.publish(bad)
    pub.publish(image_msg(good, GOOD_SEC))
    got = p.got['/tactile/measurements']
    graph.spin_until(lambda: got, 10.0, 'the good frame\'s measurements')
    graph.spin_until(lambda: comp.counter.received >= 2, 10.0, 'both messages at the compressor')
    assert [stamp_to_ns(m.header.stamp) for m in got] == [GOOD_SEC * 10 ** 9]
    y = image_to_array(got[0], (1, M)).reshape(-1)
    op = make_operator('sbhe', n=4096, m=M, block_size=32, seed=0)
    np.testing.assert_allclose(y, op.apply(good.reshape(-1)), rtol=1e-5, atol=1e-7)
    assert got[0].header.frame_id == op.spec.fingerprint
    _assert_dropped(comp, {}, 0, reasons, case)
    assert comp.counter.published == 1


def test_compressor_survives_a_real_4096x4096_image(graph, compressor_graph):
    """A genuinely huge (64 MB) image: dropped as 'shape' if DDS delivers it; never a crash, and the
    next good frame is processed."""
    p, comp, pub = compressor_graph
    pub.publish(image_msg(np.zeros((4096, 4096), np.float32), BAD_SEC))
    pub.publish(image_msg(np.zeros((64, 64), np.float32), GOOD_SEC))
    got = p.got['/tactile/measurements']
    graph.spin_until(lambda: got, 20.0, 'the good frame\'s measurements')
    assert [stamp_to_ns(m.header.stamp) for m in got] == [GOOD_SEC * 10 ** 9]
    # best-effort transport may lose the 64 MB sample; if it arrived it must have been dropped
    assert comp.counter.received - 1 == comp.counter.dropped.get('shape', 0)
    assert comp.counter.total_dropped == comp.counter.dropped.get('shape', 0)


@pytest.mark.parametrize('force', [-5.0, 1e6], ids=['minus_5N', 'plus_1e6N'])
def test_compressor_flags_physically_impossible_forces(graph, compressor_graph, force):
    p, comp, pub = compressor_graph
    a = np.zeros((64, 64), np.float32)
    a[5, 5] = force
    pub.publish(image_msg(a, BAD_SEC))
    pub.publish(image_msg(np.zeros((64, 64), np.float32), GOOD_SEC))
    graph.spin_until(lambda: comp.counter.received >= 2, 10.0, 'both messages')
    snapshot = comp.counter.snapshot()
    flagged = comp.counter.total_dropped == 1 or any(
        'range' in k or 'clip' in k for k in snapshot)
    assert flagged, f'a {force} N taxel was accepted without any count: {snapshot}'


# --------------------------------------------------------------------------- classifier

def spec_publisher(p, spec):
    pub = p.create_publisher(String, '/tactile/measurement_spec', LATCHED_QOS)
    pub.publish(String(data=spec.to_json()))
    return pub


@pytest.fixture
def classifier_graph(graph, compressed_model):
    path, spec = compressed_model
    p = probe(graph, {'/tactile/label': Header, '/diagnostics': DiagnosticArray})
    spec_pub = spec_publisher(p, spec)
    clf = graph.add(ClassifierNode(context=graph.ctx, parameter_overrides=params(model_path=path)))
    graph.spin_until(lambda: clf.spec_state == 'matched', 10.0, 'the classifier to accept the spec')
    pub = p.create_publisher(Image, '/tactile/measurements', PUBLISHER_QOS)
    graph.spin_until(lambda: pub.get_subscription_count() >= 1
                     and clf._label_pub.get_subscription_count() >= 1, 10.0, 'matching')
    return p, clf, pub, spec_pub, spec


def _good_measurement(fingerprint):
    y = np.zeros((1, M), np.float32)
    y[0, 0] = 0.02  # class 2 of the training data (feature 0 = 0.01 * class)
    return image_msg(y, GOOD_SEC, fingerprint)


def _foreign_fingerprint():
    return make_operator('sbhe', n=4096, m=M, block_size=32, seed=1).spec.fingerprint


MEAS_EXTRA = [
    ('foreign_sbhe_fingerprint', 'FOREIGN', {'foreign_phi'}),
    ('empty_frame_id', '', {'foreign_phi'}),
    ('wrong_length_1x16', 'SHORT', {'shape'}),
    ('transposed_mx1', 'TRANSPOSED', {'shape'}),
]


def _extra_measurement(kind, fingerprint):
    y = np.zeros((1, M), np.float32)
    if kind == 'FOREIGN':
        return image_msg(y, BAD_SEC, _foreign_fingerprint())
    if kind == '':
        return image_msg(y, BAD_SEC, '')
    if kind == 'SHORT':
        return image_msg(y[:, :16], BAD_SEC, fingerprint)
    return image_msg(y.T, BAD_SEC, fingerprint)


ALL_MEAS = [(c[0], c[1], c[2]) for c in MEAS_CASES] + MEAS_EXTRA


@pytest.mark.parametrize('case,bad,reasons', ALL_MEAS, ids=[c[0] for c in ALL_MEAS])
def test_classifier_drops_bad_measurement_and_labels_the_next(graph, classifier_graph, case, bad,
                                                              reasons):
    p, clf, pub, _, spec = classifier_graph
    msg = _fix_frame(bad, spec.fingerprint) if isinstance(bad, Image) else _extra_measurement(bad,
                                                                                              spec.fingerprint)
    pub.publish(msg)
    pub.publish(_good_measurement(spec.fingerprint))
    labels = p.got['/tactile/label']
    graph.spin_until(lambda: labels and clf.counter.received >= 2, 10.0,
                     'the good measurement\'s label')
    assert [(stamp_to_ns(m.stamp), m.frame_id) for m in labels] == [(GOOD_SEC * 10 ** 9,
                                                                     CLASS_NAMES[2])]
    _assert_dropped(clf, {}, 0, reasons, case)


GARBAGE_SPECS = [
    ('not_json', 'not json at all'),
    ('empty_string', ''),
    ('json_list', '[1, 2, 3]'),
    ('empty_object', '{}'),
    ('truncated', None),
    ('bad_checksum', 'CHECKSUM'),
    ('n_10_12', 'N_HUGE'),
    ('version_2', 'VERSION'),
    ('huge_json_string', 'x' * 1_000_000),
]


def _garbage(kind, spec):
    obj = json.loads(spec.to_json())
    if kind is None:
        return spec.to_json()[:40]
    if kind == 'CHECKSUM':
        obj['checksum'] = 'f' * 64
    elif kind == 'N_HUGE':
        obj['n'] = 10 ** 12
    elif kind == 'VERSION':
        obj['version'] = 2
    else:
        return kind
    return json.dumps(obj)


@pytest.mark.parametrize('case,text', GARBAGE_SPECS, ids=[c[0] for c in GARBAGE_SPECS])
def test_classifier_ignores_garbage_spec_and_keeps_classifying(graph, classifier_graph, case, text):
    p, clf, pub, spec_pub, spec = classifier_graph
    spec_pub.publish(String(data=_garbage(text, spec)))
    graph.spin_until(lambda: clf.counter.dropped.get('bad_spec', 0) == 1, 10.0, 'the bad spec drop')
    assert clf.spec_state == 'matched'
    pub.publish(_good_measurement(spec.fingerprint))
    labels = p.got['/tactile/label']
    graph.spin_until(lambda: labels, 10.0, 'a label after the garbage spec')
    assert stamp_to_ns(labels[0].stamp) == GOOD_SEC * 10 ** 9


def test_classifier_survives_deeply_nested_spec_json(graph, classifier_graph):
    p, clf, pub, spec_pub, spec = classifier_graph
    spec_pub.publish(String(data='[' * 100_000))
    graph.spin_until(lambda: clf.counter.dropped.get('bad_spec', 0) == 1, 10.0, 'the bad spec drop')
    pub.publish(_good_measurement(spec.fingerprint))
    graph.spin_until(lambda: p.got['/tactile/label'], 10.0, 'a label after the nested spec')


def test_classifier_diagnostics_report_the_drops(graph, classifier_graph):
    p, clf, pub, spec_pub, spec = classifier_graph
    pub.publish(_extra_measurement('FOREIGN', spec.fingerprint))
    nan = np.zeros((1, M), np.float32)
    nan[0, 3] = np.nan
    pub.publish(image_msg(nan, BAD_SEC + 1, spec.fingerprint))
    spec_pub.publish(String(data='garbage'))
    pub.publish(_good_measurement(spec.fingerprint))
    graph.spin_until(lambda: p.got['/tactile/label'], 10.0, 'the good label')

    def status():
        for arr in reversed(p.got['/diagnostics']):
            for s in arr.status:
                if s.name.startswith('/classifier_node'):
                    return {kv.key: kv.value for kv in s.values}
        return {}

    graph.spin_until(lambda: status().get('dropped') == '3', 10.0, 'diagnostics with 3 drops')
    st = status()
    assert st['dropped.foreign_phi'] == '1' and st['dropped.non_finite'] == '1'
    assert st['dropped.bad_spec'] == '1' and st['published'] == '1'


@pytest.fixture
def raw_classifier_graph(graph, raw_model):
    p = probe(graph, {'/tactile/label': Header})
    clf = graph.add(ClassifierNode(context=graph.ctx,
                                   parameter_overrides=params(model_path=raw_model)))
    pub = p.create_publisher(Image, '/tactile/image', PUBLISHER_QOS)
    graph.spin_until(lambda: pub.get_subscription_count() >= 1
                     and clf._label_pub.get_subscription_count() >= 1, 10.0, 'matching')
    return p, clf, pub


@pytest.mark.parametrize('case,bad,reasons', RAW_CASES, ids=[c[0] for c in RAW_CASES])
def test_raw_classifier_drops_bad_image_and_labels_the_next(graph, raw_classifier_graph, case, bad,
                                                            reasons):
    p, clf, pub = raw_classifier_graph
    pub.publish(bad)
    good = np.zeros((RAW_SIDE, RAW_SIDE), np.float32)
    good[0, 0] = 0.01  # class 1
    pub.publish(image_msg(good, GOOD_SEC))
    labels = p.got['/tactile/label']
    graph.spin_until(lambda: labels and clf.counter.received >= 2, 10.0, 'the good image\'s label')
    assert [(stamp_to_ns(m.stamp), m.frame_id) for m in labels] == [(GOOD_SEC * 10 ** 9,
                                                                     CLASS_NAMES[1])]
    _assert_dropped(clf, {}, 0, reasons, case)


# --------------------------------------------------------------------------- recovery

REC_M = 256


@pytest.fixture
def recovery_graph(graph):
    op = make_operator('sbhe', n=REC_SIDE ** 2, m=REC_M, block_size=32, seed=3)
    p = probe(graph, {'/tactile/recovered': Image})
    spec_pub = spec_publisher(p, op.spec)
    rec = graph.add(RecoveryNode(context=graph.ctx, parameter_overrides=params(max_iter=50)))
    graph.spin_until(lambda: rec.fingerprint == op.spec.fingerprint, 10.0,
                     'the recovery node to take the spec')
    pub = p.create_publisher(Image, '/tactile/measurements', PUBLISHER_QOS)
    graph.spin_until(lambda: pub.get_subscription_count() >= 1
                     and rec._pub.get_subscription_count() >= 1, 10.0, 'matching')
    return p, rec, pub, spec_pub, op


REC_CASES = [(c[0], c[1], c[2]) for c in bad_images((1, REC_M), frame_id='FINGERPRINT')] + [
    ('foreign_sbhe_fingerprint', 'FOREIGN', {'foreign_spec'}),
    ('wrong_length_1x16', 'SHORT', {'shape'}),
]


@pytest.mark.parametrize('case,bad,reasons', REC_CASES, ids=[c[0] for c in REC_CASES])
def test_recovery_drops_bad_measurement_and_recovers_the_next(graph, recovery_graph, case, bad,
                                                              reasons):
    p, rec, pub, _, op = recovery_graph
    if isinstance(bad, Image):
        msg = _fix_frame(bad, op.spec.fingerprint)
    elif bad == 'FOREIGN':
        msg = image_msg(np.zeros((1, REC_M)), BAD_SEC, _foreign_fingerprint())
    else:
        msg = image_msg(np.zeros((1, 16)), BAD_SEC, op.spec.fingerprint)
    frame = np.zeros((REC_SIDE, REC_SIDE), np.float32)
    frame[8:24, 8:24] = 0.01
    pub.publish(msg)
    pub.publish(image_msg(op.apply(frame.reshape(-1)).reshape(1, -1), GOOD_SEC,
                          op.spec.fingerprint))
    out = p.got['/tactile/recovered']
    graph.spin_until(lambda: out and rec.counter.received >= 2, 20.0, 'the recovered good frame')
    assert [stamp_to_ns(m.header.stamp) for m in out] == [GOOD_SEC * 10 ** 9]
    assert (out[0].height, out[0].width) == (REC_SIDE, REC_SIDE)
    _assert_dropped(rec, {}, 0, reasons, case)


REC_SPECS = GARBAGE_SPECS + [('non_square_n', 'NONSQUARE'), ('too_small_for_wavelets', 'TINY')]


def _rec_garbage(kind, spec):
    if kind == 'NONSQUARE':
        return make_operator('sbhe', n=2048, m=64, block_size=32, seed=0).spec.to_json()
    if kind == 'TINY':
        return make_operator('sbhe', n=16, m=4, block_size=4, seed=0).spec.to_json()
    return _garbage(kind, spec)


@pytest.mark.parametrize('case,text', REC_SPECS, ids=[c[0] for c in REC_SPECS])
def test_recovery_ignores_garbage_spec_and_keeps_recovering(graph, recovery_graph, case, text):
    p, rec, pub, spec_pub, op = recovery_graph
    spec_pub.publish(String(data=_rec_garbage(text, op.spec)))
    graph.spin_until(lambda: rec.counter.dropped.get('bad_spec', 0) == 1, 10.0, 'the bad spec drop')
    assert rec.fingerprint == op.spec.fingerprint
    pub.publish(image_msg(np.zeros((1, REC_M)), GOOD_SEC, op.spec.fingerprint))
    out = p.got['/tactile/recovered']
    graph.spin_until(lambda: out, 20.0, 'a recovered frame after the garbage spec')
    assert stamp_to_ns(out[0].header.stamp) == GOOD_SEC * 10 ** 9


def test_recovery_survives_deeply_nested_spec_json(graph, recovery_graph):
    p, rec, pub, spec_pub, op = recovery_graph
    spec_pub.publish(String(data='{"a":' * 50_000))
    graph.spin_until(lambda: rec.counter.dropped.get('bad_spec', 0) == 1, 10.0, 'the bad spec drop')


# --------------------------------------------------------------------------- no half-built node

@pytest.mark.parametrize('damage', ['truncated_npz', 'missing_json', 'flipped_json'])
def test_classifier_refuses_to_start_on_a_damaged_model(graph, compressed_model, tmp_path, damage):
    import shutil

    from tactile_common.ros.params import StartupError
    src = __import__('pathlib').Path(compressed_model[0])
    for suffix in ('.npz', '.json'):
        shutil.copy(src.with_suffix(suffix), tmp_path / ('m' + suffix))
    npz, js = tmp_path / 'm.npz', tmp_path / 'm.json'
    if damage == 'truncated_npz':
        npz.write_bytes(npz.read_bytes()[:100])
    elif damage == 'missing_json':
        js.unlink()
    else:
        js.write_bytes(js.read_bytes().replace(b'"format_version": 1', b'"format_version": 7'))
    with pytest.raises(StartupError) as info:
        ClassifierNode(context=graph.ctx, parameter_overrides=params(model_path=str(npz)))
    assert 'm.npz' in str(info.value) or 'm.json' in str(info.value)
    assert info.value.exit_code == 2
