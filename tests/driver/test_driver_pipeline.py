"""The fake skin through the whole graph: driver -> compressor -> classifier (image mode) and
driver -> classifier (measurements mode, the skin compresses); the classifier is unchanged."""

import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image
from std_msgs.msg import Header

from tactile_bringup.fake_device import FakeDevice, simulate
from tactile_classify.core.dagsvm import DAGSVM
from tactile_classify.core.features import FeatureSpec
from tactile_classify.core.model_io import save_model
from tactile_classify.nodes.classifier_node import ClassifierNode
from tactile_common.ros.conversions import stamp_to_ns
from tactile_cs.core.sbhe import make_operator
from tactile_cs.nodes.compressor_node import CompressorNode
from tactile_driver.nodes.serial_driver_node import SerialDriverNode
from tactile_sim.core.dataset import generate_dataset

pytestmark = pytest.mark.ros

OBJECTS = ['banana', 'cracker_box', 'racquetball', 'tuna_can']


@pytest.fixture(scope='module')
def model_file(tmp_path_factory):
    ds = generate_dataset(OBJECTS, resolutions=(64,), perturbations=np.arange(0, 360, 12), seed=21,
                          progress=False)
    op = make_operator('sbhe', n=4096, m=64, block_size=32, seed=0)
    model = DAGSVM(C=0.05).fit(op.apply(ds.raw[64].reshape(len(ds), -1)), ds.labels)
    npz, _ = save_model(model, FeatureSpec.compressed(op.spec),
                        tmp_path_factory.mktemp('m') / 'm64', class_names=ds.class_names)
    return str(npz), op.spec


@pytest.fixture(scope='module')
def touches():
    return simulate(OBJECTS, 64, poses_per_object=5, seed=3)


@pytest.mark.parametrize('mode', ['image', 'measurements'])
def test_fake_skin_is_classified_through_the_graph(graph, pty_skins, model_file, touches, mode):
    path, spec = model_file
    device = FakeDevice(touches, measurement_spec=spec if mode == 'measurements' else None)
    skin = pty_skins(device)
    probe = graph.probe({'/tactile/label': Header, '/tactile/image': Image})
    drv = graph.add(SerialDriverNode(context=graph.ctx, parameter_overrides=[
        Parameter('port', value=skin.path)]))
    if mode == 'image':
        comp = graph.add(CompressorNode(context=graph.ctx))
    clf = graph.add(ClassifierNode(context=graph.ctx, parameter_overrides=[
        Parameter('model_path', value=path)]))
    graph.spin_until(lambda: drv.state == 'connected', 10.0, 'the driver to connect')
    if mode == 'measurements':
        skin.write(device.spec_frame().wire)   # what a skin sends when the port opens
    graph.spin_until(lambda: clf.spec_state == 'matched', 15.0, 'the classifier to accept the spec')
    meas_pub = comp._meas_pub if mode == 'image' else drv._meas_pub
    graph.spin_until(lambda: meas_pub.get_subscription_count() >= 1
                     and clf._label_pub.get_subscription_count() >= 1
                     and drv._image_pub.get_subscription_count() >= (2 if mode == 'image' else 1),
                     10.0, 'every subscription to match')
    n = len(touches.images)
    skin.send(n, rate_hz=100.0)
    labels = probe.got['/tactile/label']
    graph.spin_until(lambda: len(labels) >= n, 30.0, f'{n} labels')
    skin.join()
    graph.spin_for(0.2)
    assert len(labels) == n
    sent_labels = [s.label for s in skin.sent if s.payload_type != 3]
    predicted = [m.frame_id for m in labels]
    accuracy = np.mean([a == b for a, b in zip(predicted, sent_labels)])
    assert accuracy >= 0.9, list(zip(predicted, sent_labels))
    stamps = [stamp_to_ns(m.stamp) for m in labels]
    assert len(set(stamps)) == n and stamps == sorted(stamps)   # the driver's stamps, end to end
    if mode == 'image':
        assert stamps == [stamp_to_ns(m.header.stamp) for m in probe.got['/tactile/image']]
    else:
        assert probe.got['/tactile/image'] == []
    assert clf.counter.total_dropped == 0 and drv.counter.total_dropped == 0
