"""``tactile <verb> ...``: the one user command of the stack (like ``ros2 <verb>``, ``colcon <verb>``).

Each verb is a row ``verb: ('package.module:function', 'one-line help')``. Targets are strings,
imported only when their verb runs, so ``tactile --help`` loads nothing but this module and a verb
pulls in only its own dependencies. Strings also keep ``tactile_common`` free of an import
dependency on the science packages: a verb whose package is not installed says so instead of
failing at start-up. The target is called with no arguments after ``sys.argv`` is set to
``['tactile <verb>', *rest]``, which every entry point here reads (argparse, ``--ros-args``).

To add a verb, add a row to :data:`VERBS` (kept in the order ``tactile --help`` lists them).
The node executables (``simulator_node`` ...) stay separate console scripts for ``ros2 run``.
"""

from __future__ import annotations

import sys

from tactile_common import stop_signals

#: verb -> (lazy 'module:function' target, help line)
VERBS: dict[str, tuple[str, str]] = {
    'generate': ('tactile_sim.cli.generate:main',
                 "simulate the paper's dataset (16 objects x 360 poses x 7 arrays) into a rosbag2 bag"),
    'train': ('tactile_classify.cli.train:main',
              'train a DAGSVM on a dataset or recorded bag for the classifier node'),
    'reproduce': ('tactile_classify.cli.reproduce:main',
                  "the paper's figures, results.json and a Markdown table"),
    'demo': ('tactile_classify.cli.demo:main',
             'live demo: simulator -> compressor -> classifier, accuracy at the end'),
    'run': ('tactile_common.tools.run_graph:main',
            'start a graph file (nodes, namespaces, parameters, remaps): one process or one per node'),
    'record': ('tactile_common.tools.record:main', 'record topics into a rosbag2 (MCAP) bag'),
    'replay': ('tactile_common.tools.replay:main', 'publish a recorded bag at its recorded timing'),
    'inspect': ('tactile_common.tools.inspect_graph:main',
                'look at the live graph: list, node, topic, param, echo, hz, view'),
    'fake-device': ('tactile_driver.tools.fake_device:main',
                    'a fake serial skin (the documented frame format) on a pty, for the driver'),
    'tare': ("tactile_driver.tools.tare:main", "zero a skin driver's taxels (its ~/tare service)"),
    'view': ('tactile_common.viewers.view_cli:main',
             'live viewers: --web (browser page) or --foxglove (Foxglove WebSocket bridge)'),
}


def usage() -> str:
    width = max(map(len, VERBS))
    rows = '\n'.join(f'  {verb:<{width}}  {help_}' for verb, (_, help_) in VERBS.items())
    return ('usage: tactile <verb> [--help] [arguments]\n\n'
            'The tactile skin stack (ICRA 2017 compressed tactile classification on ROS 2).\n\n'
            f'verbs:\n{rows}\n\n'
            "'tactile <verb> --help' describes a verb. Nodes run on their own: "
            "'simulator_node --help', 'ros2 run tactile_sim simulator_node'.\n")


load = stop_signals.load


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ('-h', '--help'):
        sys.stdout.write(usage())
        return 0 if argv else 2
    verb, rest = argv[0], argv[1:]
    if verb not in VERBS:
        sys.stderr.write(f"tactile: unknown verb {verb!r}\n\n{usage()}")
        return 2
    target = VERBS[verb][0]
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
    sys.exit(main())
