"""The one user command ``tactile <verb>`` and ``<node> --help``."""

from __future__ import annotations

import subprocess
import sys
from importlib.metadata import distribution
from pathlib import Path

import pytest

from tactile_tools.plugins import verbs

from helpers.repo import PACKAGES

pytestmark = pytest.mark.pure

VERBS = verbs()

BIN = Path(sys.executable).parent
#: verbs of the tactile command, never executables of their own
BARE_VERB_NAMES = ('generate', 'train', 'reproduce', 'demo', 'record', 'replay', 'inspect')
NODES = {'simulator_node': 'tactile_sim.nodes.simulator_node',
         'compressor_node': 'tactile_cs.nodes.compressor_node',
         'recovery_node': 'tactile_cs.nodes.recovery_node',
         'classifier_node': 'tactile_classify.nodes.classifier_node',
         'serial_driver_node': 'tactile_driver.nodes.serial_driver_node'}


def run(*cmd, timeout=60):
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=timeout)


@pytest.mark.processes
def test_tactile_help_lists_every_verb_and_imports_nothing_heavy():
    res = run(BIN / 'tactile', '--help')
    assert res.returncode == 0, res.stderr
    for verb in ('generate', 'train', 'reproduce', 'demo', 'record', 'replay', 'inspect', 'view'):
        assert f'\n  {verb} ' in res.stdout, res.stdout
    # lazy targets: the dispatcher's help loads only the packages' small verbs modules, no
    # verb module, no rclpy, no numpy
    probe = ('import sys, io, contextlib\n'
             'from tactile_tools.cli.main import main\n'
             'with contextlib.redirect_stdout(io.StringIO()): main(["--help"])\n'
             'print(*sorted(m for m in sys.modules if m.split(".")[0] in {"rclpy", "numpy", '
             '"foxglove", "aiohttp"} or m.startswith("tactile_") and "." in m))\n')
    res = run(sys.executable, '-c', probe)
    assert res.returncode == 0, res.stderr
    loaded = set(res.stdout.split())
    allowed = {f'{pkg}.verbs' for pkg in PACKAGES} | {
        'tactile_tools.cli', 'tactile_tools.cli.main', 'tactile_tools.plugins',
        'tactile_tools.pipes', 'tactile_common.stop_signals'}     # the last two: stdlib only
    assert loaded <= allowed, (sorted(loaded - allowed), res.stderr)


@pytest.mark.timeout(300)
@pytest.mark.processes
def test_every_verb_has_help_and_bad_verbs_are_refused():
    procs = {verb: subprocess.Popen([str(BIN / 'tactile'), verb, '--help'], stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True) for verb in VERBS}
    for verb, p in procs.items():
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, f'{verb}: {err}'
        assert out.startswith(f'usage: tactile {verb}'), f'{verb}: {out[:200]}'
    res = run(BIN / 'tactile', 'nope')
    assert res.returncode == 2 and "unknown verb 'nope'" in res.stderr
    assert run(BIN / 'tactile').returncode == 2
    res = run(BIN / 'tactile', 'view')
    assert res.returncode == 2 and 'choose --web and/or --foxglove' in res.stderr


def test_the_console_scripts_are_the_tactile_command_and_the_nodes():
    scripts = set()
    for dist in PACKAGES:
        scripts |= {ep.name for ep in distribution(dist).entry_points
                    if ep.group == 'console_scripts'}
    assert scripts == {'tactile', *NODES}
    assert not [n for n in BARE_VERB_NAMES if (BIN / n).exists()]


def test_a_missing_package_is_named(monkeypatch, capsys):
    from tactile_tools.cli import main as cli
    monkeypatch.setattr(cli.plugins, 'verbs',
                        lambda: {'ghost': ('tactile_ghost.cli:main', 'not installed')})
    assert cli.main(['ghost']) == 2
    assert 'package tactile_ghost is not installed' in capsys.readouterr().err


@pytest.mark.processes
def test_node_help_prints_the_parameter_table_without_starting_a_node():
    import importlib
    procs = {n: subprocess.Popen([str(BIN / n), '--help'], stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True) for n in NODES}
    for name, p in procs.items():
        out, err = p.communicate(timeout=60)        # --help exits, starting no node
        assert p.returncode == 0, f'{name}: {err}'  # (also without the classifier's model_path)
        assert out.startswith(f'usage: {name} [--help] [--ros-args'), out
        params = importlib.import_module(NODES[name]).PARAMS
        for prm in params:
            block = out.split(f'\n  {prm.name}  (', 1)[1].split('\n  ', 1)[0]
            assert f'default {prm.default!r}' in block, block
            assert ('read-only' if prm.read_only else 'settable at runtime') in block
            if prm.range is not None:
                assert f'range [{prm.range[0]}, {prm.range[1]}]' in block
            assert prm.description[:30] in out
        assert 'Traceback' not in err, err


@pytest.mark.parametrize('argv, want', [(['x', '--help'], True), (['x', '-h'], True),
                                        (['x', '--ros-args', '-p', 'a:=--help'], False),
                                        (['x'], False)])
def test_wants_help(argv, want):
    from tactile_common.ros.params import wants_help
    assert wants_help(argv) is want


def test_format_params_types():
    from tactile_common.ros.params import Param, format_params
    text = format_params('n', [Param('a', [1, 2], 'ints'), Param('b', True, 'flag', read_only=True),
                               Param('c', 0.5, 'x', range=(0.0, 1.0)), Param('d', 's', 'text',
                                                                             choices=('s', 't'))])
    assert '  a  (integer array, default [1, 2], settable at runtime)' in text
    assert '  b  (bool, default True, read-only)' in text
    assert '  c  (double, default 0.5, range [0.0, 1.0], settable at runtime)' in text
    assert 'text One of: s, t.' in text
