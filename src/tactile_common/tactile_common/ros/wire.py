"""Images and headers out as pre-serialised CDR bytes: the publishing half of a node's fast path.

``Publisher.publish`` accepts the serialized message as ``bytes`` (rclpy's ``publish_raw``):
5.5 us for a 64 x 64 image where a message object costs 14.5 us to publish plus 11-16 us to
build (``array_to_image``). Each writer keeps its buffer between messages and only writes the
stamp and the pixels (:class:`tactile_common.core.cdr.ImageWriter`). The receiving half is a raw
subscription (``Topic.subscription(..., raw=True)``) read with
:func:`tactile_common.ros.conversions.image_cdr_to_array` or
:func:`tactile_common.core.cdr.read_header`.

Any node can use them for its own Image / Header topics::

    self._out = ImageOut(topics.MEASUREMENTS.publisher(self))
    ...
    self._out.publish(y.reshape(1, -1), view.sec, view.nanosec, self.fingerprint)
"""

from __future__ import annotations

import numpy as np

from tactile_common.core.cdr import ImageWriter, header_bytes


class ImageOut:
    """32FC1 images on one publisher, as bytes; the writer is rebuilt when the frame id or the
    shape changes (e.g. a new measurement matrix), kept otherwise."""

    __slots__ = ('_writer', 'publisher')

    def __init__(self, publisher):
        self.publisher = publisher
        self._writer: ImageWriter | None = None

    def serialize(self, values: np.ndarray, sec: int, nanosec: int, frame_id: str) -> bytes:
        """The CDR bytes of ``values`` (2-D ``rows x cols``) as an Image stamped ``sec.nanosec``."""
        w = self._writer
        if w is None or w.frame_id != frame_id or w.shape != values.shape:
            if values.ndim != 2:
                from tactile_common.ros.conversions import MessageError
                raise MessageError(f'image data must be 2-D, got shape {values.shape}', 'shape')
            w = self._writer = ImageWriter(frame_id, *values.shape)
        return w.serialize(values, sec, nanosec)

    def publish(self, values: np.ndarray, sec: int, nanosec: int, frame_id: str) -> None:
        self.publisher.publish(self.serialize(values, sec, nanosec, frame_id))


class HeaderOut:
    """``std_msgs/Header`` messages (labels) on one publisher, as bytes; the encoded frame ids
    (class names) are cached."""

    __slots__ = ('_names', 'publisher')

    def __init__(self, publisher):
        self.publisher = publisher
        self._names: dict[str, bytes] = {}

    def serialize(self, sec: int, nanosec: int, frame_id: str) -> bytes:
        name = self._names.get(frame_id)
        if name is None:
            name = self._names[frame_id] = frame_id.encode('utf-8')
        return header_bytes(sec, nanosec, name)

    def publish(self, sec: int, nanosec: int, frame_id: str) -> None:
        self.publisher.publish(self.serialize(sec, nanosec, frame_id))
