"""The CDR bytes of ``sensor_msgs/Image`` and ``std_msgs/Header``, read and written without rclpy.

A node that subscribes raw (``raw=True``: the serialized message as ``bytes``) and publishes
bytes skips rclpy's message objects: reading an Image here costs a few struct reads and a
zero-copy numpy view of its data, where deserialising one 64 x 64 image costs ~35 us and
converting it ~20 us. The layout is plain CDR (XCDR1) as ROS 2 serialises it: a 4-byte
encapsulation header (``00 01 00 00`` little endian, ``00 00 00 00`` big endian), then the fields
in declaration order, each aligned to its size relative to the byte after the encapsulation;
strings are a uint32 length that counts the terminating NUL, the characters and the NUL;
sequences a uint32 count and the elements. Padding bytes are written as zeros (rclpy leaves
them uninitialised, so its bytes can differ from these only there).

::

    Header: int32 sec | uint32 nanosec | string frame_id
    Image:  Header | uint32 height | uint32 width | string encoding | uint8 is_bigendian |
            uint32 step | uint8[] data

Pure Python + numpy; every reader raises :class:`CdrError` (``reason`` ``'cdr'``) on bytes that
are not such a message instead of reading past them.
"""

from __future__ import annotations

import struct

import numpy as np

ENCAPSULATION_LE = b'\x00\x01\x00\x00'
ENCAPSULATION_BE = b'\x00\x00\x00\x00'
#: Offset of the Header's stamp in any message that starts with a std_msgs/Header.
STAMP_OFFSET = 4

_LE = {'stamp': struct.Struct('<iI'), 'u32': struct.Struct('<I'), 'u32x2': struct.Struct('<II'),
       'u32x3': struct.Struct('<III'), 'head': struct.Struct('<iII')}
_BE = {k: struct.Struct('>' + s.format[1:]) for k, s in _LE.items()}


class CdrError(ValueError):
    """Bytes that are not the CDR of the expected message (truncated, bad lengths, bad header).
    ``reason`` is the drop-counter key, like the ``reason`` of
    :class:`tactile_common.ros.conversions.MessageError`."""

    reason = 'cdr'


def _align4(p: int) -> int:
    # alignment counts from the byte after the 4-byte encapsulation, itself 4-aligned
    return (p + 3) & ~3


def _structs(buf) -> dict:
    if len(buf) < 4 or buf[0] != 0 or buf[1] not in (0, 1):
        head = bytes(buf[:4]).hex(' ') or 'nothing'
        raise CdrError(f'not a CDR message (encapsulation {head}, expected 00 01 or 00 00)')
    return _LE if buf[1] == 1 else _BE


def _string(buf, p: int, n: int, what: str) -> str:
    """The ``n``-byte CDR string (NUL included) at ``p``."""
    if n < 1 or p + n > len(buf) or buf[p + n - 1] != 0:
        raise CdrError(f'{what}: bad string length {n} at byte {p} of {len(buf)}')
    return bytes(buf[p:p + n - 1]).decode('utf-8', 'replace')


class HeaderView:
    """A ``std_msgs/Header`` read from CDR: ``sec``, ``nanosec``, ``frame_id`` and ``end`` (the
    offset just after it, where a message that starts with a Header continues)."""

    __slots__ = ('end', 'frame_id', 'nanosec', 'sec')

    def __init__(self, sec: int, nanosec: int, frame_id: str, end: int):
        self.sec, self.nanosec, self.frame_id, self.end = sec, nanosec, frame_id, end

    @property
    def stamp_ns(self) -> int:
        return self.sec * 1_000_000_000 + self.nanosec


def read_header(buf) -> HeaderView:
    """The ``std_msgs/Header`` at the start of the CDR bytes ``buf`` (a Header, Image,
    PoseStamped, ... message). Costs about a microsecond."""
    s = _structs(buf)
    if len(buf) < 16:
        raise CdrError(f'header: {len(buf)} bytes, a Header needs at least 17')
    sec, nanosec, n = s['head'].unpack_from(buf, 4)
    return HeaderView(sec, nanosec, _string(buf, 16, n, 'header.frame_id'), 16 + n)


class ImageView:
    """A ``sensor_msgs/Image`` read from CDR: the header fields, ``height``, ``width``,
    ``encoding``, ``is_bigendian``, ``step`` and ``data`` (a zero-copy ``memoryview`` of the
    pixel bytes inside ``buf``; valid while ``buf`` lives)."""

    __slots__ = (
        'data',
        'data_offset',
        'encoding',
        'frame_id',
        'height',
        'is_bigendian',
        'nanosec',
        'sec',
        'step',
        'width',
    )

    @property
    def stamp_ns(self) -> int:
        return self.sec * 1_000_000_000 + self.nanosec


def read_image(buf) -> ImageView:
    """Parse the CDR bytes of a ``sensor_msgs/Image`` (``bytes``, ``bytearray`` or memoryview).

    Only the framing is checked here (lengths inside the buffer); what the fields mean (the
    encoding, ``step * height == len(data)``, ...) is the caller's to judge, e.g.
    :func:`tactile_common.ros.conversions.image_view_to_array`.
    """
    s = _structs(buf)
    size = len(buf)
    if size < 16:
        raise CdrError(f'image: {size} bytes, too short for a header')
    v = ImageView()
    v.sec, v.nanosec, n = s['head'].unpack_from(buf, 4)
    v.frame_id = _string(buf, 16, n, 'header.frame_id')
    p = _align4(16 + n)
    if p + 12 > size:
        raise CdrError(f'image: truncated after the header ({size} bytes)')
    v.height, v.width, n = s['u32x3'].unpack_from(buf, p)
    p += 12
    v.encoding = _string(buf, p, n, 'encoding')
    p += n
    if p + 1 > size:
        raise CdrError(f'image: truncated before is_bigendian ({size} bytes)')
    v.is_bigendian = buf[p]
    p = _align4(p + 1)
    if p + 8 > size:
        raise CdrError(f'image: truncated before step ({size} bytes)')
    v.step, n = s['u32x2'].unpack_from(buf, p)
    p += 8
    if p + n > size:
        raise CdrError(f'image: data of {n} bytes at byte {p} overruns the {size}-byte message')
    v.data_offset = p
    v.data = memoryview(buf)[p:p + n]
    return v


def header_bytes(sec: int, nanosec: int, frame_id: str | bytes) -> bytes:
    """The CDR (little endian) of a ``std_msgs/Header``; ``frame_id`` as str or UTF-8 bytes."""
    fid = frame_id.encode('utf-8') if isinstance(frame_id, str) else frame_id
    return b''.join((ENCAPSULATION_LE, _LE['head'].pack(sec, nanosec, len(fid) + 1), fid, b'\0'))


def image_layout(frame_id: str, height: int, width: int, encoding: str, step: int,
                 data_len: int, is_bigendian: int = 0) -> tuple[bytearray, int, list[int]]:
    """A little-endian Image CDR with a zero stamp and zero data: ``(buffer, data_offset,
    padding)`` where ``padding`` lists the offsets of the alignment padding bytes."""
    fid, enc = frame_id.encode('utf-8'), encoding.encode('utf-8')
    parts = [ENCAPSULATION_LE, _LE['head'].pack(0, 0, len(fid) + 1), fid, b'\0']
    padding = []

    def pad(p):
        q = _align4(p)
        padding.extend(range(p, q))
        parts.append(b'\0' * (q - p))
        return q

    p = pad(16 + len(fid) + 1)
    parts += [_LE['u32x3'].pack(height, width, len(enc) + 1), enc, b'\0',
              bytes((1 if is_bigendian else 0,))]
    p = pad(p + 12 + len(enc) + 2)
    parts.append(_LE['u32x2'].pack(step, data_len))
    p += 8
    buf = bytearray(b''.join(parts))
    buf.extend(bytes(data_len))
    return buf, p, padding


class ImageWriter:
    """Serialises ``sensor_msgs/Image`` 32FC1 ``rows x cols`` messages of one ``frame_id`` into a
    buffer built once: each :meth:`serialize` writes only the stamp and the pixels and returns
    the bytes to publish (``Publisher.publish`` accepts them).

    Args:
        frame_id: the header's frame_id (skin frame, or the measurement-space fingerprint).
        rows, cols: image shape; ``step`` = 4 * cols, little-endian float32 pixels.
    """

    def __init__(self, frame_id: str, rows: int, cols: int):
        self.frame_id, self.shape = frame_id, (int(rows), int(cols))
        self._buf, self.data_offset, self.padding = image_layout(
            frame_id, rows, cols, '32FC1', 4 * cols, 4 * rows * cols)
        self._pixels = np.frombuffer(self._buf, dtype='<f4', offset=self.data_offset,
                                     count=rows * cols).reshape(rows, cols)

    def serialize(self, values: np.ndarray, sec: int, nanosec: int) -> bytes:
        """Bytes of the image ``values`` (shape ``(rows, cols)`` or any shape of that size,
        cast to float32) stamped ``sec``/``nanosec``."""
        _LE['stamp'].pack_into(self._buf, STAMP_OFFSET, sec, nanosec)
        self._pixels[...] = values.reshape(self.shape)
        return bytes(self._buf)


class StampedTemplate:
    """The CDR bytes of a message that starts with a ``std_msgs/Header`` (Image, Header,
    PoseStamped, ... serialised once, e.g. by ``rclpy.serialization.serialize_message``) whose
    stamp :meth:`with_stamp` rewrites in place: a precomputed message published at its
    acquisition time for the cost of one copy."""

    __slots__ = ('_buf', '_stamp')

    def __init__(self, cdr: bytes):
        s = _structs(cdr)
        if len(cdr) < 12:
            raise CdrError(f'{len(cdr)} bytes: too short for a stamp')
        self._buf = bytearray(cdr)
        self._stamp = s['stamp']

    def with_stamp(self, sec: int, nanosec: int) -> bytes:
        """The message's bytes with the stamp ``sec``/``nanosec`` (kept for :attr:`stamp`)."""
        self._stamp.pack_into(self._buf, STAMP_OFFSET, sec, nanosec)
        return bytes(self._buf)

    @property
    def stamp(self) -> tuple[int, int]:
        """``(sec, nanosec)`` last written (the serialised one at first)."""
        return self._stamp.unpack_from(self._buf, STAMP_OFFSET)
