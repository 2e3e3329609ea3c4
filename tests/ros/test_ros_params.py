"""Node parameters: --ros-args -p overrides, params files (incl. the shipped config/*.yaml),
startup rejection with a reason, runtime set_parameters rejection, descriptors."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from sensor_msgs.msg import Image
from std_msgs.msg import String

from tactile_classify.nodes.classifier_node import ClassifierNode
from tactile_common.ros.conversions import array_to_image
from tactile_common.ros.params import StartupError
from tactile_common.ros.qos import LATCHED_QOS, PUBLISHER_QOS
from tactile_cs.core.spec import MeasurementSpec
from tactile_cs.nodes.compressor_node import CompressorNode
from tactile_cs.nodes.recovery_node import RecoveryNode
from tactile_sim.nodes.simulator_node import SimulatorNode

pytestmark = pytest.mark.ros

SRC = Path(__file__).resolve().parents[2] / 'src'
BIN = Path(sys.executable).parent


@pytest.fixture
def ros(graph):
    """The shared in-process graph (tests/helpers/graph.py)."""
    return graph


def measurement_width(ros, comp):
    """Publish one 64x64 frame to ``comp`` and return the width of the measurement it sends."""
    probe = ros.add(Node(f'probe_{id(comp)}', context=ros.context))
    got = []
    probe.create_subscription(Image, '/tactile/measurements', got.append, QoSProfile(depth=10))
    pub = probe.create_publisher(Image, '/tactile/image', PUBLISHER_QOS)
    ros.spin_until(lambda: pub.get_subscription_count() >= 1
                   and probe.count_publishers('/tactile/measurements') >= 1, 10.0, 'matching')
    pub.publish(array_to_image(np.zeros((64, 64), np.float32), probe.get_clock().now().to_msg(),
                               'skin'))
    ros.spin_until(lambda: got, 10.0, 'a measurement')
    return got[0].width


def test_ros_args_override_sets_the_measurement_width(ros):
    comp = ros.add(CompressorNode(context=ros.context, cli_args=['--ros-args', '-p', 'm:=16']))
    assert comp.p['m'] == 16 and comp.get_parameter('m').value == 16
    assert measurement_width(ros, comp) == 16


def test_params_file_is_applied(ros, tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text('/**:\n  ros__parameters:\n    m: 8\n    seed: 3\n')
    comp = ros.add(CompressorNode(context=ros.context,
                                  cli_args=['--ros-args', '--params-file', str(f)]))
    assert (comp.p['m'], comp.p['seed']) == (8, 3)
    assert measurement_width(ros, comp) == 8


@pytest.mark.parametrize('node_cls, config', [
    (SimulatorNode, 'tactile_bringup/config/simulator.yaml'),
    (CompressorNode, 'tactile_bringup/config/compressor.yaml'),
    (RecoveryNode, 'tactile_bringup/config/recovery.yaml'),
])
def test_shipped_config_files_load(ros, node_cls, config):
    import yaml
    path = SRC / config
    expected = next(iter(yaml.safe_load(path.read_text()).values()))['ros__parameters']
    if node_cls is SimulatorNode:
        extra = ['-p', 'objects:=[banana,cup]', '-p', 'poses_per_object:=2']  # keep it fast
        expected.update(objects=['banana', 'cup'], poses_per_object=2)
    else:
        extra = []
    node = ros.add(node_cls(context=ros.context,
                            cli_args=['--ros-args', '--params-file', str(path), *extra]))
    assert {k: node.get_parameter(k).value for k in expected} == expected


def test_classifier_needs_a_model_path(ros, tmp_path):
    path = SRC / 'tactile_bringup/config/classifier.yaml'
    with pytest.raises(StartupError, match='model_path.*required'):
        ClassifierNode(context=ros.context, cli_args=['--ros-args', '--params-file', str(path)])
    with pytest.raises(StartupError, match='model_path.*required'):
        ClassifierNode(context=ros.context)
    with pytest.raises(StartupError, match=f'cannot load model_path.*{tmp_path}/x.json'):
        ClassifierNode(context=ros.context,
                       cli_args=['--ros-args', '-p', f'model_path:={tmp_path}/x.npz'])


@pytest.mark.parametrize('node_cls, args, reason', [
    (CompressorNode, ['m:=0'], 'm out of range'),
    (CompressorNode, ['m:=5000'], r'm must be in \[1, n=4096\]'),
    (CompressorNode, ['resolution:=3'], r'resolution 3 -> n = 9\)'),
    (CompressorNode, ['kind:=fourier'], "'fourier' not allowed"),
    (CompressorNode, ['block_size:=24'], 'block_size must be a power of two'),
    (CompressorNode, ['m:=abc'], 'invalid parameter m'),
    (SimulatorNode, ['rate_hz:=-1.0'], 'rate_hz out of range'),
    (SimulatorNode, ['rate_hz:=50'], "invalid parameter rate_hz.*DOUBLE"),
    (SimulatorNode, ['objects:=[banana,spoon]'], "objects: 'spoon' not allowed"),
    (SimulatorNode, ['mode:=random'], "mode: 'random' not allowed"),
    (SimulatorNode, ['frame_id:=/skin'], 'frame_id: must not start with /'),
    (RecoveryNode, ['frame_id:=/skin'], 'frame_id: must not start with /'),
    (RecoveryNode, ['max_iter:=0'], 'max_iter out of range'),
    (ClassifierNode, ['model_path:=m.npz', 'spec_timeout_s:=-2.0'], 'spec_timeout_s out of range'),
])
def test_bad_values_are_rejected_at_startup_with_a_reason(ros, node_cls, args, reason):
    cli = ['--ros-args']
    for a in args:
        cli += ['-p', a]
    with pytest.raises(StartupError, match=reason):
        node_cls(context=ros.context, cli_args=cli)


@pytest.mark.processes
@pytest.mark.parametrize('exe, arg, reason', [
    ('compressor_node', 'm:=0', 'm out of range'),
    ('simulator_node', 'rate_hz:=-1.0', 'rate_hz out of range'),
])
def test_executables_exit_nonzero_with_the_reason(tmp_path, exe, arg, reason):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_LOG_DIR=str(tmp_path))
    p = subprocess.run([str(BIN / exe), '--ros-args', '-p', arg], env=env, capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2 and reason in p.stderr, p.stderr


def test_runtime_set_parameters_is_validated(ros):
    comp = ros.add(CompressorNode(context=ros.context))
    probe = ros.add(Node('spec_probe', context=ros.context))
    specs = []
    probe.create_subscription(String, '/tactile/measurement_spec', specs.append, LATCHED_QOS)
    ros.spin_until(lambda: specs, 10.0, 'the first spec')

    for params, reason in ((dict(m=0), 'out of range'), (dict(m=5000), 'm must be in'),
                           (dict(kind='fourier'), 'not allowed'), (dict(resolution=3), 'n = 9'),
                           (dict(kind='gaussian'), 'block_size must equal n=4096')):
        results = comp.set_parameters_atomically([Parameter(k, value=v) for k, v in params.items()])
        assert not results.successful and reason in results.reason, (params, results.reason)
    assert comp.p['m'] == 64 and comp.get_parameter('m').value == 64  # nothing changed

    # a valid change is applied: new Phi, new latched spec, new width
    assert comp.set_parameters_atomically([Parameter('m', value=16),
                                           Parameter('seed', value=4)]).successful
    ros.spin_until(lambda: len(specs) >= 2, 10.0, 'the new spec')
    spec = MeasurementSpec.from_json(specs[-1].data)
    assert (spec.m, spec.seed, spec.fingerprint) == (16, 4, comp.fingerprint)
    assert measurement_width(ros, comp) == 16

    sim = ros.add(SimulatorNode(context=ros.context, cli_args=[
        '--ros-args', '-p', 'objects:=[banana]', '-p', 'poses_per_object:=1', '-p',
        'max_frames:=1']))
    bad = sim.set_parameters([Parameter('rate_hz', value=-1.0)])[0]
    assert not bad.successful and 'out of range' in bad.reason
    read_only = sim.set_parameters([Parameter('mode', value='press_sequence')])[0]
    assert not read_only.successful and 'read-only' in read_only.reason
    assert sim.set_parameters([Parameter('rate_hz', value=250.0)])[0].successful
    assert sim.p['rate_hz'] == 250.0
    assert abs(sim._timer.timer_period_ns - 4_000_000) < 10


def test_descriptors_document_ranges(ros):
    comp = ros.add(CompressorNode(context=ros.context))
    d = comp.describe_parameter('m')
    assert d.description and d.integer_range[0].from_value == 1
    sim = ros.add(SimulatorNode(context=ros.context, cli_args=[
        '--ros-args', '-p', 'objects:=[cup]', '-p', 'poses_per_object:=1']))
    d = sim.describe_parameter('rate_hz')
    assert d.floating_point_range[0].from_value > 0 and d.floating_point_range[0].to_value >= 1000.0
    assert sim.describe_parameter('mode').read_only
    assert 'press_sequence' in sim.describe_parameter('mode').description


@pytest.mark.processes
def test_the_parameter_tables_in_the_docs_are_the_nodes_declarations():
    """docs/ros_graph.md's tables are generated from every node's Param table; a parameter added
    or changed without `scripts/update_param_docs.py` fails here."""
    res = subprocess.run([sys.executable, str(SRC.parent / 'scripts/update_param_docs.py'),
                          '--check'], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
