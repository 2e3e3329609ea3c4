"""Write live messages (topic, type, CDR bytes, receive time) into a rosbag2 MCAP bag.

Pure Python on top of ``rosbags`` (no rclpy): the ``record`` CLI feeds it the raw payloads of
``raw=True`` subscriptions, tests feed it bytes directly.

Crash safety. ``rosbags`` keeps the current MCAP chunk in memory until it exceeds 1 MiB and
writes the chunk index, the summary, the footer and ``metadata.yaml`` only in ``close()``.
:class:`BagRecorder` additionally writes the pending chunk and flushes the file every
``flush_interval_s``, so after a SIGKILL the ``.mcap`` holds, in complete chunks, every message
received up to the last flush, but has no footer and the directory has no ``metadata.yaml``
(there is no fsync: a power loss can also lose what the OS had not written yet). Neither
``rosbags`` nor ``ros2 bag play`` opens such a bag; :func:`recover_bag` (``record --recover``)
streams the intact records with the ``mcap`` library and writes a new, complete bag.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable, Sequence

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_typestore

#: rosbag2 stores an infinite duration (deadline, lifespan, lease) as this (sec, nsec).
_INFINITE = QosTime(sec=9223372036, nsec=854775807)


class BagWriteError(ValueError):
    """The bag cannot be created or a message does not fit it (unknown type, unknown topic)."""


def make_qos(reliability: str = 'reliable', durability: str = 'volatile', depth: int = 10,
             history: str = 'keep_last') -> Qos:
    """A rosbags QoS profile from policy names (``'reliable'``/``'best_effort'``,
    ``'volatile'``/``'transient_local'``, ``'keep_last'``/``'keep_all'``); other policies default.
    """
    try:
        return Qos(history=QosHistory[history.upper()], depth=int(depth),
                   reliability=QosReliability[reliability.upper()],
                   durability=QosDurability[durability.upper()],
                   deadline=_INFINITE, lifespan=_INFINITE,
                   liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=_INFINITE,
                   avoid_ros_namespace_conventions=False)
    except KeyError as exc:
        raise BagWriteError(f'unknown QoS policy value {exc.args[0]!r}') from None


class BagRecorder:
    """Append messages to a new rosbag2 (metadata version 9, MCAP storage, Jazzy types).

    Use as a context manager or call :meth:`close`; ``close`` writes the MCAP summary and
    ``metadata.yaml`` and is idempotent.

    Args:
        path: bag directory to create; must not exist.
        flush_interval_s: close the pending chunk and flush the file when a message arrives this
            long (in its receive time) after the previous flush, or at a :meth:`tick` that
            late; bounds what a SIGKILL loses. ``0`` flushes after every message (slow).
    """

    def __init__(self, path: str | os.PathLike, *, flush_interval_s: float = 1.0):
        if flush_interval_s < 0:
            raise BagWriteError(f'flush interval must be >= 0 s, got {flush_interval_s}')
        self.path = Path(path)
        if self.path.exists():
            raise BagWriteError(f'{self.path}: already exists, not overwriting')
        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections = {}
        self._flush_interval_ns = int(flush_interval_s * 1e9)
        self._last_flush_ns: int | None = None
        self._pending = False
        self.counts: dict[str, int] = {}
        self.closed = False

    @property
    def topics(self) -> list[str]:
        return list(self._connections)

    def add_topic(self, topic: str, msgtype: str, offered_qos: Sequence[Qos] = ()) -> None:
        """Register ``topic`` with ROS type name ``msgtype`` (``pkg/msg/Name``) before writing."""
        if topic in self._connections:
            raise BagWriteError(f'topic {topic} is already in the bag')
        if msgtype not in self._typestore.fielddefs:
            raise BagWriteError(f'message type {msgtype!r} of {topic} is not a ROS 2 Jazzy type')
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self._typestore, offered_qos_profiles=list(offered_qos))
        self.counts[topic] = 0

    def write(self, topic: str, cdr: bytes, t_ns: int) -> None:
        """Append one CDR-serialized message received at ``t_ns`` (ns since the epoch)."""
        try:
            conn = self._connections[topic]
        except KeyError:
            raise BagWriteError(f'topic {topic} was not added to the bag') from None
        self._writer.write(conn, int(t_ns), cdr)
        self.counts[topic] += 1
        self._pending = True
        if self._last_flush_ns is None:
            self._last_flush_ns = int(t_ns)
        self.tick(int(t_ns))

    def tick(self, now_ns: int) -> None:
        """Flush if messages are pending and ``flush_interval_s`` passed since the last flush;
        call it periodically (``now_ns`` on the receive-time clock) so a quiet topic's last
        messages reach the disk too."""
        if (self._pending and self._last_flush_ns is not None
                and now_ns - self._last_flush_ns >= self._flush_interval_ns):
            self.flush()
            self._last_flush_ns = now_ns

    def flush(self) -> None:
        """Write the pending chunk (complete, with its message index) and flush the file.

        Uses the rosbags 0.11 MCAP storage internals (pinned in requirements.txt): the public API
        only writes chunks of >= 1 MiB.
        """
        storage = self._writer.storage
        if storage is None:
            return
        if storage.chunk.bio.tell():
            storage.close_chunk()
        storage.bio.flush()
        self._pending = False

    def close(self) -> None:
        """Finish the MCAP file and write ``metadata.yaml``."""
        if not self.closed:
            self.closed = True
            self._writer.close()

    def __enter__(self) -> 'BagRecorder':
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def bag_mcap_file(path: str | os.PathLike) -> Path:
    """The ``.mcap`` of a bag directory (or the file itself); raises BagWriteError if none."""
    p = Path(path)
    if p.is_file():
        return p
    files = sorted(p.glob('*.mcap')) if p.is_dir() else []
    if len(files) != 1:
        raise BagWriteError(f'{p}: expected one .mcap file, found {len(files)}')
    return files[0]


def _iter_intact_records(mcap_path: Path) -> Iterable[object]:
    """Records of an MCAP file up to the first truncated or corrupt one."""
    from mcap.exceptions import McapError
    from mcap.stream_reader import StreamReader

    with open(mcap_path, 'rb') as f:
        records = StreamReader(f, validate_crcs=True).records
        while True:
            try:
                yield next(records)
            except StopIteration:
                return
            except (McapError, EOFError, ValueError, IndexError, KeyError, OSError):
                return  # torn tail: the chunk being written when the process died


def recover_bag(src: str | os.PathLike, dst: str | os.PathLike) -> dict[str, int]:
    """Copy every intact message of a possibly unfinished bag ``src`` into a new bag ``dst``.

    ``src`` is a bag directory or its ``.mcap`` file, e.g. left behind by a SIGKILLed
    ``record``. Returns the message count per topic written to ``dst``.
    """
    from mcap.records import Channel, Message, Schema

    schemas: dict[int, str] = {}
    channels: dict[int, Channel] = {}
    out = BagRecorder(dst, flush_interval_s=3600.0)
    try:
        for rec in _iter_intact_records(bag_mcap_file(src)):
            if isinstance(rec, Schema):
                schemas[rec.id] = rec.name
            elif isinstance(rec, Channel) and rec.id not in channels:
                channels[rec.id] = rec
                qos = parse_qos(rec.metadata.get('offered_qos_profiles', ''))
                out.add_topic(rec.topic, schemas[rec.schema_id], qos)
            elif isinstance(rec, Message) and rec.channel_id in channels:
                out.write(channels[rec.channel_id].topic, rec.data, rec.log_time)
    finally:
        out.close()
    return dict(out.counts)
