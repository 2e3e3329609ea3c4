"""Graph files: parsing and validation without ROS (tactile_tools.core.graph)."""
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tactile_common.core.errors import InvalidFileError
from tactile_tools.core.graph import (
    find_graph,
    load_graph,
    params_yaml,
    parse_graph,
)

pytestmark = pytest.mark.pure

GRAPHS = Path(__file__).resolve().parents[2] / 'src/tactile_bringup/tactile_bringup/graphs'


def node(**kw):
    return {'nodes': [dict({'package': 'tactile_cs', 'executable': 'compressor_node'}, **kw)]}


def test_a_node_gets_defaults_and_ros_args():
    g = parse_graph(node(namespace='left', parameters={'m': 16, 'kind': 'sbhe'},
                         remappings={'tactile/image': '/palm/image'}))
    (n,) = g.nodes
    assert (n.name, n.namespace, n.fqn) == ('compressor_node', '/left', '/left/compressor_node')
    assert n.entry == 'tactile_cs.nodes.compressor_node:CompressorNode'
    assert n.ros_args('p.yaml') == ['--ros-args', '-r', '__ns:=/left', '-r',
                                    '__node:=compressor_node',
                                    '-r', 'tactile/image:=/palm/image', '--params-file', 'p.yaml']
    assert params_yaml(g.nodes) == {'/left/compressor_node': {'ros__parameters': {'m': 16,
                                                                                  'kind': 'sbhe'}}}
    root = parse_graph(node(namespace='/')).nodes[0]
    assert (root.fqn == '/compressor_node'
            and root.label == '/compressor_node (tactile_cs/compressor_node)')


def test_python_entries_need_a_name():
    g = parse_graph({'nodes': [{'python': 'my_pkg.nodes:MyNode', 'name': 'mine'}]})
    assert g.nodes[0].entry == 'my_pkg.nodes:MyNode' and g.nodes[0].fqn == '/mine'
    with pytest.raises(ValueError, match='name is required'):
        parse_graph({'nodes': [{'python': 'my_pkg.nodes:MyNode'}]})


@pytest.mark.parametrize('data, match', [
    ([], "one key, 'nodes'"),
    ({'nodes': []}, 'non-empty list'),
    ({'nodes': [], 'extra': 1}, "one key, 'nodes'"),
    ({'nodes': ['x']}, 'node 0: expected a mapping'),
    (node(colour='red'), 'unknown key.*colour'),
    ({'nodes': [{'package': 'tactile_cs', 'executable': 'nope'}]},
     'unknown executable tactile_cs/nope'),
    ({'nodes': [{'package': 'tactile_cs'}]}, 'needs package and executable'),
    ({'nodes': [{'python': 'a:B', 'package': 'x', 'executable': 'y', 'name': 'n'}]}, 'not both'),
    ({'nodes': [{'python': 'no-colon', 'name': 'n'}]}, "module:NodeClass"),
    (node(name='1bad'), 'invalid node name'),
    (node(name='a b'), 'invalid node name'),
    (node(namespace='/left//x y'), 'invalid namespace'),
    (node(namespace=3), 'namespace must be a string'),
    (node(parameters=[1]), 'parameters must be a mapping'),
    (node(parameters={'m': {'nested': 1}}), 'parameter m: unsupported value'),
    (node(parameters={'m': [1, 'a']}), 'parameter m: a list must be non-empty and of one type'),
    (node(parameters={'m': []}), 'parameter m: a list must be non-empty'),
    (node(parameters={'bad-name': 1}), 'invalid parameter name'),
    (node(remappings=['a']), 'remappings must be a mapping'),
    (node(remappings={'tactile/image': 'has space'}), 'invalid topic name'),
])
def test_bad_graphs_are_rejected_naming_the_node_and_problem(data, match):
    with pytest.raises(ValueError, match=match):
        parse_graph(data)


def test_two_nodes_with_one_fully_qualified_name_are_rejected():
    data = {'nodes': [{'package': 'tactile_cs', 'executable': 'compressor_node', 'namespace': '/a'},
                      {'package': 'tactile_cs', 'executable': 'compressor_node', 'namespace': 'a'}]}
    with pytest.raises(ValueError, match='nodes 0 and 1 are both /a/compressor_node'):
        parse_graph(data)
    data['nodes'][1]['name'] = 'compressor_2'
    assert [n.fqn for n in parse_graph(data).nodes] == ['/a/compressor_node', '/a/compressor_2']


def test_with_parameters_merges_into_all_or_one_node():
    g = load_graph(GRAPHS / 'two_skins.yaml')
    g2 = g.with_parameters({'model_path': 'm.json'})
    assert all(n.parameters['model_path'] == 'm.json' for n in g2.nodes)
    assert g.nodes[0].parameters.get('model_path') is None   # the original is unchanged
    g3 = g.with_parameters({'rate_hz': 5.0}, only='/right/simulator_node')
    assert [n.parameters.get('rate_hz') for n in g3.nodes] == [None, None, 100.0, None, None, 5.0]
    with pytest.raises(ValueError, match='no node named'):
        g.with_parameters({'x': 1}, only='/nowhere/node')


def test_load_graph_names_the_file(tmp_path):
    bad = tmp_path / 'g.yaml'
    bad.write_text('nodes: [\n')
    with pytest.raises(InvalidFileError, match=f'{bad}: not valid YAML'):
        load_graph(bad)
    bad.write_text(yaml.safe_dump(node(colour='red')))
    with pytest.raises(InvalidFileError, match=f'{bad}: node 0.*unknown key'):
        load_graph(bad)
    with pytest.raises(InvalidFileError, match='cannot read'):
        load_graph(tmp_path / 'missing.yaml')


def test_shipped_graphs_parse_and_are_found_by_name():
    demo = load_graph(find_graph('demo'))
    assert [n.fqn for n in demo.nodes] == ['/compressor_node', '/classifier_node',
                                           '/simulator_node']
    two = load_graph(find_graph('two_skins.yaml'))
    assert {n.namespace for n in two.nodes} == {'/left', '/right'}
    assert sorted(n.executable for n in two.nodes) == sorted(
        ['compressor_node', 'classifier_node', 'simulator_node'] * 2)
    left, right = (set(n.parameters['objects']) for n in two.nodes
                   if n.executable == 'simulator_node')
    assert not left & right   # the two skins touch different objects
    with pytest.raises(FileNotFoundError, match='no nope.yaml in'):
        find_graph('nope')


@pytest.mark.processes
def test_the_core_imports_no_ros():
    code = ('import sys, tactile_tools.core.graph; '
            'print([m for m in ("rclpy", "yaml") if m in sys.modules])')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == '[]'
