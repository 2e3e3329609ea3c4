"""Node and tool processes of the tests: start them, read what they print, stop them, and show the
stacks of one that does not stop.

Every process inherits this test's environment (tests/conftest.py: localhost discovery, this
worker's ``ROS_DOMAIN_ID``, ``ROS_LOG_DIR``). A process that should have ended but did not is
asked for its threads' stacks before it is killed: on SIGUSR1 every node and ``tactile`` verb
prints them to stderr and goes on (``tactile_common.stop_signals.enable_stack_dump``; it answers
even while the main thread is stuck inside the middleware), and the failure shows them.

No rclpy here: pure helpers for any test that starts processes.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

#: the venv's console scripts (node executables, ``tactile``, ``fastdds``)
BIN = Path(sys.executable).parent


def node_argv(exe, *ros_params, args=()) -> list[str]:
    """``BIN/exe ARGS --ros-args ...``: ``'k:=v'`` becomes ``-p k:=v``, a remap (``'__ns:=/x'``,
    ``'__node:=n'``, ``'a:=b'`` starting with ``__`` or without ``:=``) becomes ``-r``."""
    cmd = [str(BIN / exe), *map(str, args)]
    if ros_params:
        cmd.append('--ros-args')
        for p in ros_params:
            cmd += ['-p', p] if ':=' in p and not p.startswith('__') else ['-r', p]
    return cmd


def start(exe, *ros_params, args=(), env_extra=None, log=None, **popen) -> subprocess.Popen:
    """Start console script ``exe`` of the venv (arguments as :func:`node_argv`).

    Its stdout and stderr are text pipes, or, with ``log`` (a path), both go to that file, named
    by ``proc.log_path``: a file never blocks a chatty process and can be read while it runs.
    """
    env = dict(os.environ, **(env_extra or {}))
    cmd = node_argv(exe, *ros_params, args=args)
    if log is None:
        return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, **popen)
    with open(log, 'w') as f:
        proc = subprocess.Popen(cmd, env=env, stdout=f, stderr=subprocess.STDOUT, **popen)
    proc.log_path = Path(log)
    return proc


def process_output(proc) -> str:
    """The tail of what a process wrote: its log file, or its pipes once it has exited."""
    log_path = getattr(proc, 'log_path', None)
    if log_path is not None:
        return log_path.read_text()[-3000:]
    try:
        out, err = proc.communicate(timeout=5)
    except Exception:   # not piped, or still flushing
        return ''
    return (err or out or '')[-3000:]


def ask_for_stacks(procs) -> list:
    """Send SIGUSR1 to each live process of ``procs`` and give them 1 s to print their stacks;
    return the ones asked."""
    asked = [p for p in procs if p.poll() is None]
    for p in asked:
        p.send_signal(signal.SIGUSR1)
    if asked:
        time.sleep(1.0)
    return asked


def stacks_of(procs) -> str:
    """Ask each live process of ``procs`` for its stacks and return the log tails of those that
    log to a file (``log_path``), where the stacks land."""
    asked = ask_for_stacks(procs)
    return ''.join(f'\n--- {" ".join(map(str, p.args[:1]))} (pid {p.pid}), log tail:\n'
                   f'{p.log_path.read_text()[-4000:]}'
                   for p in asked if getattr(p, 'log_path', None))


def wait_for_output(proc, text: str, timeout: float, alive=()) -> str:
    """Poll ``proc``'s log file until it contains ``text``; return the log. Fails naming ``text``
    when ``proc`` or a process of ``alive`` exits first, or after ``timeout`` s (with stacks)."""
    deadline = time.monotonic() + timeout
    while text not in (log := proc.log_path.read_text()):
        for p in (proc, *alive):
            if p.poll() is not None:
                pytest.fail(f'{p.args[0]} exited with {p.returncode} while waiting for '
                            f'{text!r}:\n{process_output(p)}')
        if time.monotonic() >= deadline:
            pytest.fail(f'timed out after {timeout} s waiting for {text!r} from {proc.args[0]}'
                        f'{stacks_of([proc, *alive])}')
        time.sleep(0.05)
    return log


def read_until(proc, expected: str) -> list[str]:
    """Read ``proc``'s stdout (a text pipe) line by line until one is ``expected``; return the
    lines before it. Fast DDS prints its own errors on stdout - e.g. ``Failed init_port
    fastrtps_port7000: open_and_lock_file failed`` when two processes race for a shared-memory
    port (it then takes another) - so the line a test waits for is not always the first."""
    seen = []
    for line in proc.stdout:
        if line.strip() == expected:
            return seen
        seen.append(line)
    pytest.fail(f'{proc.args[0]}: no {expected!r} line before its output ended; it printed: '
                f'{"".join(seen)[-3000:]!r}')


def finish(proc, timeout: float, what: str = '') -> tuple[str, str]:
    """Wait for ``proc`` (started with pipes) to exit; return its (stdout, stderr). Still running
    after ``timeout`` s: :func:`abort` it (stacks, kill, fail)."""
    try:
        return proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        abort([proc], f'{what or proc.args[0]} was still running {timeout:g} s later and was '
                      'killed')


def abort(procs, why: str):
    """Ask the live processes of ``procs`` (started with pipes) for their stacks, kill them and
    fail with ``why`` and what each printed. For a fixture whose setup fails after it started
    processes: it gets no teardown, so without this they outlive it and feed later tests."""
    ask_for_stacks(procs)
    report = []
    for p in procs:
        if p.poll() is None:
            p.kill()
        out, err = p.communicate()
        report.append(f'--- {Path(p.args[0]).name} (pid {p.pid}, rc {p.returncode}); its stacks '
                      f'(SIGUSR1) and stderr:\n{err[-8000:]}\nstdout:\n{out[-2000:]}')
    pytest.fail('\n'.join([why, *report]))


class Processes:
    """The processes one test starts, each logging to a file of ``log_dir``; ``close`` stops the
    ones still running (SIGTERM; after 10 s their stacks go into a warning and they are killed)."""

    def __init__(self, log_dir):
        self.log_dir = Path(log_dir)
        self.all = []

    def start(self, exe, *ros_params, **kwargs) -> subprocess.Popen:
        name = Path(str(exe)).name
        proc = start(exe, *ros_params, log=self.log_dir / f'{name}_{len(self.all)}.log', **kwargs)
        self.all.append(proc)
        return proc

    def kill(self, proc) -> None:
        """SIGKILL (a crash) and reap."""
        proc.kill()
        proc.wait(timeout=10)

    def close(self) -> None:
        for p in self.all:
            if p.poll() is None:
                p.terminate()
        stuck = []
        for p in self.all:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                stuck.append(p)
        stacks = stacks_of(stuck)
        for p in stuck:
            p.kill()
            p.wait(timeout=10)
        if stuck:
            warnings.warn(f'still running 10 s after SIGTERM, killed:{stacks}', stacklevel=2)
