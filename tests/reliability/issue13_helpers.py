"""Small in-process graph and process helpers shared by the issue-13 tests (loss, health,
shutdown, images). Polls with deadlines; every node and context is torn down."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray

from helpers.graph import ask_for_stacks
from tactile_classify.core.dagsvm import DAGSVM
from tactile_classify.core.features import FeatureSpec
from tactile_classify.core.model_io import save_model
from tactile_common.ros.middleware.rclpy_events import make_executor
from tactile_cs.core.sbhe import make_operator
from tactile_sim.core.objects import CLASS_NAMES

BIN = Path(sys.executable).parent


class Graph:
    """One context, one executor (``single`` or ``events``), the nodes added to it."""

    def __init__(self, executor='single'):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=int(os.environ['ROS_DOMAIN_ID']))
        self.executor = make_executor(executor, self.ctx)
        self.nodes = []

    def add(self, node):
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def remove(self, node):
        self.executor.remove_node(node)
        self.nodes.remove(node)
        node.destroy_node()

    def spin_until(self, cond, timeout, what):
        deadline = time.monotonic() + timeout
        while not cond():
            assert time.monotonic() < deadline, f'timed out after {timeout} s waiting for {what}'
            self.executor.spin_once(timeout_sec=0.02)

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)

    def close(self):
        for node in list(self.nodes):
            self.remove(node)
        self.ctx.try_shutdown()


class DiagnosticsProbe:
    """Keeps every /diagnostics status by node name prefix."""

    def __init__(self, node):
        self.statuses = []
        node.create_subscription(DiagnosticArray, '/diagnostics',
                                 lambda m: self.statuses.extend(m.status), 1000)

    def latest(self, prefix):
        for s in reversed(self.statuses):
            if s.name.startswith(prefix):
                return s
        return None

    def values(self, prefix):
        s = self.latest(prefix)
        return {kv.key: kv.value for kv in s.values} if s is not None else {}


def compressed_model(path_stem) -> str:
    """A tiny compressed (sbhe m=64 seed 0) DAGSVM; good enough to label every frame."""
    rng = np.random.default_rng(0)
    y = np.repeat([0, 1, 2], 30)
    X = rng.normal(0, 1e-3, (y.size, 64))
    X[:, 0] += 0.01 * y
    op = make_operator('sbhe', n=4096, m=64, block_size=32, seed=0)
    npz, _ = save_model(DAGSVM(C=1.0).fit(X, y), FeatureSpec.compressed(op.spec), path_stem,
                        class_names=CLASS_NAMES)
    return str(npz)


def start(exe, *ros_params, args=(), env_extra=None, **popen):
    """Start a console script of the venv with ``--ros-args -p k:=v ...``."""
    cmd = [str(BIN / exe), *args]
    if ros_params:
        cmd.append('--ros-args')
        for p in ros_params:
            cmd += ['-p', p] if ':=' in p and not p.startswith('__') else ['-r', p]
    env = dict(os.environ, **(env_extra or {}))
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, **popen)


def finish(proc, timeout: float, what: str = '') -> tuple[str, str]:
    """Wait for ``proc`` (started by :func:`start`) to exit; return its (stdout, stderr).

    Still running after ``timeout`` s: ask it for every thread's stack (SIGUSR1, see
    ``tactile_common.stop_signals.enable_stack_dump``; it works even when the main thread is
    stuck inside the middleware), kill it and fail the test with what it printed.
    """
    try:
        return proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        abort([proc], f'{what or proc.args[0]} was still running {timeout:g} s later and was killed')


def abort(procs, why: str):
    """Fail a fixture whose setup failed after it started ``procs`` (by :func:`start`): ask the
    live ones for their stacks (SIGUSR1), kill them and fail with ``why`` and what each printed.
    A fixture that fails before its ``yield`` gets no teardown, so without this its processes
    outlive it - a leaked stream once fed its frames to a later test's classifier."""
    ask_for_stacks(procs)
    report = []
    for p in procs:
        if p.poll() is None:
            p.kill()
        out, err = p.communicate()
        report.append(f'--- {Path(p.args[0]).name} (pid {p.pid}, rc {p.returncode}); its stacks '
                      f'(SIGUSR1) and stderr:\n{err[-8000:]}\nstdout:\n{out[-2000:]}')
    pytest.fail('\n'.join([why, *report]))


def read_until(proc, expected: str) -> list[str]:
    """Read ``proc``'s stdout (text pipe) line by line until one is ``expected``; return the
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
