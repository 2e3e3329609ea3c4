"""numpy <-> message conversion without per-element Python work.

Message arrays are filled with ``array.array(..., a.tobytes())`` (about 1 us for 4096 floats; a
numpy array assigned directly costs ~300 us because the generated setter iterates it) and read
back with ``np.frombuffer`` (a zero-copy view).
"""

from __future__ import annotations

import array
import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import Image
from std_msgs.msg import Header

from tactile_common.core.cdr import CdrError, ImageView, read_image

FLOAT_ENCODING = '32FC1'


class MessageError(ValueError):
    """A message cannot be converted: wrong encoding, shape, length or values.

    ``reason`` is a short machine-readable code (``'encoding'``, ``'shape'``, ``'non_finite'``, ...)
    that nodes use as the drop-counter key; the message text names the problem for humans.
    """

    def __init__(self, message: str, reason: str = 'invalid'):
        super().__init__(message)
        self.reason = reason


def stamp_to_ns(stamp: Time) -> int:
    """``builtin_interfaces/Time`` -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds -> ``builtin_interfaces/Time``."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def array_to_image(values: np.ndarray, stamp: Time, frame_id: str) -> Image:
    """A 2-D float array -> ``sensor_msgs/Image`` ``32FC1`` (row-major, little endian).

    Args:
        values: ``(rows, cols)`` array, converted to float32 (forces in newtons for taxel images,
            measurement values for ``1 x m`` measurement vectors).
        stamp: acquisition stamp carried end to end.
        frame_id: skin frame for images, measurement-space id for measurement vectors.
    """
    a = np.ascontiguousarray(values, dtype='<f4')
    if a.ndim != 2:
        raise MessageError(f'image data must be 2-D, got shape {a.shape}', 'shape')
    msg = Image()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(a.shape[0]), int(a.shape[1])
    msg.encoding = FLOAT_ENCODING
    msg.is_bigendian = 0
    msg.step = 4 * msg.width
    msg.data = array.array('B', a.tobytes())
    return msg


def image_to_array(msg: Image, shape: tuple[int, int] | None = None,
                   finite: bool = True,
                   value_range: tuple[float, float] | None = None) -> np.ndarray:
    """``sensor_msgs/Image`` ``32FC1`` -> ``(height, width)`` float32 array of the message data.

    Every valid layout is accepted: rows padded to ``step >= 4 * width`` bytes (the padding is
    skipped) and big-endian data (``is_bigendian``, byte-swapped to native order). The common case
    (little endian, ``step == 4 * width``) is a zero-copy view; the others cost one copy.

    Raises :class:`MessageError` naming the problem for a wrong encoding, ``step < 4 * width``,
    ``len(data) != step * height``, an unexpected shape, (with ``finite``) NaN/Inf values or (with
    ``value_range`` = (lo, hi)) values outside [lo, hi].
    """
    return float_pixels(msg.encoding, msg.height, msg.width, msg.step, msg.is_bigendian,
                        msg.data, shape, finite, value_range)


def image_view_to_array(view: ImageView, shape: tuple[int, int] | None = None,
                        finite: bool = True,
                        value_range: tuple[float, float] | None = None) -> np.ndarray:
    """:func:`image_to_array` for an Image read from its CDR bytes
    (:func:`tactile_common.core.cdr.read_image`, a raw subscription): the same checks, the same
    drop reasons and messages; the array is a view into the CDR bytes where the layout allows."""
    return float_pixels(view.encoding, view.height, view.width, view.step, view.is_bigendian,
                        view.data, shape, finite, value_range)


def image_cdr_to_array(cdr: bytes, shape: tuple[int, int] | None = None, finite: bool = True,
                       value_range: tuple[float, float] | None = None
                       ) -> tuple[ImageView, np.ndarray]:
    """``(view, array)`` of the CDR bytes of an Image: :func:`image_view` then
    :func:`image_view_to_array`."""
    view = image_view(cdr)
    return view, image_view_to_array(view, shape, finite, value_range)


def image_view(cdr: bytes) -> ImageView:
    """:func:`tactile_common.core.cdr.read_image`, raising :class:`MessageError` (reason
    ``'cdr'``) for bytes that are not an Image."""
    try:
        return read_image(cdr)
    except CdrError as exc:
        raise MessageError(str(exc), exc.reason) from None


def float_pixels(encoding: str, height: int, width: int, step: int, is_bigendian,
                 data, shape: tuple[int, int] | None = None, finite: bool = True,
                 value_range: tuple[float, float] | None = None) -> np.ndarray:
    """The checks and the view of :func:`image_to_array`, on the Image's fields (``data`` any
    buffer of its pixel bytes)."""
    if encoding != FLOAT_ENCODING:
        raise MessageError(f'encoding {encoding!r}, expected {FLOAT_ENCODING!r}', 'encoding')
    h, w, step = int(height), int(width), int(step)
    if h < 1 or w < 1:
        raise MessageError(f'empty image ({h} x {w})', 'shape')
    if shape is not None and (h, w) != tuple(shape):
        raise MessageError(f'image is {h} x {w}, expected {shape[0]} x {shape[1]}', 'shape')
    if step < 4 * w:
        raise MessageError(f'step {step} is shorter than a row of {w} x 4 bytes', 'layout')
    if len(data) != step * h:
        raise MessageError(f'data has {len(data)} bytes, expected step {step} x height {h} = '
                           f'{step * h} for {h} x {w} 32FC1', 'layout')
    dtype = '>f4' if is_bigendian else '<f4'
    if step == 4 * w:
        a = np.frombuffer(data, dtype=dtype).reshape(h, w)
    else:  # padded rows: keep the first 4 * w bytes of each
        rows = np.frombuffer(data, dtype=np.uint8).reshape(h, step)[:, :4 * w]
        a = np.ascontiguousarray(rows).view(dtype).reshape(h, w)
    if is_bigendian:
        a = a.astype(np.float32)  # native byte order
    if value_range is not None:
        # min and max carry any NaN (np.minimum propagates it) or Inf, so finite extremes mean
        # finite data: one check of two reductions instead of three passes
        flat = a.reshape(-1)
        a_min, a_max = float(_MIN(flat)), float(_MAX(flat))
        if finite and not (math.isfinite(a_min) and math.isfinite(a_max)):
            raise MessageError('image contains NaN or Inf', 'non_finite')
        lo, hi = value_range
        if a_min < lo or a_max > hi:
            raise MessageError(f'values span [{a_min:g}, {a_max:g}], outside the plausible range '
                               f'[{lo:g}, {hi:g}]', 'out_of_range')
    elif finite and not np.isfinite(a).all():
        raise MessageError('image contains NaN or Inf', 'non_finite')
    return a


_MIN, _MAX = np.minimum.reduce, np.maximum.reduce


def label_header(stamp: Time, class_name: str) -> Header:
    """A label as ``std_msgs/Header``: the frame's stamp, ``frame_id`` = class id."""
    return Header(stamp=stamp, frame_id=class_name)


def pose_stamped(stamp: Time, frame_id: str, dx_m: float, dy_m: float,
                 yaw_rad: float) -> PoseStamped:
    """An object pose perturbation as ``geometry_msgs/PoseStamped`` (yaw about the array normal)."""
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.pose.position.x = float(dx_m)
    msg.pose.position.y = float(dy_m)
    msg.pose.orientation.z = math.sin(yaw_rad / 2.0)
    msg.pose.orientation.w = math.cos(yaw_rad / 2.0)
    return msg


def pose_yaw(msg: PoseStamped) -> float:
    """Yaw (radians) of a ``PoseStamped`` written by :func:`pose_stamped`."""
    q = msg.pose.orientation
    return 2.0 * math.atan2(q.z, q.w)
