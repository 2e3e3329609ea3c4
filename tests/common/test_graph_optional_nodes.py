"""The graph file's ``required`` key: a node marked ``required: false`` may fail without
stopping the others (the runner's handling: tests/ros/test_ros_optional_nodes.py)."""

from __future__ import annotations

import pytest

from tactile_tools.core.graph import parse_graph

pytestmark = pytest.mark.pure

ENTRY = 'my_pkg.nodes:MyNode'


def test_nodes_are_required_unless_marked_otherwise():
    graph = parse_graph({'nodes': [{'python': ENTRY, 'name': 'a'},
                                   {'python': ENTRY, 'name': 'b', 'required': False},
                                   {'python': ENTRY, 'name': 'c', 'required': True}]})
    assert [n.required for n in graph.nodes] == [True, False, True]


@pytest.mark.parametrize('value', ['no', 0, None, [False]])
def test_required_must_be_a_bool_naming_the_node(value):
    with pytest.raises(ValueError, match=r"node 0 \(a\): required must be true or false"):
        parse_graph({'nodes': [{'python': ENTRY, 'name': 'a', 'required': value}]})
