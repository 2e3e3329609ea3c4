"""``tactile run``: start a node graph described in YAML, without ``launch`` (plain rclpy
executors).

``tactile run GRAPH.yaml`` composes every node of the graph in this process on one executor;
``--processes`` starts one process per node instead. ``-p key:=value`` sets a parameter on
every node that declares it (e.g. the classifier's ``model_path``). Ctrl-C
or SIGTERM stops all nodes and exits 0. A node that fails to start (bad parameter, missing
model, foreign or missing measurement spec, a crashed process) stops the whole run; the exit
code is the node's own (2 bad configuration, 3 measurement spec) or 1, and the message names it.
A node marked ``required: false`` in the graph file may fail alone: the runner says which and
why, and the others run on (one broken skin of several).

GRAPH is a path or the name of a packaged graph (``demo``, ``two_skins``: see
``tactile_tools.core.graph.find_graph``). The file format is in ``tactile_tools.core.graph``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import subprocess
import sys
import tempfile
import time

from tactile_common.ros.session import StopRequest, ros_context
from tactile_common.stop_signals import STACK_DUMP_SIGNAL, enable_stack_dump
from tactile_tools.core.graph import Graph, NodeSpec, find_graph, load_graph, params_yaml
from tactile_tools.pipes import say

PROG = 'tactile run'
#: Seconds a stopped process gets to exit after SIGINT before it is killed.
STOP_TIMEOUT_S = 10.0
#: Seconds a child that did not stop gets to write its stack dump before it is killed.
DUMP_WAIT_S = 1.0


class NodeFailure(RuntimeError):
    """A node of the graph could not start or stopped with an error; ``exit_code`` is the run's."""

    def __init__(self, node: NodeSpec, problem: str, exit_code: int = 1, reason: str = ''):
        super().__init__(f'node {node.label} {problem}')
        self.node = node
        self.exit_code = exit_code or 1
        self.reason = reason or problem


class Failures:
    """The optional nodes (``required: false``) that failed, and the failures that stop the run.

    :meth:`handle` logs an optional node's failure and keeps it; a required node's failure is
    raised again (the run stops)."""

    def __init__(self):
        self.optional: list[NodeFailure] = []

    def handle(self, failure: NodeFailure) -> None:
        if failure.node.required:
            raise failure
        self.optional.append(failure)
        log(f'warning: {failure}; it is marked required: false, running on without it')

    def summary(self) -> str:
        """``'; without /right/classifier_node (exit code 2)'`` or ``''``."""
        if not self.optional:
            return ''
        return '; without ' + ', '.join(f'{f.node.fqn} (exit code {f.exit_code})'
                                        for f in self.optional)


def import_entry(entry: str):
    """``'package.module:Name'`` -> the object (a Node class)."""
    module, _, attr = entry.partition(':')
    return getattr(importlib.import_module(module), attr)


#: Parameters every rclpy node declares itself.
RCLPY_PARAMETERS = frozenset({'use_sim_time', 'start_type_description_service'})


def declared_parameters(spec: NodeSpec) -> frozenset[str] | None:
    """The parameter names the node class of ``spec`` declares: its module's (or class's)
    ``PARAMS`` table (:class:`tactile_common.ros.params.Param` rows) plus rclpy's own; None
    when it has no such table (a user's node: then every override is passed on)."""
    module = importlib.import_module(spec.entry.partition(':')[0])
    params = getattr(module, 'PARAMS', None)
    if params is None:
        params = getattr(getattr(module, spec.entry.partition(':')[2], None), 'PARAMS', None)
    if params is None:
        return None
    return frozenset(p.name for p in params) | RCLPY_PARAMETERS


def apply_overrides(graph: Graph, overrides: dict) -> tuple[Graph, list[str]]:
    """``-p key:=value`` of the command line: set each on the nodes that declare it (a node
    warns about an override it has no parameter for). Returns the new graph and one warning
    per key no node declares, naming the close matches among the graph's parameters."""
    import difflib
    declared = {spec.fqn: declared_parameters(spec) for spec in graph.nodes}
    warnings = []
    for key, value in overrides.items():
        takers = [fqn for fqn, names in declared.items() if names is None or key in names]
        for fqn in takers:
            graph = graph.with_parameters({key: value}, only=fqn)
        if not takers:
            known = sorted(set().union(*(n for n in declared.values() if n)) - RCLPY_PARAMETERS)
            close = difflib.get_close_matches(key, known, n=3, cutoff=0.6)
            warnings.append(f"no node of {graph.source} has a parameter '{key}', ignored"
                            + (f'; did you mean {" or ".join(close)}?' if close else ''))
    return graph, warnings


def write_params_file(nodes, directory) -> str | None:
    """Write the parameters of ``nodes`` as one ``--params-file`` (sections per fully qualified
    node name, exact YAML types); return its path, or None when no node has parameters."""
    import yaml
    content = params_yaml(nodes)
    if not content:
        return None
    fd, path = tempfile.mkstemp(prefix='graph_params_', suffix='.yaml', dir=directory)
    with os.fdopen(fd, 'w') as f:
        yaml.dump(content, f, Dumper=_no_alias_dumper(), default_flow_style=False, sort_keys=False)
    return path


def _no_alias_dumper():
    import yaml

    class NoAliasDumper(yaml.SafeDumper):
        """rcl's params-file parser rejects YAML aliases ('Will not support aliasing'), which
        PyYAML writes for a list shared by two nodes: write every value out in full."""

        def ignore_aliases(self, data):
            return True
    return NoAliasDumper


class ComposedGraph:
    """The nodes of a graph in this process, added to one executor (the caller spins it).

    ``failures``: where a failing node goes (:class:`Failures`: an optional node is logged and
    dropped, a required one raised); None raises every failure."""

    def __init__(self, context, executor, workdir, failures: Failures | None = None):
        self.context, self.executor, self.workdir = context, executor, workdir
        self.nodes: list[tuple[NodeSpec, object]] = []
        self.failures = failures

    def _failed(self, failure: NodeFailure, node=None) -> None:
        if self.failures is None:
            raise failure
        self.failures.handle(failure)          # raises for a required node
        from tactile_common.ros.diagnostics import report_startup_failure
        report_startup_failure(self.context, failure.node.name, failure.reason, node=node,
                               namespace=failure.node.namespace)
        if node is not None:
            self.nodes = [(s, n) for s, n in self.nodes if n is not node]
            self.executor.remove_node(node)
            node.destroy_node()

    def start(self, specs) -> list:
        """Build each node (in order) and add it to the executor; a node that cannot start
        raises :class:`NodeFailure` (or, optional, is logged and left out: ``failures``).
        Returns the new Node objects."""
        from tactile_common.ros.params import StartupError
        params_file = write_params_file(specs, self.workdir)
        started = []
        for spec in specs:
            try:
                cls = import_entry(spec.entry)
                node = cls(context=self.context, cli_args=spec.ros_args(params_file))
            except StartupError as exc:
                self._failed(NodeFailure(spec, f'failed to start: {exc}', exc.exit_code,
                                         str(exc)))
                continue
            except Exception as exc:   # an import error, a bug in the node: name the node
                self._failed(NodeFailure(spec, f'failed to start: {type(exc).__name__}: {exc}'))
                continue
            self.executor.add_node(node)
            self.nodes.append((spec, node))
            started.append(node)
        return started

    def check(self) -> None:
        """Raise :class:`NodeFailure` if a node has given up (``node.startup_error`` set, e.g.
        the classifier when the measurement spec is foreign or does not come in time); an
        optional one is logged and removed instead (``failures``)."""
        for spec, node in list(self.nodes):
            error = getattr(node, 'startup_error', None)
            if error is not None:
                self._failed(NodeFailure(spec, f'stopped: {error}', getattr(error, 'exit_code', 1),
                                         str(error)), node)

    def node(self, name: str):
        """The Node object whose name or fully qualified name is ``name``."""
        for spec, node in self.nodes:
            if name in (spec.name, spec.fqn):
                return node
        raise KeyError(name)

    def close(self) -> None:
        for _, node in reversed(self.nodes):
            try:
                self.executor.remove_node(node)
            finally:
                node.destroy_node()
        self.nodes.clear()


def _child_preexec():
    # die with the runner: a killed runner must not leave node processes behind (Linux only)
    try:
        import ctypes
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class ProcessGraph:
    """One process per node: ``python -m tactile_tools.run_graph --node module:Class
    --ros-args ...``, each in its own process group so only the runner signals it."""

    def __init__(self, workdir, env=None, stdout=None, stderr=None,
                 failures: Failures | None = None):
        self.workdir, self.env = workdir, env
        self.stdout, self.stderr = stdout, stderr
        self.procs: list[tuple[NodeSpec, subprocess.Popen]] = []
        self.failures = failures
        self._failed: set[int] = set()      # pids of optional nodes already reported

    def command(self, spec: NodeSpec, params_file) -> list[str]:
        return [sys.executable, '-m', 'tactile_tools.run_graph', '--node', spec.entry,
                *spec.ros_args(params_file)]

    def start(self, specs) -> list:
        params_file = write_params_file(specs, self.workdir)
        started = []
        for spec in specs:
            proc = subprocess.Popen(self.command(spec, params_file), env=self.env,
                                    stdout=self.stdout, stderr=self.stderr,
                                    start_new_session=True, preexec_fn=_child_preexec)
            self.procs.append((spec, proc))
            started.append(proc)
        return started

    def check(self) -> bool:
        """Raise :class:`NodeFailure` for a process that exited with an error (an optional one
        is logged once instead: ``failures``); return True while at least one process runs."""
        running = False
        for spec, proc in self.procs:
            code = proc.poll()
            if code is None:
                running = True
            elif code != 0 and proc.pid not in self._failed:
                failure = _exit_failure(spec, code)
                if self.failures is None:
                    raise failure
                self.failures.handle(failure)
                self._failed.add(proc.pid)
        return running

    def stop(self, timeout_s: float = STOP_TIMEOUT_S) -> dict[str, int]:
        """SIGINT every running process, wait up to ``timeout_s``, kill the rest; return the exit
        codes by fully qualified node name."""
        for _, proc in self.procs:
            if proc.poll() is None:
                try:
                    proc.send_signal(signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + timeout_s
        codes = {}
        for spec, proc in self.procs:
            if proc.pid in self._failed:
                continue                      # reported when it failed
            try:
                codes[spec.fqn] = proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                log(f'{spec.fqn} did not exit within {timeout_s:g} s of SIGINT: its threads\' '
                    'stacks follow, then it is killed')
                _dump_stacks(proc)
                proc.kill()
                codes[spec.fqn] = proc.wait()
            # an optional node that failed while the graph was stopping (its start-up failure
            # still being reported) fails alone, as it would have a moment earlier
            code = codes[spec.fqn]
            if self.failures is not None and not spec.required and code not in (0, -signal.SIGINT):
                self.failures.handle(_exit_failure(spec, code))
                del codes[spec.fqn]
        return codes


def _exit_failure(spec, code: int) -> NodeFailure:
    how = f'signal {-code}' if code < 0 else f'code {code}'
    return NodeFailure(spec, f'exited with {how} (its reason is in its log above)',
                       code if code > 0 else 1)


def _dump_stacks(proc: subprocess.Popen, wait_s: float = DUMP_WAIT_S) -> None:
    # faulthandler answers SIGUSR1 from C, so even a child stuck in the middleware says where
    try:
        proc.send_signal(STACK_DUMP_SIGNAL)
        proc.wait(timeout=wait_s)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        pass


def log(text: str) -> None:
    say(f'[{PROG}] {text}')       # a closed stderr (`2>&1 | head`) does not stop the graph


def run_composed(graph: Graph, stop: StopRequest, executor_kind: str = 'events') -> int:
    from tactile_common.ros.middleware.rclpy_events import (
        make_executor,
        release_executor,
        spin_until,
    )
    with ros_context(own=True) as context, \
            tempfile.TemporaryDirectory(prefix='run_graph_') as workdir:
        executor = make_executor(executor_kind, context)
        failures = Failures()
        composed = ComposedGraph(context, executor, workdir, failures)
        try:
            composed.start(graph.nodes)
            if not composed.nodes:
                raise failures.optional[-1]        # nothing left to run
            log(f'{len(composed.nodes)} node(s) in one process, one {executor_kind} executor: '
                + ', '.join(spec.fqn for spec, _ in composed.nodes) + ' (Ctrl-C stops)')

            def check():
                composed.check()
                if not composed.nodes:
                    raise failures.optional[-1]
            spin_until(executor, lambda: bool(stop) or not context.ok(), check=check)
        except NodeFailure as exc:
            log(f'error: {exc}; stopping the graph')
            return exc.exit_code
        except KeyboardInterrupt:   # a second Ctrl-C during startup
            pass
        finally:
            release_executor(executor)       # before the nodes are destroyed
            composed.close()
    log(f'stopped ({stop.signal or "shutdown"}){failures.summary()}')
    return 0


def run_processes(graph: Graph, stop: StopRequest) -> int:
    with tempfile.TemporaryDirectory(prefix='run_graph_') as workdir:
        failures = Failures()
        procs = ProcessGraph(workdir, failures=failures)
        try:
            started = procs.start(graph.nodes)
            pids = ', '.join(f'{n.fqn} (pid {p.pid})'
                             for n, p in zip(graph.nodes, started, strict=False))
            log(f'{len(graph.nodes)} node process(es): {pids} (Ctrl-C stops)')
            while not stop and procs.check():
                stop.event.wait(0.1)
        except NodeFailure as exc:
            log(f'error: {exc}; stopping the graph')
            procs.stop()
            return exc.exit_code
        codes = procs.stop()
    bad = {name: code for name, code in codes.items() if code not in (0, -signal.SIGINT)}
    if bad:
        log('error: ' + ', '.join(f'{n} exited with {c}' for n, c in bad.items()))
        return 1
    log(f'stopped ({stop.signal or "all nodes exited"}){failures.summary()}')
    return 0


def parse_param(text: str) -> tuple[str, object]:
    """``'key:=value'`` -> ``(key, value)``; the value is parsed as YAML, as ``ros2 run`` does."""
    import yaml
    key, sep, value = text.partition(':=')
    if not sep or not key:
        raise argparse.ArgumentTypeError(f'expected key:=value, got {text!r}')
    try:
        return key, yaml.safe_load(value) if value else ''
    except yaml.YAMLError as exc:
        raise argparse.ArgumentTypeError(f'{text!r}: value is not valid YAML: {exc}') from None


def parse_args(argv):
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n\n')[0].replace('\n', ' '))
    p.add_argument('graph', help='graph YAML file, or a packaged graph name (demo, two_skins)')
    p.add_argument('--processes', action='store_true',
                   help='one process per node (default: all nodes in this process, one executor)')
    p.add_argument('--executor', choices=('events', 'single'), default='events',
                   help="one-process mode: rclpy's C++ EventsExecutor (default) or the "
                        'SingleThreadedExecutor')
    p.add_argument('-p', '--param', dest='params', action='append', default=[], type=parse_param,
                   metavar='KEY:=VALUE', help='set a parameter on every node that declares it '
                   '(a warning if none does); beats the graph file; repeatable')
    return p.parse_args(argv)


def run_one(entry: str, args) -> int:
    """Child mode (``--node module:Class --ros-args ...``): one node in its own process, run
    like a node executable (:func:`tactile_common.ros.node_main.run_node`); a process still alive
    half the runner's kill timeout after its stop signal dumps its threads' stacks."""
    from tactile_common.ros.node_main import run_node
    enable_stack_dump()
    return run_node(lambda: import_entry(entry)(), entry.rpartition(':')[2], args,
                    stop_dump_s=STOP_TIMEOUT_S / 2)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ['--node'] and len(argv) >= 2:
        return run_one(argv[1], [PROG] + argv[2:])
    with StopRequest() as stop:
        return _run(argv, stop)


def _run(argv, stop: StopRequest) -> int:
    args = parse_args(argv)
    try:
        graph = load_graph(find_graph(args.graph))
    except (FileNotFoundError, ValueError) as exc:
        log(f'error: {exc}')
        return 2
    if args.params:
        try:
            graph, warnings = apply_overrides(graph, dict(args.params))
        except ImportError as exc:      # a node class that cannot be imported: name it
            log(f'error: {exc}')
            return 2
        for text in warnings:
            log(f'warning: {text}')
    if stop:
        return 0
    if args.processes:
        return run_processes(graph, stop)
    return run_composed(graph, stop, args.executor)


if __name__ == '__main__':
    sys.exit(main())
