"""The pure CDR writer and reader agree with rclpy.serialization on many random Images and
Headers: same length, the same bytes everywhere but the alignment padding (which rclpy leaves
uninitialised and the writer zeroes), and each side reads the other's bytes to equal messages."""

from __future__ import annotations

import array

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Image
from std_msgs.msg import Header

from tactile_common.core import cdr
from tactile_common.ros.conversions import (
    MessageError,
    image_cdr_to_array,
    image_to_array,
)

pytestmark = pytest.mark.ros

ALPHABET = list('abcxyz_/-0123456789') + ['ü', 'é']


def _random_text(rng, max_len):
    return ''.join(str(c) for c in rng.choice(ALPHABET, size=int(rng.integers(0, max_len + 1))))


def _random_image(rng) -> Image:
    msg = Image()
    msg.header.stamp.sec = int(rng.integers(-2**31, 2**31))
    msg.header.stamp.nanosec = int(rng.integers(0, 10**9))
    msg.header.frame_id = _random_text(rng, 23)
    msg.height, msg.width = int(rng.integers(0, 9)), int(rng.integers(0, 9))
    msg.encoding = str(rng.choice(['32FC1', 'mono8', '', '16UC1', 'bgr8', _random_text(rng, 9)]))
    msg.is_bigendian = int(rng.integers(0, 2))
    msg.step = int(rng.integers(0, 40))
    msg.data = array.array('B', rng.integers(0, 256, size=int(rng.integers(0, 300)))
                           .astype(np.uint8).tobytes())
    return msg


def _padding_of(msg: Image) -> list[int]:
    return cdr.image_layout(msg.header.frame_id, msg.height, msg.width, msg.encoding, msg.step,
                            len(msg.data), msg.is_bigendian)[2]


def test_random_images_agree_with_rclpy_byte_for_byte_outside_the_padding():
    rng = np.random.default_rng(0)
    for _ in range(500):
        msg = _random_image(rng)
        theirs = serialize_message(msg)
        buf, offset, padding = cdr.image_layout(msg.header.frame_id, msg.height, msg.width,
                                                msg.encoding, msg.step, len(msg.data),
                                                msg.is_bigendian)
        buf[4:12] = theirs[4:12]                       # the stamp
        buf[offset:] = bytes(msg.data)
        ours = bytes(buf)
        assert len(ours) == len(theirs)
        differ = [i for i in range(len(ours)) if ours[i] != theirs[i]]
        assert set(differ) <= set(padding), (msg, differ, padding)
        assert deserialize_message(ours, Image) == msg
        v = cdr.read_image(theirs)
        assert (v.sec, v.nanosec, v.frame_id, v.height, v.width, v.encoding, v.is_bigendian,
                v.step, bytes(v.data)) == (msg.header.stamp.sec, msg.header.stamp.nanosec,
                                           msg.header.frame_id, msg.height, msg.width, msg.encoding,
                                           msg.is_bigendian, msg.step, bytes(msg.data))


def test_random_headers_are_byte_identical_to_rclpy():
    rng = np.random.default_rng(1)
    for _ in range(500):
        h = Header(frame_id=_random_text(rng, 30))
        h.stamp.sec, h.stamp.nanosec = int(rng.integers(-2**31, 2**31)), int(rng.integers(0, 10**9))
        theirs = serialize_message(h)
        assert cdr.header_bytes(h.stamp.sec, h.stamp.nanosec, h.frame_id) == theirs
        v = cdr.read_header(theirs)
        assert (v.sec, v.nanosec, v.frame_id) == (h.stamp.sec, h.stamp.nanosec, h.frame_id)


def test_written_32fc1_images_deserialise_in_rclpy_to_the_same_pixels():
    rng = np.random.default_rng(2)
    for frame_id in ('', 'a', 'ab', 'abc', 'tactile_skin', 'sbhe-0123456789abcdef'):
        for shape in ((1, 64), (64, 64), (7, 3)):
            values = rng.normal(size=shape).astype(np.float32)
            msg = deserialize_message(cdr.ImageWriter(frame_id, *shape).serialize(values, 4, 5),
                                      Image)
            assert msg.header.frame_id == frame_id and (msg.header.stamp.sec,
                                                        msg.header.stamp.nanosec) == (4, 5)
            np.testing.assert_array_equal(image_to_array(msg, shape), values)


def test_reading_the_cdr_accepts_and_refuses_exactly_what_image_to_array_does():
    rng = np.random.default_rng(3)
    for _ in range(500):
        msg = _random_image(rng)
        if rng.random() < 0.5:              # many well-formed 32FC1 images too
            msg.encoding = '32FC1'
            msg.step = 4 * msg.width + int(rng.integers(0, 3)) * 4 * int(rng.integers(0, 2))
            values = rng.normal(size=msg.step * msg.height // 4).astype('>f4' if msg.is_bigendian
                                                                        else '<f4')
            if rng.random() < 0.2 and values.size:
                values[int(rng.integers(0, values.size))] = rng.choice([np.nan, np.inf])
            msg.data = array.array('B', values.tobytes())
        shape = None if rng.random() < 0.5 else (msg.height, int(rng.integers(1, 9)))
        value_range = None if rng.random() < 0.5 else (-1.0, 1.0)
        finite = bool(rng.random() < 0.8)
        try:
            expected = image_to_array(msg, shape, finite, value_range)
        except MessageError as exc:
            with pytest.raises(MessageError) as got:
                image_cdr_to_array(serialize_message(msg), shape, finite, value_range)
            assert (got.value.reason, str(got.value)) == (exc.reason, str(exc))
            continue
        _, a = image_cdr_to_array(serialize_message(msg), shape, finite, value_range)
        np.testing.assert_array_equal(a, expected)
