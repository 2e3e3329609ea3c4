"""Output into a pipe whose reader may be gone (``tactile inspect echo ... | head -3``).

When ``head`` has read its lines and exits, the next write raises BrokenPipeError (Python ignores
SIGPIPE). A tool whose job is printing then ends quietly with 0, like ``cat`` would, without a
traceback (``tactile_tools.cli.main``); a tool whose job is something else (record, replay) says
what it has to say with :func:`say` and goes on with its job.
"""

from __future__ import annotations

import os
import sys


def silence(stream) -> None:
    """Point ``stream``'s file descriptor at /dev/null: its reader is gone, and the flush of
    whatever is still buffered (now, or at exit) must not fail again."""
    try:
        fd = stream.fileno()
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, fd)
        finally:
            os.close(devnull)
    except (AttributeError, OSError, ValueError):
        pass    # not a file (pytest's capture): nothing to silence


def say(text: str, stream=None) -> bool:
    """Print ``text`` (a line) to ``stream`` (default stderr) and flush; if the reader of that
    stream is gone, silence it and return False instead of raising."""
    stream = sys.stderr if stream is None else stream
    try:
        print(text, file=stream, flush=True)
        return True
    except BrokenPipeError:
        silence(stream)
        return False


def flush_quietly() -> None:
    """Flush stdout and stderr, silencing each whose reader is gone (before the exit flush,
    which would print 'Exception ignored ... BrokenPipeError' and exit 120)."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except BrokenPipeError:
            silence(stream)
        except (AttributeError, OSError, ValueError):
            pass
