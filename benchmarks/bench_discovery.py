"""What the Fast DDS profile's 0.25 s announcement period buys and costs: how long a new
participant takes to discover a graph, and the CPU of idle participants.

Two profiles, alternated in every round so both see the same machine load: the stack's profile
(``tactile_common/ros/middleware/fastdds_profile.xml``) and the same file without its
``<builtin>`` section (Fast DDS's default announcement period, 3 s) as the baseline.

- **discovery**: ``--participants`` idle rclpy nodes run; a new process creates one node and
  polls the graph until every endpoint of the others is seen (the count of endpoints is taken
  first, from a process that waited 5 s). Time from its node's creation to the last endpoint.
- **idle CPU**: the same idle participants' utime + stime over ``--seconds`` (after 5 s of
  start-up), per participant.

    .venv/bin/python benchmarks/bench_discovery.py --rounds 2 \\
        --out benchmarks/results/discovery.json
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from tactile_common.ros.middleware.fastdds import PROFILE_PATH  # noqa: E402

from benchlib import Recorder, add_out_argument  # noqa: E402

CLK_TCK = os.sysconf('SC_CLK_TCK')
#: an idle node until its lifetime ends or SIGTERM / SIGINT (rclpy's handlers shut its context)
IDLE_NODE = '''
import sys, time, rclpy
rclpy.init()
node = rclpy.create_node(sys.argv[1])
end = time.monotonic() + float(sys.argv[2])
try:
    while rclpy.ok() and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.5)
except Exception:
    pass
'''
#: prints the seconds from its node's creation until it has seen ``argv[1]`` endpoints of the idle
#: nodes (or, with argv[1] = 0, the count it sees after argv[2] seconds)
PROBE = '''
import sys, time, rclpy
rclpy.init()
node = rclpy.create_node('discovery_probe', enable_rosout=False, start_parameter_services=False)
want, wait = int(sys.argv[1]), float(sys.argv[2])
t0 = time.monotonic()
def others():
    gids = set()
    for name, _ in node.get_topic_names_and_types(no_demangle=True):
        for get in (node.get_publishers_info_by_topic, node.get_subscriptions_info_by_topic):
            gids.update(bytes(i.endpoint_gid) for i in get(name, no_mangle=True)
                        if i.node_name.startswith('idle_'))
    return gids
while time.monotonic() - t0 < wait:
    rclpy.spin_once(node, timeout_sec=0.005)
    if want and len(others()) >= want:
        break
print(f'{time.monotonic() - t0:.4f} {len(others())}')
'''


def baseline_profile(directory: Path) -> Path:
    """The stack's profile without its ``<builtin>`` section: Fast DDS's announcement period."""
    text = Path(PROFILE_PATH).read_text()
    stripped = re.sub(r'\s*<!--(?:(?!-->).)*?announces?(?:(?!-->).)*?-->\s*<builtin>.*?</builtin>',
                      '', text, flags=re.S)
    if stripped == text or '<builtin>' in stripped:
        raise SystemExit('bench_discovery: could not take the <builtin> section out of '
                         f'{PROFILE_PATH}')
    path = directory / 'baseline_profile.xml'
    path.write_text(stripped)
    return path


def env_with(profile: Path) -> dict:
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profile)
    return env


def cpu_ticks(pid: int) -> int:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return int(fields[11]) + int(fields[12])


def probe(env: dict, want: int, wait_s: float) -> tuple[float, int]:
    out = subprocess.run([sys.executable, '-c', PROBE, str(want), str(wait_s)], env=env,
                         capture_output=True, text=True, timeout=wait_s + 60, check=True).stdout
    seconds, seen = out.split()
    return float(seconds), int(seen)


def one_round(profile: Path, args) -> dict:
    env = env_with(profile)
    life = 5.0 + args.seconds + args.probes * 12.0 + 30.0
    nodes = [subprocess.Popen([sys.executable, '-c', IDLE_NODE, f'idle_{i}', str(life)], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
             for i in range(args.participants)]
    try:
        time.sleep(5.0)                   # start-up and mutual discovery of the idle nodes
        t0 = [cpu_ticks(p.pid) for p in nodes]
        time.sleep(args.seconds)
        t1 = [cpu_ticks(p.pid) for p in nodes]
        cpu_pct = [100.0 * (b - a) / CLK_TCK / args.seconds for a, b in zip(t0, t1, strict=True)]
        _, endpoints = probe(env, 0, 5.0)
        times = []
        for _ in range(args.probes):
            seconds, seen = probe(env, endpoints, 10.0)
            times.append(seconds if seen >= endpoints else float('nan'))
    finally:
        for p in nodes:
            p.terminate()
        for p in nodes:
            p.wait(timeout=30)
    return {'idle_cpu_percent_per_participant': statistics.mean(cpu_pct),
            'endpoints': endpoints, 'discovery_s': times}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--participants', type=int, default=12,
                    help='idle participants (default 12: four skins of three node processes)')
    ap.add_argument('--seconds', type=float, default=15.0, help='CPU window (default 15 s)')
    ap.add_argument('--probes', type=int, default=8, help='discoveries timed per round')
    ap.add_argument('--rounds', type=int, default=2, help='rounds of both profiles (default 2)')
    add_out_argument(ap, 'discovery')
    args = ap.parse_args(argv)
    if 'ROS_DOMAIN_ID' not in os.environ:
        ap.error('set a private ROS_DOMAIN_ID (and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)')
    rec = Recorder('bench_discovery', args)
    with tempfile.TemporaryDirectory() as tmp:
        profiles = {'stack profile (0.25 s announcements)': Path(PROFILE_PATH),
                    'baseline (Fast DDS default, 3 s)': baseline_profile(Path(tmp))}
        rounds = {name: [] for name in profiles}
        for r in range(args.rounds):
            for name, path in profiles.items():
                rounds[name].append(one_round(path, args))
                got = rounds[name][-1]
                print(f'round {r + 1}, {name}: idle CPU '
                      f'{got["idle_cpu_percent_per_participant"]:.2f} % per participant, '
                      f'discovery median {statistics.median(got["discovery_s"]):.2f} s',
                      file=sys.stderr)
    numbers = {}
    for name, rs in rounds.items():
        times = [t for r in rs for t in r['discovery_s']]
        numbers[name] = {
            'idle_cpu_percent_per_participant': [r['idle_cpu_percent_per_participant']
                                                 for r in rs],
            'discovery_median_s': statistics.median(times), 'discovery_max_s': max(times),
            'discovery_s': times, 'endpoints': [r['endpoints'] for r in rs]}
    rec.save(numbers)
    print(f'{args.participants} idle participants; {"":34} discovery median / max   idle CPU '
          'per participant')
    for name, n in numbers.items():
        cpu = ', '.join(f'{c:.2f}' for c in n['idle_cpu_percent_per_participant'])
        print(f'{name:<40} {n["discovery_median_s"]:6.2f} / {n["discovery_max_s"]:.2f} s   '
              f'{cpu} %')
    return 0


if __name__ == '__main__':
    sys.exit(main())
