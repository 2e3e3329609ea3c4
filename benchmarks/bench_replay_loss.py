"""Replay a dataset bag into compressor_node -> classifier_node (separate processes) and count.

    .venv/bin/python benchmarks/bench_replay_loss.py --bag data/icra17_dataset [--lossy] \
        [--out benchmarks/results/bench_replay_loss.json]

Default (lossless mode): ``replay --rate 0`` with both nodes started ``-p reliable_input:=true``;
the claim under test is that N image frames give exactly N measurements (the compressor's
``published``) and N labels (the classifier's ``published``), read from their /diagnostics.
``--lossy``: the nodes keep their default best-effort inputs; the numbers show what replay now
reports instead of losing silently. Prints replay's own report, the nodes' counts, timings and
/proc/loadavg. Exit 0 iff the lossless run delivered every frame.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tactile_common.ros.env import apply_ros_defaults

from benchlib import Recorder, add_out_argument

apply_ros_defaults()
BIN = Path(sys.executable).parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from soak import train_model  # noqa: E402  (the soak's small compressed DAGSVM)


def node_counts(node, executor, names, timeout_s=15.0, settle_s=3.0):
    """{node fqn: {key: value}} from /diagnostics once every node's counts stopped changing."""
    from diagnostic_msgs.msg import DiagnosticArray

    latest = {}

    def on_diag(msg):
        for s in msg.status:
            fqn = s.name.rpartition(': ')[0]
            if fqn in names:
                latest[fqn] = ({kv.key: kv.value for kv in s.values}, time.monotonic())
    sub = node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 100)
    deadline, last, stable_since = time.monotonic() + timeout_s, None, time.monotonic()
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
        snap = {f: v[0].get('published') for f, v in latest.items()}
        if snap != last:
            last, stable_since = snap, time.monotonic()
        elif len(snap) == len(names) and time.monotonic() - stable_since > settle_s:
            break
    node.destroy_subscription(sub)
    return {f: v[0] for f, v in latest.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--bag', type=Path, required=True, help='dataset bag with /dataset/r64/image')
    ap.add_argument('--lossy', action='store_true',
                    help='best-effort node inputs (the default QoS)')
    add_out_argument(ap, 'bench_replay_loss')
    args = ap.parse_args(argv)

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    tmp = Path(tempfile.mkdtemp(prefix='bench_replay_'))
    model = train_model(tmp / 'model', None, 64, 0, 5)
    reliable = 'false' if args.lossy else 'true'
    env = dict(os.environ, ROS_LOG_DIR=str(tmp / 'log'))
    procs = [subprocess.Popen([str(BIN / 'compressor_node'), '--ros-args', '-p',
                               f'reliable_input:={reliable}'],
                              env=env),
             subprocess.Popen([str(BIN / 'classifier_node'), '--ros-args', '-p',
                               f'model_path:={model}',
                               '-p', f'reliable_input:={reliable}'], env=env)]
    rclpy.init()
    node = rclpy.create_node('bench_replay_loss')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    result = {'mode': 'lossy' if args.lossy else 'lossless',
              'loadavg_before': open('/proc/loadavg').read().strip()}
    try:
        deadline = time.monotonic() + 60
        while not (node.count_subscribers('/tactile/image')
                   and node.count_subscribers('/tactile/measurements')
                   and node.count_publishers('/tactile/label')):
            assert time.monotonic() < deadline, 'nodes did not come up'
            assert all(p.poll() is None for p in procs), 'a node exited'
            executor.spin_once(timeout_sec=0.1)
        time.sleep(1.0)   # the classifier subscribes measurements once it accepted the spec
        t0 = time.monotonic()
        play = subprocess.run([str(BIN / 'tactile'), 'replay', str(args.bag), '--rate', '0',
                               '--topics', '/dataset/r64/image',
                               '--remap', '/dataset/r64/image:=/tactile/image'],
                              env=env, capture_output=True, text=True, timeout=600)
        result['replay_s'] = time.monotonic() - t0
        result['replay_rc'] = play.returncode
        result['replay_stderr'] = play.stderr.strip().splitlines()
        counts = node_counts(node, executor, {'/compressor_node', '/classifier_node'})
        comp, clf = counts.get('/compressor_node', {}), counts.get('/classifier_node', {})
        result.update(images_in_bag=None, compressor_received=int(comp.get('received', -1)),
                      measurements=int(comp.get('published', -1)),
                      compressor_lost=int(comp.get('lost', -1)),
                      classifier_received=int(clf.get('received', -1)),
                      labels=int(clf.get('published', -1)),
                      classifier_lost=int(clf.get('lost', -1)))
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(timeout=20)
        result['node_rcs'] = [p.returncode for p in procs]
        result['loadavg_after'] = open('/proc/loadavg').read().strip()
        node.destroy_node()
        rclpy.try_shutdown()
    import yaml
    meta = yaml.safe_load((args.bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    result['images_in_bag'] = next(t['message_count'] for t in meta['topics_with_message_count']
                                   if t['topic_metadata']['name'] == '/dataset/r64/image')
    print(json.dumps(result, indent=2))
    Recorder('bench_replay_loss', args).save(result)
    ok = (result['replay_rc'] == 0
          and result['measurements'] == result['labels'] == result['images_in_bag'])
    return 0 if (ok or args.lossy) else 1


if __name__ == '__main__':
    sys.exit(main())
