"""Empty Fast DDS shared-memory port files, which hang every process that opens them.

Fast DDS 2.14 creates a port segment (``/dev/shm/fastrtps_port<N>``) with Boost.Interprocess:
``shm_open`` creates the file, ``ftruncate`` sizes it right after. A process killed between the
two leaves an empty file, and Boost waits for an opened file to get its size in a loop without a
timeout (``managed_open_or_create_impl``: ``while (filesize == 0) yield``). From then on every
participant whose port that is hangs in rclpy's ``Node()``, holding the GIL - deaf to Ctrl-C,
until the file goes. ``fastdds shm clean`` does not remove it (it looks at lock files only).
Found here in one of 13 suite runs (the suite SIGKILLs nodes): one such file hung a
classifier and then a compressor for good; tests/reliability/test_rel_shm_empty_port.py plants
one to show the hang and its cure.

No rclpy here: this runs before the middleware starts.
"""

from __future__ import annotations

import os
import re
import time

SHM_DIR = '/dev/shm'
#: A port segment; not its ``_el`` lock file, which is empty by design.
PORT_SEGMENT = re.compile(r'fastrtps_port(\d+)')
#: The creator sizes the file microseconds after creating it; an empty one this old (seconds,
#: 20x the longest descheduling measured on these machines) was left by a process that died.
STALE_AFTER_S = 2.0
#: RTPS port mapping (DDSI-RTPS 9.6.1.1, Fast DDS defaults): domain d owns ports
#: PORT_BASE + DOMAIN_GAIN * d up to the next domain's.
PORT_BASE, DOMAIN_GAIN = 7400, 250


def port_domain(port: int) -> int | None:
    """The DDS domain id whose port range holds ``port``, or None below the first domain's."""
    return (port - PORT_BASE) // DOMAIN_GAIN if port >= PORT_BASE else None


def remove_stale_empty_ports(domain: int | None = None, shm_dir: str = SHM_DIR,
                             min_age_s: float = STALE_AFTER_S,
                             now: float | None = None) -> list[str]:
    """Remove empty Fast DDS port segments last modified at least ``min_age_s`` seconds ago.

    Parameters
    ----------
    domain : only the ports of this DDS domain id (the ones a participant of it opens);
        None: every port.
    shm_dir : directory of the POSIX shared memory (``/dev/shm`` on Linux); missing -> nothing.
    min_age_s : seconds since the file's mtime before an empty segment counts as dead.
    now : the current time (seconds since the epoch), default ``time.time()``.

    Returns
    -------
    The removed file names, sorted. A file that vanishes or cannot be removed meanwhile is
    skipped (another process may be cleaning up too).
    """
    now = time.time() if now is None else now
    removed = []
    try:
        entries = list(os.scandir(shm_dir))
    except OSError:
        return removed
    for entry in entries:
        match = PORT_SEGMENT.fullmatch(entry.name)
        if not match or (domain is not None and port_domain(int(match[1])) != domain):
            continue
        try:
            st = entry.stat(follow_symlinks=False)
            if st.st_size == 0 and now - st.st_mtime >= min_age_s:
                os.unlink(entry.path)
                removed.append(entry.name)
        except OSError:
            continue
    return sorted(removed)
