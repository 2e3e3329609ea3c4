"""A catalogue through generate, train, the simulator node and the classifier node: class names
travel inside datasets and models, a classifier refuses a model of other classes (naming both),
and a bad catalogue writes nothing."""

import json

import pytest
import rclpy
from rclpy.parameter import Parameter

from tactile_common.ros.params import StartupError

pytestmark = pytest.mark.pure

CATALOGUE = '''format: tactile_sim.catalogue
version: 1
classes:
  - {name: puck, can: {diameter: 0.076, height: 0.025, sphere_radius: 0.005}}
  - {name: brick, box: {size: [0.20, 0.09, 0.006], sphere_radius: 0.0015}}
  - {name: marble_big, ball: {radius: 0.06}}
'''


@pytest.fixture(scope='module')
def made(tmp_path_factory):
    from tactile_classify.cli import train
    from tactile_sim.cli import generate
    d = tmp_path_factory.mktemp('cat')
    (d / 'mine.yaml').write_text(CATALOGUE)
    (d / 'other.yaml').write_text(CATALOGUE.replace('marble_big', 'marble'))
    assert generate.main(['--catalogue', str(d / 'mine.yaml'), '--out', str(d / 'ds'),
                          '--resolutions', '64', '8', '--figure', 'none', '--quiet']) == 0
    assert train.main(['--dataset', str(d / 'ds'), '--out', str(d / 'model'), '--m', '16',
                       '--catalogue', str(d / 'mine.yaml')]) == 0
    return d


def test_class_names_travel_in_the_dataset_and_the_model(made):
    from tactile_sim.io.dataset_bag import read_dataset_bag
    assert read_dataset_bag(made / 'ds', resolutions=(8,)).class_names == ('puck', 'brick',
                                                                           'marble_big')
    assert json.loads((made / 'model.json').read_text())['class_names'] == ['puck', 'brick',
                                                                            'marble_big']


def test_train_refuses_a_dataset_of_other_classes(made, capsys):
    from tactile_classify.cli import train
    assert train.main(['--dataset', str(made / 'ds'), '--out', str(made / 'x'),
                       '--catalogue', str(made / 'other.yaml')]) == 2
    err = capsys.readouterr().err
    assert 'puck, brick, marble_big' in err and 'puck, brick, marble' in err
    assert not (made / 'x.json').exists()


def test_generate_writes_nothing_for_a_bad_catalogue(tmp_path, capsys):
    from tactile_sim.cli import generate
    bad = tmp_path / 'bad.yaml'
    bad.write_text(CATALOGUE + '  - {name: mug, mesh: mug.ply}\n')
    out = tmp_path / 'ds'
    assert generate.main(['--catalogue', str(bad), '--out', str(out), '--resolutions', '8',
                          '--quiet']) == 2
    assert "classes[3] 'mug': mesh: file not found" in capsys.readouterr().err
    assert not out.exists() and not list(tmp_path.glob('ds*'))


@pytest.fixture
def ctx():
    c = rclpy.Context()
    rclpy.init(context=c)
    yield c
    c.try_shutdown()


@pytest.mark.ros
def test_classifier_refuses_a_model_of_other_classes_naming_both(made, ctx):
    from tactile_classify.nodes.classifier_node import ClassifierNode
    with pytest.raises(StartupError) as info:
        ClassifierNode(context=ctx, parameter_overrides=[
            Parameter('model_path', value=str(made / 'model.json')),
            Parameter('catalogue', value=str(made / 'other.yaml'))])
    text = str(info.value)
    assert '(puck, brick, marble_big)' in text and '(puck, brick, marble)' in text
    assert 'other.yaml' in text and 'model.json' in text
    node = ClassifierNode(context=ctx, parameter_overrides=[
        Parameter('model_path', value=str(made / 'model.json')),
        Parameter('catalogue', value=str(made / 'mine.yaml'))])
    node.destroy_node()


@pytest.mark.ros
def test_simulator_node_presses_the_catalogue_objects(made, ctx):
    from tactile_sim.nodes.simulator_node import SimulatorNode
    node = SimulatorNode(context=ctx, parameter_overrides=[
        Parameter('catalogue', value=str(made / 'mine.yaml')),
        Parameter('poses_per_object', value=2), Parameter('resolution', value=8)])
    try:
        assert {label.frame_id for _, label, _ in node._messages} == {'puck', 'brick', 'marble_big'}
    finally:
        node.destroy_node()
    with pytest.raises(StartupError, match="objects: 'banana' not allowed; expected one of puck"):
        SimulatorNode(context=ctx, parameter_overrides=[
            Parameter('catalogue', value=str(made / 'mine.yaml')),
            Parameter('objects', value=['banana'])])


def test_reproduce_takes_a_catalogue(made, tmp_path):
    """reproduce simulates the catalogue's classes; chance and class names follow it."""
    from tactile_experiments.cli import reproduce
    assert reproduce.main(['--catalogue', str(made / 'mine.yaml'), '--quick', '--splits', '1',
                           '--out', str(tmp_path / 'res'), '--quiet']) == 0
    results = json.loads((tmp_path / 'res' / 'results.json').read_text())
    assert results['dataset']['class_names'] == ['puck', 'brick', 'marble_big']
    assert 'catalogue' in results['dataset']['source']
    assert (tmp_path / 'res' / 'signal_size.png').is_file()


def test_reproduce_and_demo_refuse_a_bad_catalogue_before_simulating(tmp_path, capsys):
    from tactile_bringup import demo
    from tactile_experiments.cli import reproduce
    bad = tmp_path / 'bad.yaml'
    bad.write_text(CATALOGUE.replace('ball: {radius: 0.06}', 'sphere: {radius: 0.06}'))
    assert reproduce.main(['--catalogue', str(bad), '--quick', '--out', str(tmp_path / 'res'),
                           '--quiet']) == 2
    assert 'marble_big' in capsys.readouterr().err
    assert not (tmp_path / 'res' / 'cache').exists()
    args = demo.parse_args(['--catalogue', str(bad), '--cache-dir', str(tmp_path / 'cache')])
    with pytest.raises(ValueError, match='marble_big'):
        demo.prepare(args, lambda *_: None)
    assert not (tmp_path / 'cache').exists()


def test_demo_streams_the_catalogue_objects(made, tmp_path):
    """The demo's graph: the simulator presses the catalogue's classes, the classifier checks
    its model against the same catalogue, and the frame count follows the class count."""
    from tactile_bringup import demo
    args = demo.parse_args(['--catalogue', str(made / 'mine.yaml'), '--touches-per-object', '4',
                            '--cache-dir', str(tmp_path / 'cache')])
    setup = demo.DemoSetup(tmp_path / 'model.json', list(range(10)), 0, 64)
    graph = demo.demo_graph(args, setup)
    params = {n.name: dict(n.parameters) for n in graph.nodes}
    assert params['simulator_node']['catalogue'] == str((made / 'mine.yaml').resolve())
    assert params['classifier_node']['catalogue'] == str((made / 'mine.yaml').resolve())
    assert params['simulator_node']['max_frames'] == 3 * 4
