"""Workarounds for Fast DDS 2.14.5 / rmw_fastrtps_cpp 8.4.3 (the Jazzy PyPI wheels).

Importing this module does not import rclpy (the port-file clean-up runs before the middleware
starts); the functions that need rclpy import it when called.
"""

from __future__ import annotations

import os
import re
import time

from tactile_common.ros.middleware import Workaround

# -- QoS events deadlock ------------------------------------------------------------------------

#: RMW implementations whose QoS events can deadlock the process.
QOS_EVENT_DEADLOCKS = ('rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp')
QOS_EVENTS_ENV = 'TACTILE_MESSAGE_LOST_EVENTS'


def qos_events_allowed(rmw: str | None = None) -> bool:
    """Whether the contract's subscriptions register the middleware's ``message_lost`` event
    and its publishers and subscriptions rclpy's default QoS-event callbacks.

    ``$TACTILE_MESSAGE_LOST_EVENTS``: ``auto`` (the default) registers none on the RMWs of
    :data:`QOS_EVENT_DEADLOCKS` (``rmw``, default: the one rclpy loaded); ``on`` / ``off``
    decide outright (``on`` for a build with the fix). Loss is counted from the publishers'
    sequence numbers either way.
    """
    choice = os.environ.get(QOS_EVENTS_ENV, 'auto').strip().lower()
    if choice in ('on', '1', 'true'):
        return True
    if choice in ('off', '0', 'false'):
        return False
    if choice not in ('auto', ''):
        raise ValueError(f'{QOS_EVENTS_ENV} must be auto, on or off, not {choice!r}')
    if rmw is None:
        import rclpy
        rmw = rclpy.get_rmw_implementation_identifier()
    return rmw not in QOS_EVENT_DEADLOCKS


def subscription_event_callbacks():
    """``SubscriptionEventCallbacks`` for a subscription: rclpy's defaults where
    :func:`qos_events_allowed`, none otherwise."""
    from rclpy.event_handler import SubscriptionEventCallbacks
    return SubscriptionEventCallbacks(use_default_callbacks=qos_events_allowed())


def publisher_event_callbacks():
    """``PublisherEventCallbacks`` for a publisher: rclpy's defaults (an incompatible-QoS
    warning) where :func:`qos_events_allowed`, none otherwise."""
    from rclpy.event_handler import PublisherEventCallbacks
    return PublisherEventCallbacks(use_default_callbacks=qos_events_allowed())


# -- keep-all publishers refuse a sample when their history is full -------------------------------

#: A keep-all publisher gives up on subscribers that have not acknowledged for this long (s).
STALL_TIMEOUT_S = 10.0


def publish_waiting(publisher, msg, timeout_s: float = STALL_TIMEOUT_S, stop=lambda: False) -> bool:
    """Publish on a keep-all publisher, waiting while its history is full.

    Fast DDS blocks a keep-all ``publish`` for the reliability's ``max_blocking_time`` (100 ms)
    when the history holds only samples reliable subscribers have not acknowledged, then refuses
    it (rclpy raises ``RCLError``). Retry until they catch up; return False after ``timeout_s``
    without progress or when ``stop()`` says so.
    """
    from rclpy.impl.implementation_singleton import rclpy_implementation

    deadline = None
    while True:
        try:
            publisher.publish(msg)
            return True
        except rclpy_implementation.RCLError:
            deadline = deadline or time.monotonic() + timeout_s
            if stop() or time.monotonic() > deadline:
                return False
            time.sleep(0.001)


# -- empty shared-memory port files ---------------------------------------------------------------

SHM_DIR = '/dev/shm'
#: A port segment; not its ``_el`` lock file, which is empty by design.
PORT_SEGMENT = re.compile(r'fastrtps_port(\d+)')
#: The creator sizes the file microseconds after creating it; an empty one this old (seconds,
#: far beyond any descheduling of a live process) was left by a process that died.
STALE_AFTER_S = 2.0
#: RTPS port mapping (DDSI-RTPS 9.6.1.1, Fast DDS defaults): domain d owns ports
#: PORT_BASE + DOMAIN_GAIN * d up to the next domain's.
PORT_BASE, DOMAIN_GAIN = 7400, 250
SHM_CLEANUP_ENV = 'TACTILE_SHM_CLEANUP'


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
    skipped (another process may be cleaning up too). Nothing is removed when
    ``$TACTILE_SHM_CLEANUP`` is ``off``.
    """
    if os.environ.get(SHM_CLEANUP_ENV, 'on').strip().lower() in ('off', '0', 'false'):
        return []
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


# -- the project's Fast DDS profile --------------------------------------------------------------

PROFILE_ENV = 'TACTILE_FASTDDS_PROFILE'
#: The variables through which a user names their own Fast DDS XML (2.x reads the first).
PROFILE_FILE_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
#: Fast DDS also loads this file from the working directory by itself.
CWD_PROFILE = 'DEFAULT_FASTRTPS_PROFILES.xml'
PROFILE_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'fastdds_profile.xml')


def profile_to_load(environ=None, cwd: str | None = None) -> str | None:
    """The XML profile this process should hand Fast DDS, or None to leave Fast DDS alone.

    The project's profile (:data:`PROFILE_PATH`: shared memory with a segment that holds a
    publisher's whole history of 64 x 64 images, UDP discovery on the loopback only) applies
    when ``$TACTILE_FASTDDS_PROFILE`` is not ``off``, the user has named no profile of their own
    (:data:`PROFILE_FILE_VARS`, a :data:`CWD_PROFILE` in the working directory), has not chosen
    Fast DDS's builtin transports (``FASTDDS_BUILTIN_TRANSPORTS``, e.g. ``UDPv4`` between
    containers), and discovery is on the local host (``ROS_AUTOMATIC_DISCOVERY_RANGE`` unset or
    ``LOCALHOST``): a robot that talks to other hosts keeps Fast DDS's own transports.
    """
    env = os.environ if environ is None else environ
    if env.get(PROFILE_ENV, 'on').strip().lower() in ('off', '0', 'false'):
        return None
    if any(env.get(v) for v in PROFILE_FILE_VARS) or env.get('FASTDDS_BUILTIN_TRANSPORTS'):
        return None
    if env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST').strip().upper() != 'LOCALHOST':
        return None
    if os.path.exists(os.path.join(cwd or os.getcwd(), CWD_PROFILE)):
        return None
    return PROFILE_PATH


def apply_profile(environ=None) -> str | None:
    """Set ``FASTRTPS_DEFAULT_PROFILES_FILE`` to :func:`profile_to_load`'s answer (before the
    middleware starts); return the path, or None when the user's choice stands."""
    env = os.environ if environ is None else environ
    path = profile_to_load(env)
    if path is not None:
        env[PROFILE_FILE_VARS[0]] = path
    return path


# -- how many participants a complete discovery must show -----------------------------------------

#: RTPS well-known port offsets (DDSI-RTPS 9.6.1.1, Fast DDS defaults): a participant with id p
#: receives discovery traffic on PORT_BASE + DOMAIN_GAIN * d + METATRAFFIC_UNICAST + 2 p.
METATRAFFIC_UNICAST, PARTICIPANT_GAIN = 10, 2
PROC_NET_UDP = ('/proc/net/udp', '/proc/net/udp6')
PARTICIPANT_COUNT_ENV = 'TACTILE_PARTICIPANT_COUNT'


def local_participants(domain: int, proc_files=PROC_NET_UDP) -> int | None:
    """How many DDS participants of ``domain`` run on this host (this process's included): the
    distinct metatraffic unicast UDP ports of the domain that are bound, from the kernel's
    socket table (a dead process's port is released with it, unlike a /dev/shm file).

    None when it cannot be told (no ``/proc/net/udp``, ``$TACTILE_PARTICIPANT_COUNT`` is
    ``off``). A participant that does not use UDP (a shared-memory-only transport
    configuration) is not counted: compare with a lower bound only.
    """
    if os.environ.get(PARTICIPANT_COUNT_ENV, 'on').strip().lower() in ('off', '0', 'false'):
        return None
    first = PORT_BASE + DOMAIN_GAIN * domain + METATRAFFIC_UNICAST
    last = PORT_BASE + DOMAIN_GAIN * (domain + 1)
    ports, readable = set(), False
    for path in proc_files:
        try:
            with open(path) as f:
                lines = f.readlines()[1:]
        except OSError:
            continue
        readable = True
        for line in lines:
            fields = line.split()
            if len(fields) < 4 or fields[3] != '07':       # 07: a bound UDP socket (unconnected)
                continue
            port = int(fields[1].rpartition(':')[2], 16)
            if first <= port < last and (port - first) % PARTICIPANT_GAIN == 0:
                ports.add(port)
    return len(ports) if readable else None


def participant_of(gid) -> bytes:
    """The participant GUID prefix (its first 12 bytes) of an endpoint gid (rmw's 16 bytes)."""
    return bytes(gid)[:12]


# -- a one-shot tool's teardown ----------------------------------------------------------------

TOOL_TEARDOWN_ENV = 'TACTILE_TOOL_TEARDOWN_S'
TOOL_TEARDOWN_S = 5.0


def bound_teardown(seconds: float | None = None) -> None:
    """Arm the end of a one-shot tool whose answer is printed and flushed, before its teardown
    (executor shutdown, node destruction, context shutdown): if the process still runs
    ``seconds`` later (default ``$TACTILE_TOOL_TEARDOWN_S``, 5; 0 disables), every thread's
    Python stack goes to stderr and the process ends with exit code 1. faulthandler's own
    thread does it: the hang it bounds holds the GIL, so no Python thread could."""
    import faulthandler

    if seconds is None:
        seconds = float(os.environ.get(TOOL_TEARDOWN_ENV, TOOL_TEARDOWN_S))
    if seconds > 0:
        faulthandler.dump_traceback_later(seconds, exit=True)


WORKAROUNDS = (
    Workaround(
        name='no QoS event handlers',
        problem='A Fast DDS receive thread holds the DataReader mutex while it reports a lost '
                'sample and waits for the rmw event mutex, which the executor holds in '
                'take_event while it waits for the DataReader mutex: an AB-BA deadlock that '
                'hangs the node for good, deaf to SIGINT (publishers\' events take the same '
                'locks).',
        upstream='ros2/rmw_fastrtps#890 (fixed after 8.4.3)',
        applies_to='rmw_fastrtps_cpp / rmw_fastrtps_dynamic_cpp 8.4.3',
        switch=f'{QOS_EVENTS_ENV}=auto|on|off',
        where='fastdds.qos_events_allowed, fastdds.subscription_event_callbacks, '
              'fastdds.publisher_event_callbacks'),
    Workaround(
        name='keep-all publish retried',
        problem='A KEEP_ALL reliable publisher whose history holds only unacknowledged samples '
                'blocks for max_blocking_time (100 ms), then refuses the sample (RCLError).',
        upstream='Fast DDS documented behaviour: ReliabilityQosPolicy.max_blocking_time '
                 '(fast-dds.docs.eprosima.com, "ReliabilityQosPolicy")',
        applies_to='Fast DDS 2.14.5 (rmw_fastrtps_cpp 8.4.3)',
        switch='none: only keep-all publishers (reliable_input, replay --rate 0) use it',
        where='fastdds.publish_waiting'),
    Workaround(
        name='empty port files removed',
        problem='A process killed between creating /dev/shm/fastrtps_port<N> and sizing it '
                'leaves an empty file; Boost.Interprocess then waits for it to get a size in a '
                'loop without a timeout, so every participant that opens the port hangs in '
                'Node(), holding the GIL. `fastdds shm clean` does not remove it.',
        upstream='none fixed; the same Boost open loop on a port segment: eProsima/Fast-DDS#3878',
        applies_to='Fast DDS 2.14.5 shared-memory transport (Boost.Interprocess bundled)',
        switch=f'{SHM_CLEANUP_ENV}=on|off',
        where='fastdds.remove_stale_empty_ports (from env.apply_ros_defaults)'),
    Workaround(
        name='Fast DDS profile',
        problem='Fast DDS\'s default shared-memory segment (512 kB) holds 31 images of 64 x 64, '
                'a third of a publisher\'s history (depth 100); the profile sizes it for the '
                'whole history. Its effect on the CPU per message is measured by '
                'benchmarks/bench_node_cost.py (docs/ros_graph.md, "Cost per message"). A '
                'participant learns another one from that one\'s periodic announcement, which '
                'comes every 3 s: the profile announces every 0.25 s, so a new node or tool '
                'discovers the graph within 0.25 s instead of after a stall of up to 3 s '
                '(benchmarks/bench_discovery.py measures both and the CPU it costs).',
        upstream='Fast DDS documented configuration: SharedMemTransportDescriptor segment_size, '
                 'DiscoverySettings leaseAnnouncement (default 3 s), XML profiles '
                 '(fast-dds.docs.eprosima.com, "Shared Memory Transport", "Discovery settings", '
                 '"XML profiles"); rmw_fastrtps README "Full QoS configuration"',
        applies_to='Fast DDS 2.14.5 (rmw_fastrtps_cpp 8.4.3)',
        switch=f'{PROFILE_ENV}=on|off; any FASTRTPS_DEFAULT_PROFILES_FILE / '
               'FASTDDS_DEFAULT_PROFILES_FILE / FASTDDS_BUILTIN_TRANSPORTS of the user wins',
        where='fastdds.profile_to_load, fastdds.apply_profile (from env.apply_ros_defaults)'),
    Workaround(
        name='discovery is complete when every local participant is seen',
        problem='A new participant discovers each other one within ~0.1 s or after a stall '
                'until that one\'s next periodic announcement (3 s by default, 0.25 s with the '
                'project\'s profile), '
                'so a one-shot tool without a daemon (ros2cli keeps one) could only tell a '
                'complete graph from a stalled one by waiting out the stall every time. The '
                'bound discovery ports of the domain say how many participants run on this host: '
                'once that many are seen (by the GUID prefixes of their endpoints) and the graph '
                'is quiet, it is complete.',
        upstream='Fast DDS SPDP: initial announcements, then every '
                 'leaseDuration_announcementperiod (3 s); ros2cli answers from its daemon',
        applies_to='Fast DDS 2.14.5 UDP discovery (rmw_fastrtps_cpp 8.4.3), Linux /proc',
        switch=f'{PARTICIPANT_COUNT_ENV}=on|off (off: wait for the graph to be unchanged for '
               'the settle period, as before)',
        where='fastdds.local_participants, fastdds.participant_of'),
    Workaround(
        name='one-shot tools bound their teardown',
        problem='Deleting the participant (rmw destroy_participant -> DomainParticipant::'
                'set_listener(nullptr), infinite timeout) holds the participant\'s listener '
                'mutex and spins at 100 % of a core waiting for a listener callback in flight; '
                'a callback in flight at that moment (a remote participant leaving, e.g. another '
                'tool ending) needs that mutex to finish: a livelock that lasted 23 min in a '
                'suite run (`tactile inspect param list` had printed its answer; gdb showed the '
                'three threads), holding the GIL. A tool ends 5 s into its teardown with exit '
                'code 1 and every thread\'s Python stack on stderr instead of never.',
        upstream='eProsima/Fast-DDS#6513 (set_listener busy-spins with its default infinite '
                 'timeout; open)',
        applies_to='Fast DDS 2.14.5 (the rmw_fastrtps_cpp 8.4.3 wheel), rclpy 7.1.6',
        switch=f'{TOOL_TEARDOWN_ENV}=<seconds> (0: no bound)',
        where='fastdds.bound_teardown (tactile inspect)'),
)
