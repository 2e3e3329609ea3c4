"""Several skins side by side and the graph runner.

Two full chains (simulator + compressor + classifier) from the shipped ``two_skins`` graph run in
/left and /right, composed in this process on one executor and as one process per node: every
frame gets exactly one label, in its own namespace, and nothing crosses over. The runner CLI
stops cleanly on SIGINT / SIGTERM and names a node that fails to start.
"""

import os
import re
import signal
import subprocess
import sys
import time

import pytest
from sensor_msgs.msg import Image
from std_msgs.msg import Header

from tactile_common.ros.conversions import stamp_to_ns
from tactile_tools.core.graph import find_graph, load_graph
from tactile_tools.run_graph import ComposedGraph, ProcessGraph

from helpers.graph import spin_until
from helpers.models import trained_model

pytestmark = pytest.mark.processes

SKINS = ('/left', '/right')
LEFT, RIGHT = ['banana', 'drill', 'cup'], ['tuna_can', 'basketball', 'cereal_box']
FRAMES = 30
RUN_GRAPH = [sys.executable, '-m', 'tactile_tools.run_graph']


@pytest.fixture(scope='module')
def model_file(tmp_path_factory):
    return trained_model(tmp_path_factory.mktemp('model'), LEFT + RIGHT)


def two_skins(model_file):
    """The shipped two-skin graph with a model and a short, finite stream per skin."""
    graph = load_graph(find_graph('two_skins')).with_parameters({'model_path': model_file})
    for ns, objects in zip(SKINS, (LEFT, RIGHT)):
        graph = graph.with_parameters({'objects': objects, 'poses_per_object': 10, 'rate_hz': 100.0,
                                       'max_frames': FRAMES, 'wait_for_subscribers': 2},
                                      only=f'{ns}/simulator_node')
    return graph


def split(graph):
    sims = [n for n in graph.nodes if n.executable == 'simulator_node']
    return [n for n in graph.nodes if n not in sims], sims


def listen(probe):
    for ns in SKINS:
        for name, msg_type in (('tactile/label', Header), ('tactile/true_label', Header),
                               ('tactile/image', Image)):   # image: the sim waits for 2 subscribers
            topic = f'{ns}/{name}'
            probe.got[topic] = []
            probe.create_subscription(msg_type, topic, probe.got[topic].append, 1000)


def assert_one_label_per_frame_in_its_own_namespace(got):
    stamps = {}
    for ns in SKINS:
        truth = [stamp_to_ns(m.stamp) for m in got[f'{ns}/tactile/true_label']]
        labels = [stamp_to_ns(m.stamp) for m in got[f'{ns}/tactile/label']]
        images = got[f'{ns}/tactile/image']
        assert len(truth) == len(set(truth)) == FRAMES, ns
        assert len(labels) == FRAMES, \
            f'{ns}: {len(labels)} labels for {FRAMES} frames (crosstalk or loss)'
        assert sorted(labels) == sorted(truth), f'{ns}: labels are not one per frame of this skin'
        assert {m.header.frame_id for m in images} == {f'{ns[1:]}/tactile_skin'}
        stamps[ns] = set(truth)
    assert not stamps['/left'] & stamps['/right']


@pytest.mark.ros
def test_two_skins_composed_in_one_process_do_not_cross_talk(graph, model_file, tmp_path):
    probe = graph.probe({})
    listen(probe)
    composed = ComposedGraph(graph.ctx, graph.executor, str(tmp_path))
    chains, sims = split(two_skins(model_file))
    try:
        nodes = composed.start(chains)
        classifiers = [n for n in nodes if n.get_name() == 'classifier_node']
        graph.spin_until(lambda: all(c.spec_state == 'matched' for c in classifiers)
                         and all(probe.count_subscribers(f'{ns}/tactile/measurements') >= 1
                                 for ns in SKINS),
                         15.0, 'both classifiers to accept their spec')
        composed.start(sims)
        graph.spin_until(lambda: all(len(probe.got[f'{ns}/tactile/label']) >= FRAMES
                                     for ns in SKINS),
                         30.0, f'{FRAMES} labels per skin')
        graph.spin_for(0.5)
        composed.check()
    finally:
        composed.close()
    assert_one_label_per_frame_in_its_own_namespace(probe.got)


@pytest.mark.slow
def test_two_skins_as_one_process_per_node_do_not_cross_talk(graph, model_file, tmp_path):
    probe = graph.probe({})
    listen(probe)
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / 'log'))
    procs = ProcessGraph(str(tmp_path), env=env, stderr=subprocess.PIPE)
    chains, sims = split(two_skins(model_file))

    def ok(cond):
        def check():
            assert procs.check(), 'every node process exited'
            return cond()
        return check
    try:
        procs.start(chains)
        graph.spin_until(ok(lambda: all(probe.count_subscribers(f'{ns}/tactile/measurements') >= 1
                                        for ns in SKINS)), 40.0,
                         'both classifiers to accept their spec')
        streams_from = label_a_blank_frame_in_each_skin(graph, probe, ok)
        procs.start(sims)

        def streamed(topic):    # blank frames queued while a chain was slow still come back
            return sum(stamp_to_ns(m.stamp) >= streams_from for m in probe.got[topic])
        graph.spin_until(ok(lambda: all(streamed(f'{ns}/tactile/label') >= FRAMES
                                        for ns in SKINS)),
                         40.0, f'{FRAMES} labels per skin of its stream')
        graph.spin_for(0.5)
    finally:
        codes = procs.stop()
    # a failing node says why (its log, and a stack dump when its stop hung)
    logs = {spec.fqn: p.stderr.read().decode(errors='replace')[-4000:] for spec, p in procs.procs}
    for ns in SKINS:    # the blank frames and their labels are not the stream's
        for topic, stamp in ((f'{ns}/tactile/label', lambda m: m.stamp),
                             (f'{ns}/tactile/image', lambda m: m.header.stamp)):
            probe.got[topic] = [m for m in probe.got[topic]
                                if stamp_to_ns(stamp(m)) >= streams_from]
    assert_one_label_per_frame_in_its_own_namespace(probe.got)
    assert set(codes.values()) == {0}, (codes, {n: logs[n] for n, c in codes.items() if c != 0})


def label_a_blank_frame_in_each_skin(graph, probe, ok, period_s: float = 0.1) -> int:
    """Publish a blank frame into each skin until its label comes back, so every best-effort link
    of both chains is matched before their finite streams start (discovery of six processes can
    lag under load); returns the ROS time (ns) from which the streams' frames are stamped."""
    from tactile_common.ros.qos import PUBLISHER_QOS
    pubs = {ns: probe.create_publisher(Image, f'{ns}/tactile/image', PUBLISHER_QOS)
            for ns in SKINS}
    frame = Image(height=64, width=64, encoding='32FC1', step=256, data=bytes(64 * 64 * 4))
    frame.header.frame_id = 'tactile_skin'
    labelled = {ns: len(probe.got[f'{ns}/tactile/label']) for ns in SKINS}
    next_at = [0.0]

    def labelled_all():
        waiting = [ns for ns in SKINS if len(probe.got[f'{ns}/tactile/label']) == labelled[ns]]
        if waiting and time.monotonic() >= next_at[0]:
            frame.header.stamp = probe.get_clock().now().to_msg()
            for ns in waiting:
                pubs[ns].publish(frame)
            next_at[0] = time.monotonic() + period_s
        return not waiting
    graph.spin_until(ok(labelled_all), 40.0, 'a label of a blank frame from each skin')
    for pub in pubs.values():
        probe.destroy_publisher(pub)
    return probe.get_clock().now().nanoseconds


def runner(args, tmp_path):
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / 'log'))
    return subprocess.Popen(RUN_GRAPH + list(args), env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def wait_for_line(proc, text, timeout):
    """Read the runner's stderr until a line contains ``text``; return everything read."""
    seen = []
    deadline = time.monotonic() + timeout
    os.set_blocking(proc.stderr.fileno(), False)
    while time.monotonic() < deadline:
        chunk = proc.stderr.read()
        if chunk:
            seen.append(chunk)
            if text in ''.join(seen):
                return ''.join(seen)
        elif proc.poll() is not None:
            break
        time.sleep(0.1)
    pytest.fail(f'no {text!r} from the runner within {timeout} s:\n' + ''.join(seen))


@pytest.mark.parametrize('mode, sig', [((), signal.SIGINT), (('--processes',), signal.SIGTERM)])
def test_runner_stops_cleanly_on_a_signal(graph, model_file, tmp_path, mode, sig):
    labels = graph.probe({'/left/tactile/label': Header, '/right/tactile/label': Header}).got
    proc = runner(['two_skins', *mode, '-p', f'model_path:={model_file}', '-p',
                   'poses_per_object:=2'],
                  tmp_path)
    try:
        spin_until(graph.executor,
                   lambda: labels['/left/tactile/label'] and labels['/right/tactile/label'],
                   60.0, 'labels from both skins', alive=[proc])
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert 'Traceback' not in err and 'FATAL' not in err, err
    assert f'stopped ({signal.Signals(sig).name})' in err
    if mode:   # every node process has exited (none left behind)
        pids = [int(pid) for pid in re.findall(r'\(pid (\d+)\)', err)]
        assert len(pids) == 6, err
        assert not [pid for pid in pids if os.path.exists(f'/proc/{pid}')]


@pytest.mark.parametrize('mode', [(), ('--processes',)])
def test_runner_names_the_node_that_fails_to_start(tmp_path, mode):
    """No model_path for the classifiers: the run stops with the node's exit code (2), naming it."""
    proc = runner(['two_skins', *mode, '-p', 'poses_per_object:=1'], tmp_path)
    out, err = proc.communicate(timeout=90)
    assert proc.returncode == 2, err
    assert 'classifier_node (tactile_classify/classifier_node)' in err
    assert 'model_path' in err and 'stopping the graph' in err
    assert 'Traceback' not in err


@pytest.mark.pure
def test_params_file_writes_shared_values_without_yaml_aliases(tmp_path):
    """Two nodes given one list object: rcl refuses YAML aliases, so the file spells it twice."""
    import yaml

    from tactile_tools.run_graph import write_params_file
    shared = [1, 2, 3]
    graph = load_graph(find_graph('two_skins')).with_parameters({'perturbations': shared})
    text = open(write_params_file(graph.nodes, str(tmp_path))).read()
    assert '&' not in text and '*' not in text
    assert all(v['ros__parameters']['perturbations'] == shared
               for v in yaml.safe_load(text).values())


def test_runner_rejects_a_bad_graph_file_naming_it(tmp_path):
    bad = tmp_path / 'g.yaml'
    bad.write_text('nodes:\n  - {package: tactile_cs, executable: compresor_node}\n')
    proc = subprocess.run(RUN_GRAPH + [str(bad)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert f'{bad}: node 0: unknown executable tactile_cs/compresor_node' in proc.stderr
