"""tactile_common.stop_signals: stop signals held from a console script's first line (no ROS).

The process-level check, every node and tool signalled while it starts, is
tests/reliability/test_rel_startup_signals.py.
"""

from __future__ import annotations

import os
import signal
import textwrap

import pytest

from tactile_common import stop_signals

pytestmark = pytest.mark.pure


@pytest.fixture(autouse=True)
def original_handlers():
    before = {sig: signal.getsignal(sig) for sig in stop_signals.STOP_SIGNALS}
    yield before
    stop_signals.release()
    for sig, handler in before.items():
        signal.signal(sig, handler)


def test_a_held_signal_is_noted_not_raised_and_release_restores_the_handlers(original_handlers):
    stop_signals.hold()
    os.kill(os.getpid(), signal.SIGINT)          # would raise KeyboardInterrupt if not held
    assert stop_signals.held() == signal.SIGINT
    assert stop_signals.release() == signal.SIGINT
    assert stop_signals.held() is None
    assert {s: signal.getsignal(s) for s in stop_signals.STOP_SIGNALS} == original_handlers


def test_handover_gives_the_held_signal_to_the_new_handler_once(original_handlers):
    stop_signals.hold()
    os.kill(os.getpid(), signal.SIGTERM)
    seen = []
    previous = stop_signals.handover(lambda signum, frame: seen.append(signum))
    assert seen == [signal.SIGTERM]
    assert previous == original_handlers        # what to restore: not the holding handler
    os.kill(os.getpid(), signal.SIGINT)          # the new handler now gets signals directly
    assert seen == [signal.SIGTERM, signal.SIGINT]
    stop_signals.restore(previous)
    assert {s: signal.getsignal(s) for s in stop_signals.STOP_SIGNALS} == original_handlers


def test_handover_without_hold_just_installs():
    seen = []
    previous = stop_signals.handover(lambda signum, frame: seen.append(signum))
    assert seen == []
    os.kill(os.getpid(), signal.SIGINT)
    assert seen == [signal.SIGINT]
    stop_signals.restore(previous)


def test_a_second_held_signal_forces_the_way_out():
    stop_signals.hold()
    os.kill(os.getpid(), signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGINT)


def write_module(tmp_path, monkeypatch, name, body):
    (tmp_path / f'{name}.py').write_text(textwrap.dedent(body))
    monkeypatch.syspath_prepend(str(tmp_path))


def test_console_entry_returns_0_without_starting_when_signalled_while_importing(
        tmp_path, monkeypatch):
    # like trimesh, which imports its optional parts under `except BaseException`: without the
    # hold, this swallowed the KeyboardInterrupt and the program started as if never signalled
    write_module(tmp_path, monkeypatch, 'swallowing_import', '''
        import os, signal
        try:
            os.kill(os.getpid(), signal.SIGINT)
        except BaseException:
            pass
        STARTED = []
        def main():
            STARTED.append(True)
            return 5
    ''')
    main = stop_signals.console_entry('swallowing_import:main')
    assert main() == 0
    import swallowing_import
    assert swallowing_import.STARTED == []


def test_console_entry_runs_the_target_and_leaves_a_later_signal_to_its_handler(
        tmp_path, monkeypatch):
    write_module(tmp_path, monkeypatch, 'quiet_import', '''
        import os, signal
        from tactile_common import stop_signals
        SEEN = []
        def main():
            os.kill(os.getpid(), signal.SIGTERM)     # still held: node construction, say
            stop_signals.handover(lambda signum, frame: SEEN.append(signum))
            return 7
    ''')
    assert stop_signals.console_entry('quiet_import:main')() == 7
    import quiet_import
    assert quiet_import.SEEN == [signal.SIGTERM]


def test_the_tactile_command_reports_an_interrupted_batch_verb(monkeypatch, capsys):
    from tactile_tools.cli import main as cli

    def interrupted():
        raise KeyboardInterrupt
    monkeypatch.setattr(cli.plugins, 'verbs', lambda: {'slow': ('slow_verb:main', 'a batch job')})
    monkeypatch.setattr(cli, 'load', lambda target: interrupted)
    assert cli.main(['slow']) == 130
    err = capsys.readouterr().err
    assert err == 'tactile slow: interrupted\n'


def test_the_tactile_command_ends_with_0_if_signalled_while_loading_a_verb(monkeypatch):
    from tactile_tools.cli import main as cli

    ran = []

    def load(target):
        os.kill(os.getpid(), signal.SIGINT)          # arrives while the verb's modules import
        return lambda: ran.append(True)
    monkeypatch.setattr(cli.plugins, 'verbs', lambda: {'slow': ('slow_verb:main', 'a batch job')})
    monkeypatch.setattr(cli, 'load', load)
    assert cli.main(['slow']) == 0
    assert ran == []


@pytest.mark.processes
def test_sigusr1_prints_the_stacks_even_while_the_main_thread_holds_the_gil_in_c():
    """Like a node stuck inside the middleware: the main thread never returns to Python, so no
    Python signal handler could run; faulthandler's C handler still prints the stack."""
    import subprocess
    import sys
    import time

    program = textwrap.dedent("""
        import re, sys
        from tactile_common.stop_signals import enable_stack_dump
        enable_stack_dump()
        print('ready', flush=True)
        re.match(r'(a+)+$', 'a' * 64 + 'b')    # catastrophic backtracking: C code, GIL held
    """)
    proc = subprocess.Popen([sys.executable, '-c', program], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline() == 'ready\n'
        time.sleep(0.3)
        proc.send_signal(stop_signals.STACK_DUMP_SIGNAL)
        time.sleep(1.0)
        assert proc.poll() is None, 'the dump must not end the process'
    finally:
        proc.kill()
        _, err = proc.communicate(timeout=10)
    assert 'Current thread' in err and 'line 6 in <module>' in err, err
