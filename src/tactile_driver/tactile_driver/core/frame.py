"""The skin's serial frame format: an encoder and an incremental, resynchronising decoder.

One frame on the wire (all integers little endian; docs/bring_your_own_skin.md section 2 has the
same table)::

    offset size  field
    0      4     sync word  A5 5A C3 3C
    4      1     version    1
    5      1     payload type: 0 image float32 N, 1 image uint16 counts, 2 measurements float32,
                               3 measurement spec (UTF-8 JSON), 4 measurements int16 ADC counts,
                               5 measurements int32 ADC counts
    6      2     rows       (image: N; measurements: 1; spec: 1)
    8      2     cols       (image: N; measurements: m; spec: byte length of the JSON)
    10     2     ADC bits b for types 4 and 5 (1..16 / 1..32); reserved 0 otherwise
    12     4     sequence number (uint32, +1 per frame, wraps)
    16     8     device timestamp, nanoseconds of the device's own clock (uint64)
    24     4     scale, float32: newtons per count for type 1 (1.0 otherwise)
    28     4     payload length in bytes (must equal rows * cols * element size; + 8 for types
                 4 and 5)
    32     4     header CRC32 of bytes 0..31
    36     L     payload: row-major rows x cols (float32 / uint16) or the spec text; types 4 and
                 5: float64 scale (y units per count), then m signed counts (int16 / int32)
    36+L   4     frame CRC32 of bytes 0..36+L-1

**ADC counts (types 4, 5)** carry a measurement chain's codes (``tactile_cs.core.chain``, step
6): ``c_i`` in ``[-2**(b-1), 2**(b-1) - 1]`` and the decoded measurement is
``y_i = (c_i + 1/2) * scale`` computed in float64 (then float32, like type 2), exactly what
``MeasurementChain.measure`` returns as ``ChainOutput.y`` for ``ChainOutput.counts`` and
``ChainOutput.scale``. The scale travels as float64 in the payload (the header's float32 field
would round it, and y would then differ from the chain's in the last bit); the header's scale
field is written 1.0 and ignored. A frame with a code outside its b bits or a scale that is not
finite and positive passes both CRCs but is refused (``bad_payload.range``,
``bad_payload.scale``).

The header CRC lets the decoder reject a corrupted length at once instead of waiting for up to
megabytes that never come; the frame CRC covers everything. CRC32 is ``zlib.crc32`` (IEEE 802.3,
the CRC of Ethernet, zip and PNG; every microcontroller SDK has it).

:class:`FrameDecoder` is fed arbitrary chunks of bytes and yields only frames whose both CRCs
match and whose header is consistent; on any mismatch it skips one byte and searches for the
next sync word, so no good frame after the damage is lost. It counts what it threw away.
"""

from __future__ import annotations

import struct
import zlib
from collections import Counter
from dataclasses import dataclass

import numpy as np

SYNC = b'\xa5\x5a\xc3\x3c'
VERSION = 1
HEADER = struct.Struct('<4sBBHHHIQfI')        # everything before the header CRC
HEADER_SIZE = HEADER.size + 4                 # 36 bytes incl. header CRC
CRC = struct.Struct('<I')
TRAILER_SIZE = 4

IMAGE_F32, IMAGE_U16, MEASUREMENTS_F32, SPEC_JSON = 0, 1, 2, 3
MEASUREMENTS_I16, MEASUREMENTS_I32 = 4, 5
PAYLOAD_TYPES = {IMAGE_F32: 'image_f32', IMAGE_U16: 'image_u16',
                 MEASUREMENTS_F32: 'measurements_f32', SPEC_JSON: 'spec_json',
                 MEASUREMENTS_I16: 'measurements_i16', MEASUREMENTS_I32: 'measurements_i32'}
_ELEMENT = {IMAGE_F32: '<f4', IMAGE_U16: '<u2', MEASUREMENTS_F32: '<f4', SPEC_JSON: 'u1',
            MEASUREMENTS_I16: '<i2', MEASUREMENTS_I32: '<i4'}
#: the ADC-count measurement types and the most bits each element carries
COUNT_TYPES = {MEASUREMENTS_I16: 16, MEASUREMENTS_I32: 32}
#: every payload type that the driver publishes as tactile/measurements
MEASUREMENT_TYPES = (MEASUREMENTS_F32, MEASUREMENTS_I16, MEASUREMENTS_I32)
COUNT_SCALE = struct.Struct('<d')             # the float64 scale that starts a counts payload
#: Largest array side the decoder accepts (a 1024 x 1024 skin, 4 MiB of float32).
MAX_SIDE = 1024
#: Largest payload (bytes): a 1024 x 1024 float32 image; the spec JSON is far smaller.
MAX_PAYLOAD = 4 * MAX_SIDE * MAX_SIDE
MAX_SPEC_BYTES = 65536
SEQ_MOD = 2 ** 32


@dataclass(frozen=True)
class Frame:
    """One decoded frame. ``data`` is ``(rows, cols)`` float32 newtons for images (uint16 counts
    already multiplied by ``scale``), ``(1, m)`` float32 for measurements (ADC counts already
    turned into ``(c + 1/2) * scale``), ``bytes`` for a spec. For ADC counts ``counts`` holds the
    ``(1, m)`` int32 codes and ``bits`` their ADC resolution (None and 0 otherwise)."""
    payload_type: int
    seq: int
    device_time_ns: int
    rows: int
    cols: int
    scale: float
    data: object
    counts: np.ndarray | None = None
    bits: int = 0

    @property
    def kind(self) -> str:
        return PAYLOAD_TYPES[self.payload_type]


def _crc(data) -> int:
    return zlib.crc32(data) & 0xFFFFFFFF


def count_range(bits: int) -> tuple[int, int]:
    """The codes of a ``bits``-bit ADC, ``(-2**(bits-1), 2**(bits-1) - 1)`` (the chain's)."""
    half = 1 << (bits - 1)
    return -half, half - 1


def encode_frame(payload_type: int, seq: int, device_time_ns: int, data, scale: float = 1.0,
                 bits: int | None = None) -> bytes:
    """Bytes of one frame.

    Args:
        payload_type: :data:`IMAGE_F32`, :data:`IMAGE_U16`, :data:`MEASUREMENTS_F32`,
            :data:`SPEC_JSON`, :data:`MEASUREMENTS_I16` or :data:`MEASUREMENTS_I32`.
        seq: sequence number, taken modulo 2**32.
        device_time_ns: device clock, nanoseconds (0 <= t < 2**64).
        data: ``(N, N)`` array (newtons for float32; counts for uint16), ``(m,)`` / ``(1, m)``
            measurements (integer ADC codes for the count types), or ``str``/``bytes`` spec
            JSON.
        scale: newtons per count (uint16 images); y units per count for the ADC count types
            (``ChainOutput.scale``, sent as float64).
        bits: ADC bits of the count types (1..16 for int16, 1..32 for int32): every code must
            lie in :func:`count_range`.
    """
    header_scale, prefix, reserved = float(scale), b'', 0
    if payload_type in COUNT_TYPES:
        limit = COUNT_TYPES[payload_type]
        if bits is None or isinstance(bits, bool) or not 1 <= int(bits) <= limit:
            raise ValueError(f'{PAYLOAD_TYPES[payload_type]} needs bits in 1..{limit}, '
                             f'got {bits!r}')
        scale = float(scale)
        if not (np.isfinite(scale) and scale > 0):
            raise ValueError(f'ADC counts need a finite positive scale, got {scale!r}')
        a = np.asarray(data)
        lo, hi = count_range(int(bits))
        if a.dtype.kind not in 'ui' or (a.size and (a.min() < lo or a.max() > hi)):
            raise ValueError(f'{bits}-bit ADC counts must be integers in {lo}..{hi}')
        header_scale, prefix, reserved = 1.0, COUNT_SCALE.pack(scale), int(bits)
    if payload_type == SPEC_JSON:
        payload = data.encode('utf-8') if isinstance(data, str) else bytes(data)
        rows, cols = 1, len(payload)
        if cols > MAX_SPEC_BYTES:
            raise ValueError(f'spec is {cols} bytes, more than {MAX_SPEC_BYTES}')
    elif payload_type in _ELEMENT:
        a = np.asarray(data)
        if payload_type in MEASUREMENT_TYPES:
            a = a.reshape(1, -1)
        if a.ndim != 2 or not (1 <= a.shape[0] <= MAX_SIDE
                               and 1 <= a.shape[1] <= MAX_SIDE * MAX_SIDE):
            raise ValueError(f'cannot encode an array of shape {a.shape}')
        if payload_type == IMAGE_U16:
            if a.dtype.kind not in 'ui' or a.min() < 0 or a.max() > 0xFFFF:
                raise ValueError('uint16 payload needs integer counts in 0..65535')
        payload = prefix + np.ascontiguousarray(a, dtype=_ELEMENT[payload_type]).tobytes()
        rows, cols = a.shape
    else:
        raise ValueError(f'unknown payload type {payload_type}')
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f'payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}')
    if cols > 0xFFFF:
        raise ValueError(f'{cols} columns do not fit the 16-bit cols field')
    header = HEADER.pack(SYNC, VERSION, payload_type, rows, cols, reserved,
                         seq % SEQ_MOD, int(device_time_ns), header_scale, len(payload))
    head = header + CRC.pack(_crc(header))
    return head + payload + CRC.pack(_crc(head + payload))


def header_problem(payload_type: int, version: int, rows: int, cols: int, length: int,
                   scale: float, bits: int = 0) -> str | None:
    """Why a header with a valid CRC is still unusable (unknown version/type, sizes, ADC bits),
    or None. ``bits`` is the header's field at offset 10."""
    if version != VERSION:
        return 'version'
    if payload_type not in PAYLOAD_TYPES:
        return 'payload_type'
    if payload_type == SPEC_JSON:
        return None if rows == 1 and length == cols <= MAX_SPEC_BYTES else 'size'
    if rows < 1 or cols < 1 or rows > MAX_SIDE:
        return 'size'
    if payload_type in (IMAGE_F32, IMAGE_U16) and rows != cols:
        return 'size'
    if payload_type in MEASUREMENT_TYPES and rows != 1:
        return 'size'
    prefix = COUNT_SCALE.size if payload_type in COUNT_TYPES else 0
    if (length != prefix + rows * cols * np.dtype(_ELEMENT[payload_type]).itemsize
            or length > MAX_PAYLOAD):
        return 'size'
    if payload_type in COUNT_TYPES and not 1 <= bits <= COUNT_TYPES[payload_type]:
        return 'bits'
    if payload_type == IMAGE_U16 and not (np.isfinite(scale) and scale > 0):
        return 'scale'
    return None


class FrameDecoder:
    """Incremental decoder: ``feed(chunk)`` returns the complete, verified frames in order.

    Counters (``stats``, a :class:`collections.Counter`):

    - ``frames``: frames returned.
    - ``garbage_bytes``: bytes skipped while searching for a sync word (not counting the bytes
      of frames rejected below).
    - ``header_crc``, ``crc``: frames whose header CRC / frame CRC did not match (bit flips).
    - ``truncated``: a frame cut short by the start of the next frame (a valid header found
      inside its claimed extent), or a partial frame left when the stream ended (:meth:`reset`).
    - ``bad_header.<why>``: CRC-valid headers with an unsupported version, type, size or ADC
      bits.
    - ``bad_payload.<why>``: intact ADC-count frames with a code outside their bits
      (``range``) or a scale that is not finite and positive (``scale``).
    - ``seq_gaps`` (events) and ``frames_missed`` (frames): jumps in the sequence number;
      ``seq_restarts``: the sequence went backwards (device reset); ``seq_repeats``: same number
      twice.

    Never returns a frame that failed a check: the decoder needs both CRCs and a consistent
    header before a byte of payload is interpreted.
    """

    def __init__(self):
        self._buf = bytearray()
        self.stats: Counter = Counter()
        #: frames rejected so far (every drop reason together), so a caller can tell in O(1)
        #: whether ``stats`` has new drops
        self.rejected = 0
        self._last_seq: int | None = None

    @property
    def buffered(self) -> int:
        """Bytes held waiting for the rest of a frame."""
        return len(self._buf)

    def reset(self) -> None:
        """Forget buffered bytes and the sequence (call on disconnect); a partial frame that was
        being received counts as ``truncated``, leftover garbage as ``garbage_bytes``."""
        if self._buf:
            if self._buf.startswith(SYNC) or SYNC in self._buf:
                self.stats['truncated'] += 1
                self.rejected += 1
            else:
                self.stats['garbage_bytes'] += len(self._buf)
        self._buf.clear()
        self._last_seq = None

    def feed(self, chunk: bytes) -> list[Frame]:
        self._buf += chunk
        frames = []
        while True:
            frame = self._next()
            if frame is None:
                return frames
            frames.append(frame)

    def _skip(self, n: int) -> None:
        del self._buf[:n]

    def _reject(self) -> None:
        """Drop the frame starting at the buffer head: skip to the next sync word (the rejected
        frame's bytes are counted by the caller's reason, not as garbage)."""
        self.rejected += 1
        nxt = self._buf.find(SYNC, 1)
        self._skip(nxt if nxt > 0 else max(1, len(self._buf) - (len(SYNC) - 1)))

    def _next(self) -> Frame | None:
        buf = self._buf
        while True:
            start = buf.find(SYNC)
            if start < 0:
                # keep a tail that may be the first bytes of a sync word
                keep = max(0, len(buf) - (len(SYNC) - 1))
                self.stats['garbage_bytes'] += keep
                self._skip(keep)
                return None
            if start:
                self.stats['garbage_bytes'] += start
                self._skip(start)
            if len(buf) < HEADER_SIZE:
                return None
            header = bytes(buf[:HEADER.size])
            (_, version, ptype, rows, cols, bits, seq, t_ns, scale,
             length) = HEADER.unpack(header)
            if CRC.unpack_from(buf, HEADER.size)[0] != _crc(header):
                # a frame cut inside its header shows as a later valid header within it
                self.stats['truncated' if self._later_header(1, HEADER_SIZE) else 'header_crc'] += 1
                self._reject()
                continue
            why = header_problem(ptype, version, rows, cols, length, scale, bits)
            if why:
                self.stats[f'bad_header.{why}'] += 1
                self._reject()
                continue
            total = HEADER_SIZE + length + TRAILER_SIZE
            if len(buf) < total:
                # A valid header of a later frame inside this one's extent means this frame was
                # cut short: give it up now instead of waiting for bytes that belong to others.
                if self._later_header(HEADER_SIZE, len(buf)):
                    self.stats['truncated'] += 1
                    self._reject()
                    continue
                return None
            body = memoryview(buf)[:HEADER_SIZE + length]
            ok = CRC.unpack_from(buf, HEADER_SIZE + length)[0] == _crc(body)
            body.release()
            if not ok:
                self.stats['truncated' if self._later_header(HEADER_SIZE, total) else 'crc'] += 1
                self._reject()
                continue
            payload = bytes(buf[HEADER_SIZE:HEADER_SIZE + length])
            self._skip(total)
            if ptype in COUNT_TYPES:
                why = counts_problem(ptype, bits, payload)
                if why:
                    # intact but meaningless: the whole frame is skipped (its extent is known)
                    self.stats[f'bad_payload.{why}'] += 1
                    self.rejected += 1
                    continue
            return self._accept(ptype, seq, t_ns, rows, cols, scale, payload, bits)

    def _later_header(self, lo: int, hi: int) -> bool:
        """Is there a CRC-valid header starting at a position in ``lo .. hi - 1``?"""
        buf = self._buf
        hi += len(SYNC) - 1
        pos = buf.find(SYNC, lo, hi)
        while pos >= 0:
            if pos + HEADER_SIZE <= len(buf):
                header = bytes(buf[pos:pos + HEADER.size])
                if CRC.unpack_from(buf, pos + HEADER.size)[0] == _crc(header):
                    return True
            pos = buf.find(SYNC, pos + 1, hi)
        return False

    def _accept(self, ptype, seq, t_ns, rows, cols, scale, payload, bits=0) -> Frame:
        if self._last_seq is not None:
            delta = (seq - self._last_seq) % SEQ_MOD
            if delta == 0:
                self.stats['seq_repeats'] += 1
            elif delta > SEQ_MOD // 2:
                self.stats['seq_restarts'] += 1
            elif delta > 1:
                self.stats['seq_gaps'] += 1
                self.stats['frames_missed'] += delta - 1
        self._last_seq = seq
        self.stats['frames'] += 1
        if ptype == SPEC_JSON:
            data = payload
        elif ptype in COUNT_TYPES:
            scale = COUNT_SCALE.unpack_from(payload)[0]
            counts = np.frombuffer(payload, dtype=_ELEMENT[ptype],
                                   offset=COUNT_SCALE.size).reshape(rows, cols).astype(np.int32)
            # float64 as in MeasurementChain.measure, then the float32 of every measurement
            y = ((counts + 0.5) * scale).astype(np.float32)
            return Frame(ptype, seq, t_ns, rows, cols, scale, y, counts, bits)
        else:
            a = np.frombuffer(payload, dtype=_ELEMENT[ptype]).reshape(rows, cols)
            data = (a * np.float32(scale)).astype(np.float32) if ptype == IMAGE_U16 \
                else a.astype(np.float32)  # native-endian copy, writable
        return Frame(ptype, seq, t_ns, rows, cols, float(scale), data)


def counts_problem(ptype: int, bits: int, payload: bytes) -> str | None:
    """Why a CRC-valid ADC-counts payload is unusable (``'scale'``, ``'range'``), or None."""
    scale = COUNT_SCALE.unpack_from(payload)[0]
    if not (np.isfinite(scale) and scale > 0):
        return 'scale'
    counts = np.frombuffer(payload, dtype=_ELEMENT[ptype], offset=COUNT_SCALE.size)
    lo, hi = count_range(bits)
    if counts.size and (int(counts.min()) < lo or int(counts.max()) > hi):
        return 'range'
    return None


def counts_for(newtons: np.ndarray, scale: float) -> np.ndarray:
    """Quantise forces (N) to uint16 counts of ``scale`` newtons (what a 16-bit ADC skin sends)."""
    return np.clip(np.rint(np.asarray(newtons) / scale), 0, 0xFFFF).astype(np.uint16)
