"""Names, params files and start order, as on a robot.

Relative topic names follow ``-r __ns:=/left``, ``-r tactile/image:=...`` and ``-r __node:=...``;
logs, /diagnostics status names and key/values show the resolved names; the skin frame follows the
namespace; the packaged params files apply under any namespace and list every parameter; the
classifier may start long before the compressor. Nodes run in this process (helpers.graph), logs
are read from /rosout.
"""

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Log
from sensor_msgs.msg import Image
from std_msgs.msg import Header

from tactile_classify.nodes import classifier_node
from tactile_classify.nodes.classifier_node import ClassifierNode
from tactile_common.ros import topics
from tactile_common.ros.conversions import array_to_image, stamp_to_ns
from tactile_common.ros.qos import PUBLISHER_QOS
from tactile_cs.nodes import compressor_node, recovery_node
from tactile_cs.nodes.compressor_node import CompressorNode
from tactile_cs.nodes.recovery_node import RecoveryNode
from tactile_driver.nodes import serial_driver_node
from tactile_sim.nodes import simulator_node
from tactile_sim.nodes.simulator_node import SimulatorNode

from helpers.models import trained_model

pytestmark = pytest.mark.ros

SRC = Path(__file__).resolve().parents[2] / 'src'
OBJECTS = ['banana', 'drill', 'tuna_can']
FAST_SIM = ['-p', 'objects:=[banana,drill,tuna_can]', '-p', 'poses_per_object:=2']


@pytest.fixture(scope='module')
def model_file(tmp_path_factory):
    return trained_model(tmp_path_factory.mktemp('model'), OBJECTS)


def rosout(graph):
    """A probe recording /rosout (the nodes' log lines) and /diagnostics."""
    return graph.probe({'/rosout': Log, '/diagnostics': DiagnosticArray}, name='names_probe')


def logged(probe, node_logger_name, text):
    return [m.msg for m in probe.got['/rosout'] if m.name == node_logger_name and text in m.msg]


def status(probe, name):
    """The latest /diagnostics status called ``name`` as (status, {key: value}), or None."""
    for arr in reversed(probe.got['/diagnostics']):
        for s in arr.status:
            if s.name == name:
                return s, {kv.key: kv.value for kv in s.values}
    return None


@pytest.mark.pure
def test_no_absolute_topic_literals_left_in_the_nodes():
    """Every node (and the shared glue) takes names from the topic contract; only /diagnostics is
    absolute: no string literal starting with '/tactile' in a node module."""
    modules = [SRC / 'tactile_sim/tactile_sim/nodes', SRC / 'tactile_cs/tactile_cs/nodes',
               SRC / 'tactile_classify/tactile_classify/nodes',
               SRC / 'tactile_common/tactile_common/ros',
               SRC / 'tactile_driver/tactile_driver/nodes']
    found = []
    for folder in modules:
        for path in folder.glob('*.py'):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Constant) and isinstance(node.value, str) \
                        and node.value.startswith('/') \
                        and not node.value.startswith(('/diagnostics', '/dev/')) \
                        and ' ' not in node.value and len(node.value) > 1:
                    found.append(f'{path.name}:{node.lineno}: {node.value!r}')
    assert not found, found
    assert [t.name for t in topics.ALL if t.name.startswith('/')] == ['/diagnostics']


def test_namespace_moves_every_topic_log_line_and_diagnostics_name(graph):
    probe = rosout(graph)
    probe.got['/left/tactile/measurements'] = []
    probe.create_subscription(Image, '/left/tactile/measurements',
                              probe.got['/left/tactile/measurements'].append, 10)
    root = probe.got['/tactile/measurements'] = []
    probe.create_subscription(Image, '/tactile/measurements', root.append, 10)
    pub = probe.create_publisher(Image, '/left/tactile/image', PUBLISHER_QOS)
    comp = graph.add(CompressorNode(context=graph.ctx,
                                    cli_args=['--ros-args', '-r', '__ns:=/left']))
    assert comp.get_fully_qualified_name() == '/left/compressor_node'
    graph.spin_until(lambda: pub.get_subscription_count() >= 1, 10.0, 'the compressor on /left')
    pub.publish(array_to_image(np.zeros((64, 64), np.float32), probe.get_clock().now().to_msg(),
                               'x'))
    graph.spin_until(lambda: probe.got['/left/tactile/measurements']
                     and status(probe, '/left/compressor_node: messages')
                     and logged(probe, 'left.compressor_node', '/left/tactile/image'),
                     10.0, 'a measurement, the /diagnostics status and the log line')
    assert root == []   # nothing leaks to the root namespace
    line = logged(probe, 'left.compressor_node', '/left/tactile/image')[0]
    assert '/left/tactile/image (64x64) -> /left/tactile/measurements' in line
    assert 'spec latched on /left/tactile/measurement_spec' in line
    _, values = status(probe, '/left/compressor_node: messages')
    assert (values['input'], values['output']) == ('/left/tactile/image',
                                                   '/left/tactile/measurements')
    assert values['received'] == '1'


@pytest.mark.parametrize('rule', ['tactile/image:=/left/image', '/tactile/image:=/left/image'])
def test_remap_and_node_rename_follow_into_logs_and_diagnostics(graph, model_file, rule):
    """A remap (relative or fully qualified) and a node rename on one command line."""
    probe = rosout(graph)
    comp = graph.add(CompressorNode(context=graph.ctx, cli_args=[
        '--ros-args', '-r', rule, '-r', '__node:=left_compressor']))
    clf = graph.add(ClassifierNode(context=graph.ctx, cli_args=[
        '--ros-args', '-r', '__node:=left_classifier', '-r', 'tactile/measurements:=/left/meas',
        '-r', 'tactile/label:=/left/label', '-p', f'model_path:={model_file}']))
    assert comp._sub.topic_name == '/left/image'
    graph.spin_until(lambda: clf.spec_state == 'matched'
                     and status(probe, '/left_compressor: messages')
                     and status(probe, '/left_classifier: messages'), 10.0, 'both statuses')
    line = logged(probe, 'left_compressor', '/left/image')[0]
    assert '/left/image (64x64) -> /tactile/measurements' in line
    assert logged(probe, 'left_classifier', 'classifying /left/meas -> /left/label')
    s, values = status(probe, '/left_classifier: messages')
    assert (values['input'], values['output']) == ('/left/meas', '/left/label')
    assert s.hardware_id == clf.fingerprint
    _, values = status(probe, '/left_compressor: messages')
    assert values['input'] == '/left/image'
    names = {s.name for arr in probe.got['/diagnostics'] for s in arr.status}
    assert 'compressor_node: messages' not in names and '/compressor_node: messages' not in names


@pytest.mark.parametrize('args, frame', [
    ([], 'tactile_skin'),
    (['-r', '__ns:=/left'], 'left/tactile_skin'),
    (['-r', '__ns:=/robot/palm'], 'robot/palm/tactile_skin'),
    (['-r', '__ns:=/left', '-p', 'frame_id:=my_skin'], 'my_skin'),   # explicit wins
])
def test_skin_frame_follows_the_namespace_unless_set(graph, args, frame):
    probe = rosout(graph)
    sim = graph.add(SimulatorNode(context=graph.ctx, cli_args=['--ros-args', *FAST_SIM, *args,
                                                               '-p', 'max_frames:=1']))
    images = probe.got[sim._image_pub.topic_name] = []
    probe.create_subscription(Image, sim._image_pub.topic_name, images.append, 10)
    ns = sim.get_namespace()
    graph.spin_until(lambda: images and status(probe, f"{ns.rstrip('/')}/simulator_node: messages"),
                     10.0, 'a frame and a status')
    assert images[0].header.frame_id == frame
    s, values = status(probe, f"{ns.rstrip('/')}/simulator_node: messages")
    assert s.hardware_id == frame and values['output'] == sim._image_pub.topic_name
    assert logged(probe, sim.get_logger().name, f"frame_id '{frame}'")
    rec = graph.add(RecoveryNode(context=graph.ctx, cli_args=['--ros-args', *args]))
    assert rec.frame_id == frame


# --------------------------------------------------------------------------- params files

CONFIGS = [
    (simulator_node, 'tactile_bringup/config/simulator.yaml'),
    (compressor_node, 'tactile_bringup/config/compressor.yaml'),
    (recovery_node, 'tactile_bringup/config/recovery.yaml'),
    (classifier_node, 'tactile_bringup/config/classifier.yaml'),
    (serial_driver_node, 'tactile_bringup/config/serial_driver.yaml'),
]


@pytest.mark.pure
@pytest.mark.parametrize('module, config', CONFIGS, ids=[c for _, c in CONFIGS])
def test_params_files_apply_anywhere_and_match_the_parameter_table(module, config):
    data = yaml.safe_load((SRC / config).read_text())
    assert list(data) == ['/**'], f'{config}: key the file /** so it applies under any namespace'
    values = data['/**']['ros__parameters']
    table = {p.name: p for p in module.PARAMS}
    assert sorted(values) == sorted(table), (f'{config}: missing '
                                             f'{sorted(set(table) - set(values))}, stale '
                                             f'{sorted(set(values) - set(table))}')
    for name, value in values.items():
        p = table[name]
        assert type(value) is type(p.default), \
            f'{config}: {name}: {value!r} is not a {type(p.default).__name__}'
        if p.range is not None:
            assert p.range[0] <= value <= p.range[1], f'{config}: {name} = {value} out of {p.range}'
        if name == 'model_path':
            continue   # required and has no default: the node says so (test_ros_params)
        assert p.problem(value) is None, f'{config}: {p.problem(value)}'
    cross = {compressor_node: compressor_node.config_problem}.get(module)
    if cross is not None:
        assert cross(values) is None
    if 'min_force' in values:
        assert values['min_force'] < values['max_force']


def test_a_params_file_applies_under_a_namespace_and_a_renamed_node(graph, tmp_path):
    data = yaml.safe_load((SRC / 'tactile_bringup/config/simulator.yaml').read_text())
    data['/**']['ros__parameters'].update(rate_hz=20.0, objects=['cup'], poses_per_object=1)
    path = tmp_path / 'sim.yaml'
    path.write_text(yaml.safe_dump(data))
    sim = graph.add(SimulatorNode(context=graph.ctx, cli_args=[
        '--ros-args', '-r', '__ns:=/left', '-r', '__node:=left_sim', '--params-file', str(path)]))
    assert sim.get_fully_qualified_name() == '/left/left_sim'
    assert sim.p['rate_hz'] == 20.0 and sim.get_parameter('rate_hz').value == 20.0


# --------------------------------------------------------------------------- start order

def test_classifier_started_first_waits_indefinitely_then_classifies(graph, model_file):
    """The default spec_timeout_s (0) waits forever and says what it waits for, every 5 s, on the
    resolved topic; the compressor comes up only after two such reports (> 10 s)."""
    probe = rosout(graph)
    labels = probe.got['/right/tactile/label'] = []
    probe.create_subscription(Header, '/right/tactile/label', labels.append, 100)
    ns = ['--ros-args', '-r', '__ns:=/right']
    clf = graph.add(ClassifierNode(context=graph.ctx,
                                   cli_args=[*ns, '-p', f'model_path:={model_file}']))
    assert clf.p['spec_timeout_s'] == 0.0
    graph.spin_until(lambda: len(logged(probe, 'right.classifier_node', 'still waiting')) >= 2,
                     15.0, 'two "still waiting" log lines')
    assert clf.startup_error is None and clf.spec_state == 'waiting'
    line = logged(probe, 'right.classifier_node', 'still waiting')[-1]
    assert f'measurement spec {clf.fingerprint} on /right/tactile/measurement_spec' in line
    assert '0 publisher(s)' in line and 'waiting indefinitely' in line
    graph.add(CompressorNode(context=graph.ctx, cli_args=ns))
    graph.spin_until(lambda: clf.spec_state == 'matched', 10.0, 'the classifier to accept the spec')
    sim = graph.add(SimulatorNode(context=graph.ctx,
                                  cli_args=[*ns, *FAST_SIM, '-p', 'rate_hz:=50.0']))
    graph.spin_until(lambda: len(labels) >= 5, 10.0, 'labels')
    assert sim.counter.published >= 5 and clf.startup_error is None


@pytest.mark.parametrize('order',
                         [('sim', 'clf', 'comp'), ('comp', 'sim', 'clf'), ('clf', 'sim', 'comp')])
def test_any_start_order_gives_labels_for_the_simulators_frames(graph, model_file, order):
    probe = graph.probe({'/tactile/label': Header, '/tactile/true_label': Header})
    make = {
        'sim': lambda: SimulatorNode(context=graph.ctx,
                                     cli_args=['--ros-args', *FAST_SIM, '-p', 'rate_hz:=50.0']),
        'comp': lambda: CompressorNode(context=graph.ctx),
        'clf': lambda: ClassifierNode(context=graph.ctx,
                                      cli_args=['--ros-args', '-p', f'model_path:={model_file}']),
    }
    for name in order:
        graph.add(make[name]())
        graph.spin_for(0.5)
    graph.spin_until(lambda: len(probe.got['/tactile/label']) >= 5, 15.0, 'labels')
    truth = {stamp_to_ns(m.stamp) for m in probe.got['/tactile/true_label']}
    assert {stamp_to_ns(m.stamp) for m in probe.got['/tactile/label']} <= truth


def test_a_positive_spec_timeout_still_gives_up_with_exit_code_3(graph, model_file):
    """In-process half; the process exit code 3 is test_ros_nodes_processes."""
    clf = graph.add(ClassifierNode(context=graph.ctx, cli_args=[
        '--ros-args', '-r', '__ns:=/nowhere', '-p', f'model_path:={model_file}', '-p',
        'spec_timeout_s:=1.0']))
    graph.spin_until(lambda: clf.startup_error is not None, 10.0, 'the classifier to give up')
    assert clf.startup_error.exit_code == classifier_node.EXIT_SPEC == 3
    assert ('no /nowhere/tactile/measurement_spec within spec_timeout_s = 1 s'
            in str(clf.startup_error))


@pytest.mark.processes
def test_importing_the_classifier_node_loads_no_simulator_mesh_progress_bar_or_jit():
    heavy = ('tactile_sim', 'trimesh', 'tqdm', 'numba', 'sklearn', 'matplotlib')
    code = ('import sys, tactile_classify.nodes.classifier_node; '
            f'print(" ".join(m for m in {heavy!r} if m in sys.modules))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == '', f'classifier_node imports {out.stdout.strip()}'
