"""Ctrl-C stops `tactile demo` at once, in every phase: exit 130, a one-line note, no traceback.
While preparing (simulation, training) Ctrl-C interrupts as usual; before or while streaming it
ends the spin loop, closes the graph and prints the partial result.

The demo runs through the real ``tactile`` entry point with ``prepare`` replaced (as in
test_rel_network.py): a tiny model instead of the dataset and training, or a slow preparation.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from helpers.models import tiny_model

pytestmark = [pytest.mark.processes, pytest.mark.timeout(300)]

WRAPPER = textwrap.dedent('''
    import sys, time
    from pathlib import Path
    import tactile_bringup.demo as demo
    from tactile_tools.cli.main import main as tactile

    model = sys.argv[1]
    if model == 'slow':
        def prepare(args, log):
            log('preparing')
            time.sleep(60)
    else:
        def prepare(args, log):
            return demo.DemoSetup(Path(model), list(range(0, 360, 9)), 0, 64)
    demo.prepare = prepare
    sys.exit(tactile(['demo', '--touches-per-object', '40', '--rate', '50'] + sys.argv[2:]))
''')


@pytest.fixture(scope='module')
def model(tmp_path_factory):
    return tiny_model(tmp_path_factory.mktemp('demo_interrupt') / 'model')


def interrupt_demo(tmp_path, model, wait_for: str, after_s: float, *extra):
    """Run the demo, send SIGINT ``after_s`` after a line containing ``wait_for`` appears on its
    output (stdout and stderr); -> (exit code, seconds from SIGINT to exit, output)."""
    script = tmp_path / 'demo_wrapper.py'
    script.write_text(WRAPPER)
    proc = subprocess.Popen([sys.executable, str(script), model, *extra],
                            cwd=tmp_path, env=dict(os.environ), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        lines = []
        deadline = time.monotonic() + 120
        while not any(wait_for in line for line in lines):
            line = proc.stdout.readline()
            assert line and time.monotonic() < deadline, ''.join(lines)
            lines.append(line)
        time.sleep(after_s)
        proc.send_signal(signal.SIGINT)
        sent = time.monotonic()
        out, _ = proc.communicate(timeout=60)
        return proc.returncode, time.monotonic() - sent, ''.join(lines) + out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)


@pytest.mark.parametrize('extra', [(), ('--processes',)], ids=['one_process', 'processes'])
def test_ctrl_c_while_streaming_prints_the_partial_result_and_exits_130(tmp_path, model, extra):
    # 640 touches at 50 Hz stream for 13 s: interrupted once the first prediction is printed
    code, took, out = interrupt_demo(tmp_path, model, ' predicted ', 0.0, *extra)
    assert code == 130, out
    assert 'Traceback' not in out, out
    partial = re.search(r'interrupted after (\d+) of 640 touches', out)
    assert partial and int(partial.group(1)) >= 1, out
    assert took < 15.0, f'{took:.1f} s from SIGINT to exit'


def test_ctrl_c_before_the_graph_is_up_exits_130(tmp_path, model):
    code, took, out = interrupt_demo(tmp_path, model, 'streaming', 0.0, '--quiet')
    assert code == 130 and 'Traceback' not in out, out
    assert 'interrupted' in out, out
    assert took < 15.0, f'{took:.1f} s from SIGINT to exit'


def test_ctrl_c_while_preparing_exits_130(tmp_path):
    code, took, out = interrupt_demo(tmp_path, 'slow', 'preparing', 0.2, '--quiet')
    assert code == 130 and 'Traceback' not in out, out
    assert out.rstrip().endswith('tactile demo: interrupted'), out
    assert took < 5.0, f'{took:.1f} s from SIGINT to exit'
