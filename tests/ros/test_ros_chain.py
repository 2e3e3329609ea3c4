"""The measurement chain on the node graph: compressor_node's chain_* parameters, the spec naming
the chain, saturated measurements on /diagnostics, and a classifier refusing a model trained
through another chain. Real nodes in one process; every wait is a deadline."""

import json

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image
from std_msgs.msg import Header, String

from tactile_classify.nodes.classifier_node import EXIT_SPEC, ClassifierNode
from tactile_common.ros.conversions import array_to_image, image_to_array
from tactile_common.ros.qos import PUBLISHER_QOS
from tactile_cs.core.chain import ChainSpec, MeasurementChain
from tactile_cs.core.sbhe import make_operator
from tactile_cs.core.spec import MeasurementSpec
from tactile_cs.nodes.compressor_node import CompressorNode, chain_from_params, config_problem

from helpers.models import tiny_model

pytestmark = pytest.mark.ros

MEAS, SPEC, IMAGE, LABEL = ('/tactile/measurements', '/tactile/measurement_spec', '/tactile/image',
                            '/tactile/label')
CHAIN = dict(chain_bits=8, chain_full_scale=0.04, chain_sigma_y=0.002, chain_seed=5)
CHAIN_SPEC = ChainSpec(bits=8, full_scale=0.04, sigma_y=0.002, seed=5)


def params(**kw):
    return [Parameter(k, value=v) for k, v in kw.items()]


def presses(k=5, seed=1):
    """``k`` 64 x 64 frames with one loaded patch each (float32 N)."""
    rng = np.random.default_rng(seed)
    out = np.zeros((k, 64, 64), np.float32)
    for i in range(k):
        r, c = rng.integers(0, 32, 2)
        out[i, r:r + 32, c:c + 32] = rng.uniform(0.005, 0.02)
    return out


def status_of(probe, name):
    for arr in reversed(probe.got['/diagnostics']):
        for s in arr.status:
            if s.name.startswith(name):
                return s.level, {kv.key: kv.value for kv in s.values}
    return None, {}


@pytest.mark.pure
def test_chain_parameters_map_zero_to_none_and_bad_combinations_are_refused():
    base = {'resolution': 64, 'kind': 'sbhe', 'm': 64, 'block_size': 32, 'seed': 0,
            'min_force': -0.02, 'max_force': 0.2, 'chain_bits': 0, 'chain_full_scale': 0.0,
            'chain_sigma_x': 0.0, 'chain_sigma_y': 0.0, 'chain_gain_sigma': 0.0, 'chain_seed': 0,
            'chain_channels': 1, 'chain_rate_hz': 0.0}
    assert chain_from_params(base) == ChainSpec() and config_problem(base) is None
    assert chain_from_params(dict(base, **CHAIN)) == CHAIN_SPEC
    assert chain_from_params(dict(base, chain_channels=4, chain_rate_hz=1e6)).rate_hz == 1e6
    reason = config_problem(dict(base, chain_bits=8))
    assert reason.startswith('invalid measurement chain') and 'full_scale' in reason


def test_the_default_chain_publishes_phi_x_and_the_spec_without_a_chain(graph):
    probe = graph.probe({MEAS: Image, SPEC: String})
    comp = graph.add(CompressorNode(context=graph.ctx))
    pub = probe.create_publisher(Image, IMAGE, PUBLISHER_QOS)
    graph.spin_until(lambda: probe.got[SPEC] and pub.get_subscription_count() >= 1, 10.0, 'spec')
    op = make_operator('sbhe', n=4096, m=64, block_size=32, seed=0)
    assert probe.got[SPEC][-1].data == op.spec.to_json()
    assert 'chain' not in json.loads(probe.got[SPEC][-1].data)
    x = presses(1)[0]
    pub.publish(array_to_image(x, rclpy.time.Time(seconds=1).to_msg(), 'tactile_skin'))
    graph.spin_until(lambda: probe.got[MEAS], 10.0, 'the measurements')
    want = op.apply(x.reshape(-1)).astype(np.float32)
    assert image_to_array(probe.got[MEAS][0])[0].tobytes() == want.tobytes()
    assert comp.saturated == 0


def test_a_chain_measures_each_frame_as_the_core_does_and_counts_saturation(graph):
    probe = graph.probe({MEAS: Image, SPEC: String, '/diagnostics': DiagnosticArray})
    comp = graph.add(CompressorNode(context=graph.ctx, parameter_overrides=params(**CHAIN)))
    pub = probe.create_publisher(Image, IMAGE, PUBLISHER_QOS)
    graph.spin_until(lambda: probe.got[SPEC] and pub.get_subscription_count() >= 1, 10.0, 'spec')
    spec = MeasurementSpec.from_json(probe.got[SPEC][-1].data)
    op = make_operator('sbhe', n=4096, m=64, block_size=32, seed=0)
    assert spec.chain == CHAIN_SPEC and spec.checksum == op.spec.checksum
    assert spec.fingerprint == op.spec.fingerprint == comp.fingerprint   # Phi's, not the chain's
    xs = presses(5)
    for k, x in enumerate(xs):
        pub.publish(array_to_image(x, rclpy.time.Time(seconds=k + 1).to_msg(), 'tactile_skin'))
    graph.spin_until(lambda: len(probe.got[MEAS]) == 5, 10.0, 'five measurement vectors')
    # frame k takes the chain's noise draw k
    want = MeasurementChain(CHAIN_SPEC, op).measure(xs.reshape(5, -1), first_frame=0)
    for msg, y in zip(probe.got[MEAS], want.y, strict=True):
        assert image_to_array(msg)[0].tobytes() == y.astype(np.float32).tobytes()
    clipped = int(want.clipped.sum())
    assert clipped > 0 and comp.saturated == clipped   # 32 x 32 patches exceed 0.04 N on some rows
    assert comp.saturated_frames == int(want.clipped.any(axis=1).sum())
    graph.spin_until(
        lambda: status_of(probe, '/compressor_node')[1].get('saturated') == str(clipped),
        10.0, 'saturated on /diagnostics')
    values = status_of(probe, '/compressor_node')[1]
    assert values['chain'] == CHAIN_SPEC.describe()
    # a chain change at runtime re-publishes the spec naming it; an impossible one is refused
    ideal = params(chain_bits=0, chain_full_scale=0.0, chain_sigma_y=0.0)
    assert all(r.successful for r in comp.set_parameters(ideal))
    graph.spin_until(lambda: MeasurementSpec.from_json(probe.got[SPEC][-1].data).chain is None,
                     10.0, 'the ideal spec again')
    assert probe.got[SPEC][-1].data == op.spec.to_json()
    bad = comp.set_parameters(params(chain_bits=12))[0]
    assert not bad.successful and 'full_scale' in bad.reason


def test_a_classifier_refuses_to_start_on_a_spec_of_another_chain_naming_both(graph, tmp_path):
    model = tiny_model(tmp_path / 'ideal')
    graph.add(CompressorNode(context=graph.ctx, parameter_overrides=params(**CHAIN)))
    clf = graph.add(ClassifierNode(context=graph.ctx, parameter_overrides=params(model_path=model)))
    graph.spin_until(lambda: clf.startup_error is not None, 10.0, 'the classifier to refuse')
    text = str(clf.startup_error)
    assert clf.startup_error.exit_code == EXIT_SPEC and clf.spec_state == 'chain_mismatch'
    assert "'ideal'" in text and repr(CHAIN_SPEC.describe()) in text
    assert ChainSpec().fingerprint in text and CHAIN_SPEC.fingerprint in text
    assert 'bits none vs 8' in text


def test_a_model_trained_through_a_chain_classifies_it_and_drops_another_chain_counted(graph,
                                                                                       tmp_path):
    model = tiny_model(tmp_path / 'chained', chain=CHAIN_SPEC)
    probe = graph.probe({LABEL: Header, '/diagnostics': DiagnosticArray})
    comp = graph.add(CompressorNode(context=graph.ctx, parameter_overrides=params(**CHAIN)))
    clf = graph.add(ClassifierNode(context=graph.ctx, parameter_overrides=params(model_path=model)))
    pub = probe.create_publisher(Image, IMAGE, PUBLISHER_QOS)
    graph.spin_until(lambda: clf.spec_state == 'matched' and pub.get_subscription_count() >= 1
                     and comp._meas_pub.get_subscription_count() >= 1, 10.0, 'matching')
    x = presses(1)[0]

    def send(sec):
        pub.publish(array_to_image(x, rclpy.time.Time(seconds=sec).to_msg(), 'tactile_skin'))

    send(1)
    graph.spin_until(lambda: len(probe.got[LABEL]) == 1, 10.0, 'a label through the chain')
    # the noise seed alone does not change what the measurements are: still the model's chain
    assert comp.set_parameters(params(chain_seed=6))[0].successful
    graph.spin_for(0.3)
    assert clf.spec_state == 'matched'
    # 12 bits is another chain: the classifier reports it and drops every measurement
    assert comp.set_parameters(params(chain_bits=12))[0].successful
    graph.spin_until(lambda: clf.spec_state == 'chain_mismatch', 10.0, 'the foreign chain')
    send(2)
    graph.spin_until(lambda: clf.counter.dropped['foreign_chain'] == 1, 10.0, 'the drop')
    assert len(probe.got[LABEL]) == 1 and clf.startup_error is None

    def reported():
        level, values = status_of(probe, '/classifier_node')
        return level == DiagnosticStatus.ERROR and values.get('dropped.foreign_chain') == '1'
    graph.spin_until(reported, 10.0, 'ERROR and the foreign_chain count on /diagnostics')
    assert comp.set_parameters(params(chain_bits=8))[0].successful
    graph.spin_until(lambda: clf.spec_state == 'matched', 10.0, 're-accepting the chain')
    send(3)
    graph.spin_until(lambda: len(probe.got[LABEL]) == 2, 10.0, 'a label after re-accepting')
