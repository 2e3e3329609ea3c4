"""Reliability: parameters handed to a node must exist (rclpy silently ignores undeclared
parameter overrides and ``-p name:=value`` for undeclared names, so a typo or a renamed parameter
turns into a silently different run)."""

from __future__ import annotations

import pytest

from tactile_bringup import demo
from tactile_classify.nodes import classifier_node
from tactile_cs.nodes import compressor_node, recovery_node
from tactile_sim.nodes import simulator_node

pytestmark = pytest.mark.pure

DECLARED = {
    'simulator_node': {p.name for p in simulator_node.PARAMS},
    'compressor_node': {p.name for p in compressor_node.PARAMS},
    'classifier_node': {p.name for p in classifier_node.PARAMS},
    'recovery_node': {p.name for p in recovery_node.PARAMS},
}


def test_demo_passes_only_declared_parameters():
    args = demo.parse_args(['--quiet'])
    setup = demo.DemoSetup(model_path=demo.Path('m.json'), test_perturbations=[1, 2, 3], phi_seed=0,
                           m=64)
    graph = demo.demo_graph(args, setup)
    assert sorted(n.executable for n in graph.nodes) == ['classifier_node', 'compressor_node',
                                                         'simulator_node']
    unknown = {n.executable: sorted(set(n.parameters) - DECLARED[n.executable])
               for n in graph.nodes}
    unknown = {k: v for k, v in unknown.items() if v}
    assert not unknown, f'undeclared parameters (silently ignored by rclpy): {unknown}'


def test_declared_parameter_tables_have_unique_names():
    for node, names in DECLARED.items():
        table = {'simulator_node': simulator_node, 'compressor_node': compressor_node,
                 'classifier_node': classifier_node, 'recovery_node': recovery_node}[node].PARAMS
        assert len(names) == len(table), f'{node}: duplicate parameter names'
