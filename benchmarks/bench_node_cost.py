"""The cost of a message: CPU microseconds per message of every node kind at 1 kHz, beside the
science of the same frame, and where the rest goes.

Each scenario runs its nodes as separate processes (``python -m tactile_tools.run_graph --node``,
the way ``tactile run --processes`` and ``ros2 run`` start them) in the namespace ``/bench``:

- ``chain``: simulator (1 kHz) -> compressor (SBHE m = 64) -> classifier, and a viewer process
  (``tactile view``'s ROS source, :class:`tactile_tools.viewers.source.RosThread`);
- ``recovery``: simulator -> compressor -> recovery (FISTA; it takes what it can, queue depth 5);
- ``driver_images``: fake skin on a pty (64 x 64 float32 frames) -> serial driver -> compressor
  -> classifier;
- ``driver_measurements``: a compressing fake skin (y = Phi x, m = 64, on board) -> serial
  driver -> classifier: the large-skin deployment, no image ever crosses a process.

A node's CPU is utime + stime of its process (all threads, /proc/<pid>/stat), read each time
the node's /diagnostics report arrives, together with the report's counts; the cost is
(CPU at the last report in the window - CPU at the first) / (messages counted between them):
``published`` for the simulator, ``received`` for the others, the simulator's frames for the
viewer. The per-thread split (main thread, Fast DDS receive threads ``dds.shm.*``/``dds.udp.*``,
other Fast DDS threads, other threads) comes from /proc/<pid>/task. The science of the same
frame is timed during the run in a child process (median of timeit repeats): ``op.apply`` (SBHE
Phi x), ``DAGSVM.predict``, one warm-started recovery step, the frame decoder, the simulator's
precomputed-frame lookup, the viewer state's per-frame updates.

    .venv/bin/python benchmarks/bench_node_cost.py --seconds 20 \
        --out benchmarks/results/node_cost.json
    .venv/bin/python benchmarks/bench_node_cost.py --baseline main --rounds 2   # A/B, interleaved
    .venv/bin/python benchmarks/bench_node_cost.py --scenarios chain --profile 8  # + py-spy

``--baseline REF`` runs the same scenarios with the nodes of another commit (its ``src/`` put first
on PYTHONPATH of the node processes), alternating with this checkout round by round, and reports
the ratio per node. ``--profile S`` records each node process with ``py-spy record --native`` for
S seconds after the measuring window and stores the top functions and a split by category.
The machine's load average is stored before and after every run.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import timeit
from pathlib import Path

from tactile_common.ros.env import apply_ros_defaults

apply_ros_defaults()

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))     # benchlib
CLK_TCK = os.sysconf('SC_CLK_TCK')
NS = '/bench'
SCENARIOS = ('chain', 'recovery', 'driver_images', 'driver_measurements')
#: The node kinds each scenario measures: kind -> (node name, count used per message)
MEASURED = {
    'chain': {'simulator': ('simulator_node', 'published'),
              'compressor': ('compressor_node', 'received'),
              'classifier': ('classifier_node', 'received'),
              'viewer': ('viewer', 'simulator_node')},
    'recovery': {'recovery': ('recovery_node', 'received')},
    'driver_images': {'driver_images': ('serial_driver_node', 'received'),
                      'compressor_from_driver': ('compressor_node', 'received')},
    'driver_measurements': {'driver_measurements': ('serial_driver_node', 'received'),
                            'classifier_from_driver': ('classifier_node', 'received')},
}
ENTRIES = {
    'simulator_node': 'tactile_sim.nodes.simulator_node:SimulatorNode',
    'compressor_node': 'tactile_cs.nodes.compressor_node:CompressorNode',
    'classifier_node': 'tactile_classify.nodes.classifier_node:ClassifierNode',
    'recovery_node': 'tactile_cs.nodes.recovery_node:RecoveryNode',
    'serial_driver_node': 'tactile_driver.nodes.serial_driver_node:SerialDriverNode',
}
FAKE_OBJECTS = ('banana', 'cracker_box', 'racquetball', 'volleyball')


def _child_preexec():
    from tactile_tools.run_graph import _child_preexec as die_with_parent
    die_with_parent()


def log(text: str) -> None:
    print(f'[bench_node_cost] {text}', file=sys.stderr, flush=True)


def loadavg() -> str:
    return Path('/proc/loadavg').read_text().strip()


def cpu_model() -> str:
    for line in Path('/proc/cpuinfo').read_text().splitlines():
        if line.startswith('model name'):
            return line.split(':', 1)[1].strip()
    return platform.processor()


def git(*args, cwd=REPO) -> str:
    return subprocess.run(['git', *args], cwd=cwd, capture_output=True, text=True,
                          check=True).stdout.strip()


def proc_cpu(pid: int) -> float:
    """utime + stime of a process (all its threads), seconds."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def thread_cpu(pid: int) -> dict[str, float]:
    """CPU seconds by thread group: main, dds_rx (Fast DDS receive), dds_other, other."""
    out = collections.Counter()
    for task in Path(f'/proc/{pid}/task').iterdir():
        try:
            comm = (task / 'comm').read_text().strip()
            fields = (task / 'stat').read_text().rsplit(')', 1)[1].split()
        except OSError:
            continue
        cpu = (int(fields[11]) + int(fields[12])) / CLK_TCK
        if task.name == str(pid):
            group = 'main'
        elif comm.startswith(('dds.shm', 'dds.udp')):
            group = 'dds_rx'
        elif comm.startswith('dds.'):
            group = 'dds_other'
        else:
            group = 'other'
        out[group] += cpu
    return dict(out)


# ------------------------------------------------------------------------------------ variants

class Variant:
    """The code the node processes run: this checkout, or another commit's src/ on PYTHONPATH."""

    def __init__(self, name: str, ref: str | None, env: dict | None = None):
        self.name, self.ref, self.extra_env = name, ref, dict(env or {})
        self.dir: Path | None = None
        self.commit = git('rev-parse', '--short', ref or 'HEAD')
        if ref is not None:
            self.dir = Path(tempfile.mkdtemp(prefix=f'bench_base_{self.commit}_'))
            archive = subprocess.run(['git', 'archive', ref, 'src'], cwd=REPO, capture_output=True,
                                     check=True).stdout
            subprocess.run(['tar', '-x', '-C', str(self.dir)], input=archive, check=True)

    def env(self) -> dict:
        env = dict(os.environ)
        from tactile_common.ros.middleware import fastdds
        if env.get(fastdds.PROFILE_FILE_VARS[0]) == fastdds.PROFILE_PATH:
            # set by this process's ROS defaults: each variant's nodes decide for themselves
            del env[fastdds.PROFILE_FILE_VARS[0]]
        env.update(self.extra_env)
        if self.dir is not None:
            pkgs = sorted(p for p in (self.dir / 'src').iterdir() if (p / 'setup.py').exists())
            env['PYTHONPATH'] = os.pathsep.join([str(p) for p in pkgs]
                                                + [env.get('PYTHONPATH', '')]).rstrip(os.pathsep)
        return env

    def cleanup(self) -> None:
        if self.dir is not None:
            shutil.rmtree(self.dir, ignore_errors=True)


# ------------------------------------------------------------------------------------ science

def science_costs(setup, repeats: int = 7) -> dict[str, float]:
    """Median microseconds of the per-frame science of each node kind, on real frames."""
    import numpy as np

    from tactile_bringup.fake_device import simulate
    from tactile_classify.core.model_io import load_model
    from tactile_common.core.cdr import ImageWriter, header_bytes
    from tactile_cs.core.recovery import WaveletRecovery
    from tactile_cs.core.sbhe import make_operator
    from tactile_driver.core import frame as fmt
    from tactile_driver.core.timesync import DeviceClockMapper

    frames = simulate(FAKE_OBJECTS[:2], 64, poses_per_object=4, seed=0).images
    x = frames[len(frames) // 2]
    op = make_operator('sbhe', n=4096, m=setup.m, block_size=32, seed=setup.phi_seed)
    model = load_model(setup.model_path)[0]
    y = op.apply(x.reshape(-1))

    def us(fn, number):
        times = timeit.repeat(fn, number=number, repeat=repeats)
        return float(np.median(times)) / number * 1e6

    out = {'compressor': us(lambda: op.apply(x.reshape(-1)), 2000),
           'classifier': us(lambda: model.predict(y[None]), 2000)}
    lookup = list(range(len(frames)))
    out['simulator'] = us(lambda: lookup[len(lookup) // 3], 20000)
    rec = WaveletRecovery(op, shape=(64, 64), noise_sigma=0.001, max_iter=300)
    ys = [op.apply(f.reshape(-1)) for f in frames]
    state = {'k': 0, 'prev': None}

    def step():
        k = state['k'] = (state['k'] + 1) % len(ys)
        state['prev'] = rec.recover(ys[k], x0=state['prev'])
    out['recovery'] = us(step, 5)
    for kind, ptype, data in (('driver_images', fmt.IMAGE_F32, x),
                              ('driver_measurements', fmt.MEASUREMENTS_F32, y)):
        wire = fmt.encode_frame(ptype, 1, 10**9, data)
        dec, clock = fmt.FrameDecoder(), DeviceClockMapper(10.0)

        def decode(dec=dec, clock=clock, wire=wire):
            got = dec.feed(wire)
            clock.update_many([f.device_time_ns for f in got], time.monotonic_ns())
        out[kind] = us(decode, 2000)
    out['compressor_from_driver'] = out['compressor']
    out['classifier_from_driver'] = out['classifier']
    from tactile_tools.viewers.core import ViewerState
    st = ViewerState()
    image = ImageWriter('bench/tactile_skin', 64, 64).serialize(x, 1, 2)
    label = header_bytes(1, 2, 'banana')

    def view():
        st.on_label('pred', label, 3)
        st.on_label('truth', label, 3)
        st.on_stream('image', image, 3)
    out['viewer'] = us(view, 2000)
    return out


# ------------------------------------------------------------------------------------ scenario

class Watch:
    """/diagnostics of the scenario's nodes: at each report, the node's counts and its
    process's CPU (total and per thread group)."""

    def __init__(self, pids: dict[str, int], extra: dict[str, str]):
        self.pids = pids            # node name -> pid
        self.extra = extra          # process name -> node whose report also samples it
        self.samples: dict[str, list] = collections.defaultdict(list)
        self.lock = threading.Lock()

    def on_diagnostics(self, msg) -> None:
        now = time.monotonic()
        for status in msg.status:
            name = status.name.split(': ')[0].rsplit('/', 1)[-1]
            if name not in self.pids:
                continue
            counts = {v.key: v.value for v in status.values}
            for proc in [name] + [p for p, n in self.extra.items() if n == name]:
                try:
                    sample = (now, proc_cpu(self.pids[proc]), thread_cpu(self.pids[proc]), counts)
                except OSError:
                    continue
                with self.lock:
                    self.samples[proc].append(sample)


def cost(samples, count_key: str, t0: float, t1: float) -> dict | None:
    """CPU per message between the first and last sample inside ``[t0, t1]``."""
    inside = [s for s in samples if t0 <= s[0] <= t1]
    if len(inside) < 2:
        return None
    (ta, ca, tha, na), (tb, cb, thb, nb) = inside[0], inside[-1]
    n = int(nb.get(count_key, 0)) - int(na.get(count_key, 0))
    if n <= 0:
        return None
    return {'cpu_us_per_msg': 1e6 * (cb - ca) / n, 'messages': n, 'window_s': tb - ta,
            'rate_hz': n / (tb - ta), 'cpu_percent': 100.0 * (cb - ca) / (tb - ta),
            'threads_us_per_msg': {g: 1e6 * (thb.get(g, 0.0) - tha.get(g, 0.0)) / n
                                   for g in sorted(set(tha) | set(thb))},
            'published_per_msg': ((int(nb.get('published', 0)) - int(na.get('published', 0))) / n),
            'dropped': int(nb.get('dropped', 0)) - int(na.get('dropped', 0))}


def node_specs(scenario: str, setup, rate: float, port: str | None):
    from tactile_tools.core.graph import NodeSpec
    sim = {'rate_hz': float(rate), 'perturbations': setup.test_perturbations[:8],
           'objects': list(FAKE_OBJECTS), 'seed': 1}
    comp = {'m': setup.m, 'seed': setup.phi_seed}
    clf = {'model_path': str(setup.model_path)}
    nodes = {
        'chain': [('compressor_node', comp), ('classifier_node', clf), ('simulator_node', sim)],
        'recovery': [('compressor_node', comp), ('recovery_node', {}), ('simulator_node', sim)],
        'driver_images': [('compressor_node', comp), ('classifier_node', clf),
                          ('serial_driver_node', {'port': port})],
        'driver_measurements': [('classifier_node', clf), ('serial_driver_node', {'port': port})],
    }[scenario]
    return [NodeSpec(entry=ENTRIES[name], name=name, namespace=NS, parameters=params)
            for name, params in nodes]


def run_scenario(scenario: str, variant: Variant, setup, args, science_fn) -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile

    from tactile_tools.run_graph import write_params_file

    workdir = Path(tempfile.mkdtemp(prefix=f'bench_node_cost_{scenario}_'))
    env = variant.env()
    logf = open(workdir / "processes.log", "w")  # noqa: SIM115 - closed in the finally below
    procs: dict[str, subprocess.Popen] = {}
    before = loadavg()
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bench_node_cost', context=context, enable_rosout=False,
                             start_parameter_services=False)
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    watch = None
    try:
        port = None
        if scenario.startswith('driver'):
            port = str(workdir / 'skin')
            cmd = [sys.executable, '-m', 'tactile_bringup.fake_device', '--pty', '--link', port,
                   '--rate', str(args.rate), '--objects', *FAKE_OBJECTS, '--poses-per-object', '5']
            if scenario == 'driver_measurements':
                cmd += ['--measurements', str(setup.m), '--phi-seed', str(setup.phi_seed)]
            procs['fake_device'] = subprocess.Popen(
                cmd, env=env, stdout=logf, stderr=logf,
                start_new_session=True, preexec_fn=_child_preexec)  # noqa: PLW1509
            deadline = time.monotonic() + 60
            while not os.path.exists(port):
                if time.monotonic() > deadline or procs['fake_device'].poll() is not None:
                    raise RuntimeError(f'the fake device did not start (log: {logf.name})')
                time.sleep(0.1)
        specs = node_specs(scenario, setup, args.rate, port)
        params = write_params_file(specs, workdir)
        for spec in specs:
            procs[spec.name] = subprocess.Popen(
                [sys.executable, '-m', 'tactile_tools.run_graph', '--node', spec.entry,
                 *spec.ros_args(params)], env=env, stdout=logf, stderr=logf,
                start_new_session=True, preexec_fn=_child_preexec)  # noqa: PLW1509
        if scenario == 'chain':
            procs['viewer'] = subprocess.Popen(
                [sys.executable, str(Path(__file__).resolve()), '--viewer-child',
                 '--ros-args', '-r', f'__ns:={NS}'], env=env, stdout=logf, stderr=logf,
                start_new_session=True, preexec_fn=_child_preexec)  # noqa: PLW1509
        extra = {'viewer': 'simulator_node'} if scenario == 'chain' else {}
        watch = Watch({n: p.pid for n, p in procs.items()}, extra)
        node.create_subscription(DiagnosticArray, '/diagnostics', watch.on_diagnostics,
                                 QoSProfile(depth=100))
        measured = MEASURED[scenario]
        first = [name for name, _ in measured.values() if name in ENTRIES]

        def flowing():
            for name in first:
                key = 'published' if name == 'simulator_node' else 'received'
                got = watch.samples.get(name)
                if not got or int(got[-1][3].get(key, 0)) < args.rate:
                    return False
            return True
        deadline = time.monotonic() + 120
        while not flowing():
            for name, p in procs.items():
                if p.poll() is not None:
                    raise RuntimeError(f'{name} exited with {p.returncode} (log: {logf.name})')
            if time.monotonic() > deadline:
                raise RuntimeError(f'no messages flowed within 120 s (log: {logf.name})')
            executor.spin_once(timeout_sec=0.1)
        t0 = time.monotonic() + args.warmup
        t1 = t0 + args.seconds
        science, science_proc = None, None
        while time.monotonic() < t1 + 1.5 or (science_proc and science_proc.poll() is None):
            executor.spin_once(timeout_sec=0.1)
            if science_proc is None and time.monotonic() > t0 + 1.0:
                science_proc = science_fn()     # timed while the graph streams, in a child
            for name, p in procs.items():
                if p.poll() is not None:
                    raise RuntimeError(f'{name} exited with {p.returncode} (log: {logf.name})')
        if science_proc is not None:
            out, _ = science_proc.communicate()
            ok = science_proc.returncode == 0
            science = json.loads(out.strip().splitlines()[-1]) if ok else {}
        profile = {}
        if args.profile > 0:
            profile = profile_processes({k: procs[MEASURED[scenario][k][0]].pid
                                         for k in measured}, args.profile, workdir)
        result = {'scenario': scenario, 'variant': variant.name, 'commit': variant.commit,
                  'loadavg_before': before, 'nodes': {}}
        for kind, (name, key) in measured.items():
            samples = watch.samples.get(name, [])
            if name == 'viewer':
                c = cost(samples, 'published', t0, t1)
            else:
                c = cost(samples, key, t0, t1)
            if c is None:
                result['nodes'][kind] = {'error': 'no reports in the window'}
                continue
            sci = (science or {}).get(kind)
            c['science_us'] = sci
            c['ratio_to_science'] = c['cpu_us_per_msg'] / sci if sci else None
            if kind in profile:
                c['profile'] = profile[kind]
            result['nodes'][kind] = c
        return result
    finally:
        for p in procs.values():
            if p.poll() is None:
                try:
                    os.killpg(p.pid, 2)
                except ProcessLookupError:
                    pass
        for p in procs.values():
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, 9)
                p.wait()
        executor.remove_node(node)
        node.destroy_node()
        context.try_shutdown()
        logf.close()
        shutil.rmtree(workdir, ignore_errors=True)


# ------------------------------------------------------------------------------------ profile

CATEGORIES = (   # first match from the leaf up wins
    ('science', ('sbhe.py', 'dagsvm.py', 'recovery.py', 'wavelets.py', 'pywt', 'fista')),
    ('deserialise', ('deserialize', 'convert_to_py', 'from_py')),
    ('conversion/validation', ('conversions.py', 'cdr.py', 'wire.py', 'numpy')),
    ('publish', ('publish', 'rmw_publish', 'DataWriter', 'write')),
    ('take', ('take_message', 'rcl_take', '_take', 'take')),
    ('serial read + decode', ('serialposix', 'frame.py', 'timesync.py')),
    ('bookkeeping', ('diagnostics.py', 'topics.py', 'rclpy_events.py', 'InputMonitor')),
    ('executor', ('EventsExecutor', 'executors.py', 'spin', 'events_queue', 'timers_manager')),
)


def profile_processes(pids: dict[str, int], seconds: float, workdir: Path) -> dict:
    """``py-spy record --native`` of each process at once; per kind: the top self-time
    functions and the share of samples per category."""
    spy = shutil.which('py-spy') or str(Path(sys.executable).parent / 'py-spy')
    jobs = {}
    for kind, pid in pids.items():
        out = workdir / f'{kind}.txt'
        jobs[kind] = (out, subprocess.Popen(
            [spy, 'record', '--native', '--nonblocking', '-p', str(pid), '-d', str(int(seconds)),
             '-r', '250', '-f', 'raw', '-o', str(out)], stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL))
    result = {}
    for kind, (out, job) in jobs.items():
        job.wait()
        if out.exists():
            result[kind] = summarise_profile(out.read_text())
    return result


def summarise_profile(collapsed: str, top: int = 10) -> dict:
    total, leaf, cats = 0, collections.Counter(), collections.Counter()
    for line in collapsed.splitlines():
        stack, _, n = line.rpartition(' ')
        if not stack or not n.isdigit():
            continue
        n = int(n)
        frames = stack.split(';')
        if frames[-1].startswith(('pthread_cond_', 'epoll_wait', '__futex', 'sem_clockwait',
                                  'select', 'poll ', '__GI___poll')):
            continue                       # waiting, not working
        total += n
        leaf[frames[-1][:120]] += n
        for frame in reversed(frames):
            cat = next((c for c, keys in CATEGORIES if any(k in frame for k in keys)), None)
            if cat:
                cats[cat] += n
                break
        else:
            cats['other (Python/native)'] += n
    if not total:
        return {'samples': 0}
    return {'samples': total,
            'categories': {c: round(100.0 * n / total, 1) for c, n in cats.most_common()},
            'top_self': [[f, round(100.0 * n / total, 1)] for f, n in leaf.most_common(top)]}


# ------------------------------------------------------------------------------------ viewer

def viewer_child(argv) -> int:
    """The viewers' ROS source alone (no web server): RosThread drains at 100 Hz until SIGINT."""
    import signal

    from tactile_tools.viewers.core import ViewerState
    from tactile_tools.viewers.source import RosThread
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    ros = RosThread(ViewerState(), argv)
    ros.start()
    stop.wait()
    ros.stop()
    return 0


# ------------------------------------------------------------------------------------ main

def summarise(runs: list[dict]) -> dict:
    import statistics
    out: dict[str, dict] = {}
    by = collections.defaultdict(lambda: collections.defaultdict(list))
    for r in runs:
        for kind, c in r['nodes'].items():
            if 'cpu_us_per_msg' in c:
                by[kind][r['variant']].append(c)
    for kind, variants in by.items():
        entry = {}
        for v, cs in variants.items():
            entry[v] = {'cpu_us_per_msg': [round(c['cpu_us_per_msg'], 1) for c in cs],
                        'median_us': round(statistics.median(c['cpu_us_per_msg'] for c in cs), 1),
                        'science_us': round(statistics.median(c['science_us'] for c in cs
                                                              if c['science_us']), 2)
                        if any(c['science_us'] for c in cs) else None}
        if 'current' in variants and 'baseline' in variants:
            pairs = list(zip(variants['current'], variants['baseline'], strict=False))
            entry['ratio_current_to_baseline'] = [
                round(a['cpu_us_per_msg'] / b['cpu_us_per_msg'], 3) for a, b in pairs]
        out[kind] = entry
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    import signal
    signal.signal(signal.SIGTERM, signal.default_int_handler)   # SIGTERM cleans up like Ctrl-C
    if argv[:1] == ['--viewer-child']:
        return viewer_child(argv[1:])
    if argv[:1] == ['--science-child']:   # model path, m, Phi seed -> one JSON line on stdout
        from types import SimpleNamespace
        setup = SimpleNamespace(model_path=Path(argv[1]), m=int(argv[2]), phi_seed=int(argv[3]))
        print(json.dumps(science_costs(setup)), flush=True)
        return 0
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--seconds', type=float, default=20.0, help='measuring window per scenario (20)')
    p.add_argument('--warmup', type=float, default=3.0,
                   help='seconds of flow before the window (3)')
    p.add_argument('--rate', type=float, default=1000.0, help='frames per second (1000)')
    p.add_argument('--scenarios', nargs='+', default=list(SCENARIOS), choices=SCENARIOS)
    p.add_argument('--baseline', default=None, metavar='REF',
                   help='also run the nodes of this commit, alternating, and report ratios')
    p.add_argument('--baseline-env', nargs='+', default=[], metavar='KEY=VALUE',
                   help='environment of the baseline variant (e.g. --baseline HEAD '
                        '--baseline-env TACTILE_FASTDDS_PROFILE=off: an A/B of one setting)')
    p.add_argument('--current-env', nargs='+', default=[], metavar='KEY=VALUE',
                   help='environment of the current variant')
    p.add_argument('--rounds', type=int, default=1, help='rounds (each runs every variant once)')
    p.add_argument('--profile', type=float, default=0.0, metavar='S',
                   help='after each window, py-spy --native every measured node for S seconds')
    p.add_argument('--cache-dir', type=Path, default=None, help="the demo's dataset/model cache")
    p.add_argument('--out', default=None, metavar='JSON',
                   help='append this run to a results file (the docs quote '
                        'benchmarks/results/node_cost.json)')
    args = p.parse_args(argv)

    from benchlib import Recorder
    rec = Recorder('bench_node_cost', args)    # commit, date, CPU, load before/after, arguments
    from tactile_bringup import demo
    demo_argv = ['--quiet'] + (['--cache-dir', str(args.cache_dir)] if args.cache_dir else [])
    setup = demo.prepare(demo.parse_args(demo_argv), log)
    def env_of(pairs):
        return dict(kv.split('=', 1) for kv in pairs)
    variants = [Variant('current', None, env_of(args.current_env))]
    if args.baseline:
        variants.append(Variant('baseline', args.baseline, env_of(args.baseline_env)))
    def science_fn():
        return subprocess.Popen([sys.executable, str(Path(__file__).resolve()), '--science-child',
                                 str(setup.model_path), str(setup.m), str(setup.phi_seed)],
                                stdout=subprocess.PIPE, text=True)
    started = loadavg()
    runs = []
    try:
        for r in range(args.rounds):
            order = variants if r % 2 == 0 else variants[::-1]
            for scenario in args.scenarios:
                for variant in order:
                    log(f'round {r + 1}/{args.rounds}: {scenario} with {variant.name} '
                        f'({variant.commit}); load {loadavg()}')
                    res = run_scenario(scenario, variant, setup, args, science_fn)
                    res['round'] = r + 1
                    res['loadavg_after'] = loadavg()
                    runs.append(res)
                    for kind, c in res['nodes'].items():
                        if 'cpu_us_per_msg' not in c:
                            log(f'  {kind}: {c}')
                            continue
                        th = ', '.join(f'{g} {v:.0f}' for g, v in c['threads_us_per_msg'].items())
                        sci = f"{c['science_us']:.1f}" if c['science_us'] else '-'
                        print(f"{scenario:20s} {variant.name:8s} {kind:24s} "
                              f"{c['cpu_us_per_msg']:7.1f} us/msg (science {sci} us; threads "
                              f"{th}) at {c['rate_hz']:.0f} Hz, {c['cpu_percent']:.0f}% CPU; "
                              f"load {res['loadavg_before']}", flush=True)
    finally:
        for v in variants:
            v.cleanup()
    summary = summarise(runs)
    for kind, entry in summary.items():
        print(f'{kind:24s} ' + '; '.join(f'{v}: median {e["median_us"]} us/msg (science '
                                          f'{e["science_us"]})' for v, e in entry.items()
                                          if isinstance(e, dict))
              + (f"; current/baseline {entry['ratio_current_to_baseline']}"
                 if 'ratio_current_to_baseline' in entry else ''))
    rec.save({'rate_hz': args.rate, 'seconds': args.seconds, 'loadavg_at_start': started,
              'variants': {v.name: {'commit': v.commit, 'env': v.extra_env} for v in variants},
              'summary': summary, 'runs': runs})
    return 0


if __name__ == '__main__':
    sys.exit(main())
