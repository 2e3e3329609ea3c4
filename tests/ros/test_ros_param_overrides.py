"""A parameter override that no parameter of the node takes (a typo: ``-p rate:=1000.0`` for a
node that declares ``rate_hz``, an entry of ``--params-file``) is logged as a warning naming the
close matches, instead of being silently ignored; ``tactile run -p`` sets a parameter only on the
nodes that declare it and warns when none does."""

from __future__ import annotations

import pytest
from rclpy.parameter import Parameter

from tactile_common.ros.params import unknown_override_warnings
from tactile_cs.nodes.compressor_node import CompressorNode
from tactile_sim.nodes.simulator_node import SimulatorNode
from tactile_tools.core.graph import find_graph, load_graph
from tactile_tools.run_graph import apply_overrides

pytestmark = pytest.mark.ros

SIM = ['-p', 'objects:=[banana]', '-p', 'poses_per_object:=1']   # a quick simulator


def test_warnings_name_the_close_matches():
    known = ['rate_hz', 'seed', 'objects', 'use_sim_time']
    warnings = unknown_override_warnings(['rate', 'seed', 'sede', 'zzz'], known, '/sim')
    assert len(warnings) == 3
    rate, sede, zzz = warnings
    assert "'rate'" in rate and '/sim' in rate and 'did you mean rate_hz' in rate
    assert "'sede'" in sede and 'did you mean seed' in sede
    assert "'zzz'" in zzz and 'did you mean' not in zzz
    assert 'rate_hz' in zzz    # without a close match: every parameter
    qos = 'qos_overrides./x.publisher.depth'     # rclpy declares these when a publisher asks
    assert unknown_override_warnings(['seed', qos], known, '/s') == []


def test_a_misspelt_ros_args_override_is_a_warning(graph, capfd):
    sim = graph.add(SimulatorNode(context=graph.context,
                                  cli_args=['--ros-args', '-p', 'rate:=1000.0', *SIM]))
    assert sim.p['rate_hz'] == 100.0          # unchanged: rclpy ignores the unknown name
    log = ''.join(capfd.readouterr())
    line = next((ln for ln in log.splitlines() if "'rate'" in ln), None)
    assert line is not None and 'WARN' in line, log
    assert 'did you mean rate_hz' in line and '/simulator_node' in line, line
    assert 'objects' not in line.split('did you mean')[0]       # known names are not reported


def test_an_unknown_params_file_entry_is_a_warning(graph, tmp_path, capfd):
    f = tmp_path / 'compressor.yaml'
    f.write_text('/**:\n  ros__parameters:\n    m: 8\n    blocksize: 16\n')
    comp = graph.add(CompressorNode(context=graph.context,
                                    cli_args=['--ros-args', '--params-file', str(f)]))
    assert comp.p['m'] == 8
    log = ''.join(capfd.readouterr())
    assert "'blocksize'" in log and 'did you mean block_size' in log, log
    assert "'m'" not in log


def test_constructor_overrides_are_checked_too(graph, capfd):
    graph.add(CompressorNode(context=graph.context,
                             parameter_overrides=[Parameter('sead', value=3)]))
    log = ''.join(capfd.readouterr())
    assert "'sead'" in log and 'did you mean seed' in log, log


def test_runner_sets_a_cli_parameter_only_on_the_nodes_that_declare_it():
    graph = load_graph(find_graph('demo'))
    applied, warnings = apply_overrides(graph, {'model_path': 'm.json', 'seed': 4})
    by_exe = {n.executable: n.parameters for n in applied.nodes}
    assert by_exe['classifier_node']['model_path'] == 'm.json'
    assert 'model_path' not in by_exe['simulator_node']
    assert 'model_path' not in by_exe['compressor_node']
    assert by_exe['simulator_node']['seed'] == by_exe['compressor_node']['seed'] == 4
    assert warnings == []
    _, warnings = apply_overrides(graph, {'rate': 1000.0})
    assert len(warnings) == 1 and "'rate'" in warnings[0] and 'rate_hz' in warnings[0], warnings
