"""`tactile demo --press`: presses in time through the demo graph, one decision line per press and
a press summary; the graph it runs passes only declared parameters and keeps the label topic."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tactile_bringup import demo
from tactile_classify.nodes import classifier_node
from tactile_sim.nodes import simulator_node

from helpers.catalogues import THREE_CLASSES

CATALOGUE = THREE_CLASSES


@pytest.mark.pure
def test_press_demo_graph_sets_press_in_time_and_the_decision_rule_with_declared_parameters():
    args = demo.parse_args(['--press', '--touches-per-object', '2', '--decision-threshold', '0.8'])
    assert args.rate == 1000.0
    setup = demo.DemoSetup(model_path=Path('m.json'), test_perturbations=[1, 2, 3], phi_seed=0,
                           m=64, evidence_weight=0.4)
    nodes = {n.executable: dict(n.parameters) for n in demo.demo_graph(args, setup).nodes}
    sim, clf = nodes['simulator_node'], nodes['classifier_node']
    assert sim['mode'] == 'press_in_time' and sim['press_duration_s'] == pytest.approx(0.1)
    assert sim['max_frames'] == 16 * 2 * demo.press_frames(args) and sim['rate_hz'] == 1000.0
    # a depth-binned model (the default) decides by the sequential rule with its fitted weight
    assert clf['decision_rule'] == 'sequential' and clf['decision_threshold'] == 0.8
    assert clf['evidence_weight'] == 0.4 and clf['decision_frames'] == 1
    full = demo.parse_args(['--press', '--press-model', 'full_depth'])
    assert (full.decision_rule, full.decision_threshold, full.decision_frames) == \
        ('consecutive', 0.9, 3)
    assert demo.parse_args(['--press']).decision_threshold == 0.98
    declared = {'simulator_node': {p.name for p in simulator_node.PARAMS},
                'classifier_node': {p.name for p in classifier_node.PARAMS}}
    for name in declared:
        assert set(nodes[name]) <= declared[name], sorted(set(nodes[name]) - declared[name])
    # without --press the demo is as before: poses mode, no decision parameters
    plain = {n.executable: dict(n.parameters)
             for n in demo.demo_graph(demo.parse_args([]), setup).nodes}
    assert plain['simulator_node'].get('mode', 'poses') == 'poses'
    assert 'decision_rule' not in plain['classifier_node']
    assert demo.parse_args([]).rate == 100.0


@pytest.mark.pure
def test_the_demo_streams_touches_spread_over_the_held_out_poses():
    poses = list(range(0, 144))
    assert demo.spread(poses, 4) == [0, 36, 72, 108]
    assert demo.spread(poses, 200) == poses
    args = demo.parse_args(['--touches-per-object', '3'])
    setup = demo.DemoSetup(model_path=Path('m.json'), test_perturbations=poses, phi_seed=0, m=64)
    sim = {n.executable: dict(n.parameters) for n in demo.demo_graph(args, setup).nodes}
    assert sim['simulator_node']['perturbations'] == [0, 48, 96]


@pytest.mark.processes
@pytest.mark.timeout(300)
def test_press_demo_decides_each_press_once_and_prints_the_press_summary(tmp_path):
    (tmp_path / 'three.yaml').write_text(CATALOGUE)
    res = subprocess.run(
        [sys.executable, '-m', 'tactile_tools.cli.main', 'demo', '--press', '--catalogue',
         str(tmp_path / 'three.yaml'), '--touches-per-object', '2', '--press-duration-ms', '50',
         '--cache-dir', str(tmp_path / 'cache'), '--json', str(tmp_path / 'summary.json')],
        capture_output=True, text=True, timeout=280, env=dict(os.environ), cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    presses = 3 * 2
    frames = presses * demo.press_frames(demo.parse_args(['--press', '--press-duration-ms', '50']))
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['labelled'] == summary['expected_frames'] == frames
    assert summary['presses'] == presses and 1 <= summary['decided'] <= presses
    lines = re.findall(r'^press +\d+ +truth (\S+) +decided (\S+) +(ok|XX) +confidence ([0-9.]+) +'
                       r'([0-9.]+) ms after contact onset$', res.stdout, re.MULTILINE)
    assert len(lines) == summary['decided'], res.stdout
    names = {'cracker_box', 'racquetball', 'gravy_can'}
    for truth, decided, mark, confidence, _ in lines:
        assert {truth, decided} <= names and (mark == 'ok') == (truth == decided)
        assert float(confidence) >= 0.98
    correct = sum(mark == 'ok' for *_, mark, _, _ in lines)
    assert f'presses: accuracy {correct / presses:.1%} ({correct}/{presses} decided correctly)' \
        in res.stdout, res.stdout
    model = json.loads(next((tmp_path / 'cache').glob('model_*_depth-binned.json')).read_text())
    assert model['format'] == 'tactile_classify.depth_binned' and len(model['bins']) == 13
    assert all(b['calibration']['method'] == 'pairwise_coupling' for b in model['bins'])
