"""Stop signals: SIGINT/SIGTERM from a console script's first line (noted while the program
imports, handed to the program's own handler once it installs one), and the process-wide
:data:`STOP_REQUESTED` that those handlers set.

Why: a node executable spends up to ~1.5 s importing numpy, scipy, trimesh and rclpy before its
handler exists; a Ctrl-C in that window would raise KeyboardInterrupt at an arbitrary import (a
traceback, or a library importing under ``except BaseException`` swallows it and the node runs on).
How that was found: docs/reliability.md.

Stdlib only, so importing it costs nothing. Usage::

    main = console_entry('my_pkg.nodes.my_node:main')   # a setup.py console script

    previous = handover(on_signal)   # in the program, instead of signal.signal(...)
"""

from __future__ import annotations

import faulthandler
import importlib
import signal
import sys
import threading
from typing import Callable

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

#: Set when SIGINT/SIGTERM asked the running node(s) of this process to stop (run_node, and
#: ``tactile run``); cleared when they start and when they are gone. Subscription callbacks of
#: the topic contract check it and return at once (``tactile_common.ros.topics``).
STOP_REQUESTED = threading.Event()

#: The exit code of a batch job that Ctrl-C ended early (128 + SIGINT, the shell's convention).
EXIT_INTERRUPTED = 128 + signal.SIGINT

_held: list[int] = []          # signals noted while holding, oldest first
_before_hold: dict = {}        # the handlers hold() replaced, for handover() and release()


def _note(signum, frame):
    # The first signal only asks; a second one forces the way out (an import can take seconds).
    if _held:
        raise KeyboardInterrupt
    _held.append(signum)


def hold() -> None:
    """From now on SIGINT/SIGTERM are noted, not acted on, until :func:`handover` or
    :func:`release`. Main thread only (Python's rule for ``signal.signal``)."""
    if _before_hold:
        return
    for sig in STOP_SIGNALS:
        _before_hold[sig] = signal.signal(sig, _note)


def held() -> int | None:
    """The first signal noted while holding, or None."""
    return _held[0] if _held else None


def handover(handler: Callable) -> dict:
    """Install ``handler`` for SIGINT and SIGTERM, then call it once with a signal noted while
    holding (if any), so no signal is lost between the two. Returns the handlers to restore
    later: those from before :func:`hold` if it was holding, else the ones just replaced."""
    previous = {sig: signal.signal(sig, handler) for sig in STOP_SIGNALS}
    if _before_hold:
        previous = dict(_before_hold)
        _before_hold.clear()
    if _held:
        signum = _held[0]
        _held.clear()
        handler(signum, None)
    return previous


def restore(previous: dict) -> None:
    """Put back the handlers :func:`handover` returned."""
    for sig, handler in previous.items():
        signal.signal(sig, handler)


def release() -> int | None:
    """Stop holding: restore the handlers from before :func:`hold`; return the first signal
    noted meanwhile (or None)."""
    for sig, previous in _before_hold.items():
        signal.signal(sig, previous)
    _before_hold.clear()
    signum = held()
    _held.clear()
    return signum


#: ``kill -USR1 <pid>`` makes a node or tool print every thread's Python stack to stderr.
STACK_DUMP_SIGNAL = signal.SIGUSR1


def enable_stack_dump() -> None:
    """Dump every thread's Python stack to stderr on :data:`STACK_DUMP_SIGNAL`, and go on.

    faulthandler writes from its C-level signal handler, so this works even while the main
    thread is stuck inside the middleware holding the GIL (no Python signal handler runs then):
    the tests send it to a process that does not stop, before they kill it.
    """
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):   # stderr replaced (pytest capture): fd 2
        fd = 2
    faulthandler.register(STACK_DUMP_SIGNAL, file=fd, all_threads=True)


def load(target: str) -> Callable:
    """Import ``'package.module:function'`` and return the function."""
    module, _, func = target.partition(':')
    return getattr(importlib.import_module(module), func)


def console_entry(target: str) -> Callable[[], int]:
    """A console-script ``main`` for a node whose ``main`` (``target``) ends in
    :func:`tactile_common.ros.node_main.run_node`: it holds the stop signals before importing
    ``target``, returns 0 at once if one came while importing, and otherwise calls ``target``,
    whose ``run_node`` takes any later signal over with :func:`handover`."""
    def main() -> int:
        hold()
        enable_stack_dump()
        try:
            func = load(target)
        except KeyboardInterrupt:       # a second signal while importing
            release()
            return 0
        if held() is not None:
            release()
            return 0
        return func()
    main.__doc__ = f'Console script of {target} (stop signals held from the first line).'
    main.target = target
    return main


def exit_code_interrupted(name: str) -> int:
    """What a batch tool returns when Ctrl-C ends it: a one-line note, 130 (128 + SIGINT)."""
    sys.stderr.write(f'{name}: interrupted\n')
    return EXIT_INTERRUPTED
