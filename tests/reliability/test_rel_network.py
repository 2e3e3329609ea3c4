"""Reliability: every rclpy entry point keeps DDS discovery on localhost unless the user chose.

Each node executable and each ``tactile`` verb is run in a subprocess through a tiny wrapper that
replaces ``rclpy.init`` (and ``Context.init``) by a function printing the effective
``ROS_AUTOMATIC_DISCOVERY_RANGE`` and exiting at once, so no DDS participant is ever created -- in
particular never with SUBNET.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from importlib.metadata import distribution
from pathlib import Path

import pytest

from helpers.repo import PACKAGES

pytestmark = pytest.mark.processes

PY = sys.executable
WRAPPER = textwrap.dedent('''
    import os, sys
    import rclpy, rclpy.context

    def fake_init(*args, **kwargs):
        value = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '<unset>')
        sys.stdout.write('EFFECTIVE_RANGE=' + value + '\\n')
        sys.stdout.flush()
        os._exit(0)

    rclpy.init = fake_init
    rclpy.context.Context.init = fake_init
    from importlib.metadata import entry_points
    name = sys.argv[1]
    eps = [e for e in entry_points(group='console_scripts') if e.name == name]
    if eps:                                   # a node executable
        main = eps[0].load()
    else:                                     # a verb of the one user command
        from tactile_tools.cli.main import main as tactile
        verb_args = [name] + sys.argv[2:]
        main = lambda: tactile(verb_args)
    if name == 'demo':  # skip dataset simulation + training: straight to the graph start-up
        import tactile_bringup.demo as demo
        from pathlib import Path
        demo.prepare = lambda args, log: demo.DemoSetup(Path('unused.json'), [0], 0, 64)
    sys.argv = [name] + sys.argv[2:]
    sys.exit(main())
''')

#: tactile verbs that never start rclpy (pure offline tools)
OFFLINE = {'generate', 'train', 'reproduce'}


def _console_scripts() -> dict[str, str]:
    """name -> 'module:function' of the code it runs (through a stop_signals.console_entry, for the
    node executables)."""
    out = {}
    for dist in PACKAGES:
        for ep in distribution(dist).entry_points:
            if ep.group == 'console_scripts':
                out[ep.name] = getattr(ep.load(), 'target', ep.value)
    return out


@pytest.fixture(scope='module')
def tiny_bag(tmp_path_factory):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    path = tmp_path_factory.mktemp('netbag') / 'bag'
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection('/x', 'std_msgs/msg/String', typestore=ts)
        w.write(c, 1,
                ts.serialize_cdr(ts.types['std_msgs/msg/String'](data='hi'), 'std_msgs/msg/String'))
    return path


def _args(name, tmp_path, bag):
    return {'record': ['-o', str(tmp_path / 'rec'), '--topics', '/x'],
            'replay': [str(bag)],
            'inspect': ['list'],
            'view': ['--web', '--port', '0'],
            'run': ['demo', '-p', 'model_path:=unused.json'],
            'tare': ['--timeout', '1'],
            'demo': ['--quiet', '--cache-dir', str(tmp_path / 'cache')]}.get(name, [])


RCLPY_SCRIPTS = ['simulator_node', 'compressor_node', 'recovery_node', 'classifier_node',
                 'serial_driver_node', 'record',
                 'replay', 'inspect', 'demo', 'view', 'run', 'tare']


@pytest.mark.pure
def test_the_checked_list_covers_every_rclpy_console_script_and_verb():
    from tactile_tools.plugins import verbs
    scripts = _console_scripts()
    assert scripts.pop('tactile') == 'tactile_tools.cli.main:console_main'
    scripts.update({verb: target for verb, (target, _) in verbs().items()})
    root = Path(__file__).resolve().parents[2] / 'src'
    uses_rclpy = set()
    for name, target in scripts.items():
        module = target.split(':')[0]
        pkg = module.split('.')[0]
        src = (root / pkg / Path(*module.split('.'))).with_suffix('.py').read_text()
        if 'rclpy' in src:
            uses_rclpy.add(name)
    unchecked = uses_rclpy - OFFLINE - set(RCLPY_SCRIPTS)
    assert not unchecked, f'unchecked rclpy entry points: {unchecked}'
    assert set(RCLPY_SCRIPTS) <= set(scripts)


def _start(name, env_value, tmp_path, bag):
    env = {k: v for k, v in os.environ.items() if k != 'ROS_AUTOMATIC_DISCOVERY_RANGE'}
    if env_value is not None:
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = env_value
    env.setdefault('ROS_LOG_DIR', str(tmp_path / 'roslog'))
    work = tmp_path / f'{name}_{env_value}'
    work.mkdir()
    script = work / 'wrap.py'
    script.write_text(WRAPPER)
    return subprocess.Popen([PY, str(script), name] + _args(name, work, bag), env=env, cwd=work,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.fixture(scope='module')
def effective(tmp_path_factory, tiny_bag):
    """All (entry point, user value) runs in parallel: {(name, value): (effective value | None,
    log)}."""
    tmp = tmp_path_factory.mktemp('net')
    procs = {(n, v): _start(n, v, tmp, tiny_bag) for n in RCLPY_SCRIPTS for v in (None, 'SUBNET')}
    out = {}
    try:
        for key, proc in procs.items():
            stdout, stderr = proc.communicate(timeout=120)
            lines = [ln for ln in stdout.splitlines() if ln.startswith('EFFECTIVE_RANGE=')]
            out[key] = (lines[0].split('=', 1)[1] if lines else None,
                        f'rc {proc.returncode}\n{stdout[-1500:]}\n{stderr[-3000:]}')
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return out


@pytest.mark.timeout(300)
@pytest.mark.parametrize('name', RCLPY_SCRIPTS)
def test_entry_point_defaults_to_localhost_and_keeps_a_user_value(name, effective):
    value, log = effective[(name, None)]
    assert value == 'LOCALHOST', (f'{name} with the variable unset reached rclpy.init with '
                                  f'{value}: {log}')
    # a user-set value is kept (the fake init exits before any DDS participant exists)
    value, log = effective[(name, 'SUBNET')]
    assert value == 'SUBNET', f'{name} with SUBNET set reached rclpy.init with {value}: {log}'


@pytest.mark.pure
def test_apply_ros_defaults_unit():
    from tactile_common.ros.env import apply_ros_defaults
    env = {}
    assert apply_ros_defaults(env) == {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'OFF'}
    assert apply_ros_defaults(env)['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'OFF'
    env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': ''}   # empty counts as unset
    assert apply_ros_defaults(env)['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
