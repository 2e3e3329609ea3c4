"""``tactile <verb> ...``: the one user command of the stack (like ``ros2 <verb>``, ``colcon
<verb>``).

The verbs come from the installed packages: each declares its own as ``tactile.verbs`` entry
points (:mod:`tactile_tools.plugins`), a ``('module:function', 'help line')`` pair whose module
is imported only when its verb runs, so ``tactile --help`` loads nothing heavy and a verb pulls in
only its own dependencies. The target is called with no arguments after ``sys.argv`` is set to
``['tactile <verb>', *rest]``, which every entry point here reads (argparse, ``--ros-args``).
The node executables (``simulator_node`` ...) stay separate console scripts for ``ros2 run``.
Output into a closed pipe (``tactile inspect echo TOPIC | head -3``) ends the verb quietly with
0 (:mod:`tactile_tools.pipes`).
"""

from __future__ import annotations

import os
import sys

from tactile_common import stop_signals
from tactile_tools import pipes, plugins


def usage(verbs: dict[str, tuple[str, str]]) -> str:
    width = max(map(len, verbs), default=0)
    rows = '\n'.join(f'  {verb:<{width}}  {help_}' for verb, (_, help_) in verbs.items())
    nodes = sorted(plugins.node_classes())
    node_rows = '\n'.join(f'  {exe:<22} ({package})' for package, exe in nodes)
    example = nodes[0] if nodes else ('<package>', '<node>')
    return ('usage: tactile <verb> [--help] [arguments]\n\n'
            'The tactile skin stack (ICRA 2017 compressed tactile classification on ROS 2).\n\n'
            f'verbs:\n{rows}\n\n'
            f'nodes (executables of their own):\n{node_rows}\n\n'
            "'tactile <verb> --help' describes a verb, '<node> --help' lists a node's "
            f"parameters; a node runs with '{example[1]}' or 'ros2 run {example[0]} "
            f"{example[1]}'.\n")


load = stop_signals.load

_fast_exit = {'allowed': False}


def allow_fast_exit() -> None:
    """Let ``tactile`` end the process without the interpreter's teardown once this verb has
    returned and its output is flushed. Only for a verb that writes no files (``inspect``): the
    teardown of Python, numpy and rclpy after the middleware has shut down takes 0.15-0.24 s here,
    a tenth of an inspect call."""
    _fast_exit['allowed'] = True


def console_main() -> None:
    """The ``tactile`` console script: :func:`main`, then the exit."""
    code = main()
    if _fast_exit['allowed']:
        os._exit(code)
    sys.exit(code)


def main(argv: list[str] | None = None) -> int:
    try:
        code = _main(argv)
    except BrokenPipeError:         # the reader of our output is gone: nothing left to say
        code = 0
    pipes.flush_quietly()
    return code


def _main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    verbs = plugins.verbs()
    if not argv or argv[0] in ('-h', '--help'):
        sys.stdout.write(usage(verbs))
        return 0 if argv else 2
    verb, rest = argv[0], argv[1:]
    if verb not in verbs:
        sys.stderr.write(f"tactile: unknown verb {verb!r}\n\n{usage(verbs)}")
        return 2
    target = verbs[verb][0]
    # A verb's imports take up to ~1.5 s: a Ctrl-C meanwhile is noted, not raised mid-import
    # (where a library's `except BaseException` could swallow it), and ends the verb with 0.
    stop_signals.hold()
    stop_signals.enable_stack_dump()
    try:
        func = load(target)
    except ModuleNotFoundError as exc:
        stop_signals.release()
        package = target.split('.')[0]
        if exc.name and exc.name.split('.')[0] == package:
            sys.stderr.write(f'tactile {verb}: package {package} is not installed\n')
            return 2
        raise
    except KeyboardInterrupt:           # a second signal while importing
        stop_signals.release()
        return 0
    # Each ROS tool installs its stop handler as its first statement; a batch verb
    # (generate, train, reproduce) gets Python's usual Ctrl-C back, reported below.
    if stop_signals.release() is not None:
        return 0
    sys.argv = [f'tactile {verb}', *rest]
    try:
        code = func()
    except KeyboardInterrupt:
        return stop_signals.exit_code_interrupted(f'tactile {verb}')
    return int(code or 0)


if __name__ == '__main__':
    console_main()
