"""``required: false`` in a graph file: one skin whose classifier refuses its model does not stop
the other skin; the runner says which node failed and why, runs on, and stops cleanly."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading

import pytest
from std_msgs.msg import Header

from helpers.models import trained_model

pytestmark = [pytest.mark.processes, pytest.mark.slow]

OBJECTS = ['banana', 'drill', 'cup']


@pytest.fixture(scope='module')
def model_file(tmp_path_factory):
    return trained_model(tmp_path_factory.mktemp('model'), OBJECTS)


def graph_file(tmp_path, model_file) -> str:
    """A healthy skin in /ok and, in /broken, a classifier whose model does not exist."""
    path = tmp_path / 'one_broken_skin.yaml'
    path.write_text(f"""nodes:
  - {{package: tactile_cs, executable: compressor_node, namespace: /ok, parameters: {{m: 64}}}}
  - {{package: tactile_classify, executable: classifier_node, namespace: /ok,
     parameters: {{model_path: '{model_file}'}}}}
  - {{package: tactile_sim, executable: simulator_node, namespace: /ok,
     parameters: {{rate_hz: 50.0, objects: [{', '.join(OBJECTS)}], poses_per_object: 2}}}}
  - {{package: tactile_classify, executable: classifier_node, namespace: /broken, required: false,
     parameters: {{model_path: '{tmp_path}/missing.npz'}}}}
""")
    return str(path)


@pytest.mark.parametrize('mode', [(), ('--processes',)])
def test_an_optional_node_that_fails_does_not_stop_the_others(graph, model_file, tmp_path, mode):
    labels = graph.probe({'/ok/tactile/label': Header}).got['/ok/tactile/label']
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / 'log'))
    proc = subprocess.Popen([sys.executable, '-m', 'tactile_tools.run_graph',
                             graph_file(tmp_path, model_file), *mode], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True)
    reader.start()
    try:
        # the broken node has failed and been reported, and the healthy skin labels
        graph.spin_until(lambda: len(labels) >= 20
                         and any('running on without it' in line for line in list(lines)),
                         90.0, 'labels from the healthy skin after the failure report',
                         alive=[proc])
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
        reader.join(timeout=10)
        err = ''.join(lines)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert '/broken/classifier_node' in err and 'missing.npz' in err, err
    assert 'required: false' in err and 'running on without it' in err, err
    assert 'stopping the graph' not in err and 'Traceback' not in err, err


FAILS_ON_SIGINT = ('import signal, sys, time\n'
                   'signal.signal(signal.SIGINT, lambda *_: sys.exit(2))\n'
                   'print("up", flush=True)\n'
                   'time.sleep(60)\n')


@pytest.mark.parametrize('required', [False, True])
def test_a_node_that_fails_while_the_graph_stops_fails_alone_only_if_optional(tmp_path,
                                                                             required):
    from tactile_tools.core.graph import NodeSpec
    from tactile_tools.run_graph import Failures, ProcessGraph

    spec = NodeSpec(entry='tactile_classify.nodes.classifier_node:ClassifierNode',
                    name='classifier_node', namespace='/late', required=required)
    failures = Failures()
    procs = ProcessGraph(str(tmp_path), failures=failures)
    proc = subprocess.Popen([sys.executable, '-c', FAILS_ON_SIGINT], stdout=subprocess.PIPE,
                            text=True)
    assert proc.stdout.readline() == 'up\n'       # its SIGINT handler is in place
    procs.procs.append((spec, proc))
    codes = procs.stop()
    if required:
        assert codes == {'/late/classifier_node': 2} and not failures.optional
    else:
        assert codes == {} and [f.node for f in failures.optional] == [spec]
        assert failures.optional[0].exit_code == 2
