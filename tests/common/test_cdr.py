"""The pure CDR reader and writer of sensor_msgs/Image and std_msgs/Header: round trips, the
layout rules (string lengths with NUL, 4-byte alignment from after the encapsulation), big-endian
encapsulation, and a clear CdrError instead of a read past the end."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from tactile_common.core import cdr

pytestmark = pytest.mark.pure


@pytest.mark.parametrize('frame_id', ['', 'a', 'ab', 'abc', 'abcd', 'tactile_skin',
                                      'left/tactile_skin', 'sbhe-0123456789abcdef', 'ünï'])
@pytest.mark.parametrize('shape', [(1, 1), (1, 64), (3, 5), (64, 64)])
def test_written_images_read_back_with_every_field(frame_id, shape):
    values = np.random.default_rng(len(frame_id)).normal(size=shape).astype(np.float32)
    w = cdr.ImageWriter(frame_id, *shape)
    data = w.serialize(values, -5, 999_999_999)
    v = cdr.read_image(data)
    assert (v.sec, v.nanosec, v.frame_id) == (-5, 999_999_999, frame_id)
    assert (v.height, v.width, v.encoding, v.is_bigendian, v.step) == (*shape, '32FC1', 0,
                                                                       4 * shape[1])
    assert v.data_offset % 4 == 0 and len(v.data) == 4 * values.size
    np.testing.assert_array_equal(np.frombuffer(v.data, '<f4').reshape(shape), values)
    assert all(data[i] == 0 for i in w.padding)
    assert v.stamp_ns == -5 * 1_000_000_000 + 999_999_999


def test_the_writer_reuses_its_buffer_but_each_message_is_its_own_bytes():
    w = cdr.ImageWriter('f', 2, 2)
    a = w.serialize(np.zeros((2, 2)), 1, 2)
    b = w.serialize(np.ones((2, 2)), 3, 4)
    assert np.frombuffer(cdr.read_image(a).data, '<f4').tolist() == [0, 0, 0, 0]
    assert np.frombuffer(cdr.read_image(b).data, '<f4').tolist() == [1, 1, 1, 1]
    assert cdr.read_image(b).sec == 3 and cdr.read_image(a).sec == 1


@pytest.mark.parametrize('frame_id', ['', 'x', 'banana', 'cracker_box'])
def test_header_bytes_are_encapsulation_stamp_and_a_nul_terminated_string(frame_id):
    data = cdr.header_bytes(7, 8, frame_id)
    assert data[:4] == cdr.ENCAPSULATION_LE
    assert struct.unpack_from('<iII', data, 4) == (7, 8, len(frame_id) + 1)
    assert data[16:] == frame_id.encode() + b'\0'
    h = cdr.read_header(data)
    assert (h.sec, h.nanosec, h.frame_id, h.end) == (7, 8, frame_id, len(data))


def test_a_big_endian_encapsulation_is_read_in_its_byte_order():
    fid, enc = b'be', b'32FC1'
    parts = [cdr.ENCAPSULATION_BE, struct.pack('>iII', 3, 4, len(fid) + 1), fid, b'\0', b'\0']
    parts += [struct.pack('>III', 1, 2, len(enc) + 1), enc, b'\0', b'\1', b'\0',
              struct.pack('>II', 8, 8)]
    parts.append(struct.pack('>2f', 1.5, -2.0))
    v = cdr.read_image(b''.join(parts))
    assert (v.sec, v.nanosec, v.frame_id, v.height, v.width, v.is_bigendian, v.step) == (3, 4, 'be',
                                                                                         1, 2, 1, 8)
    assert np.frombuffer(v.data, '>f4').tolist() == [1.5, -2.0]


def test_stamped_templates_rewrite_only_the_stamp():
    w = cdr.ImageWriter('skin', 2, 3)
    original = w.serialize(np.arange(6).reshape(2, 3), 0, 0)
    t = cdr.StampedTemplate(original)
    again = t.with_stamp(12, 34)
    assert t.stamp == (12, 34)
    assert again[:4] + again[12:] == original[:4] + original[12:]
    assert (cdr.read_image(again).sec, cdr.read_image(again).nanosec) == (12, 34)
    assert cdr.read_header(cdr.StampedTemplate(cdr.header_bytes(0, 0,
                                                                'cup')).with_stamp(5, 6)).sec == 5


def test_every_truncation_of_an_image_is_a_cdr_error_not_a_read_past_the_end():
    data = cdr.ImageWriter('tactile_skin', 2, 2).serialize(np.ones((2, 2)), 1, 2)
    for n in range(len(data)):
        with pytest.raises(cdr.CdrError):
            cdr.read_image(data[:n])
    for n in range(17):
        with pytest.raises(cdr.CdrError):
            cdr.read_header(cdr.header_bytes(1, 2, 'cup')[:n])


@pytest.mark.parametrize('mutate', [
    lambda b: b'\x01' + b[1:],                                   # not an encapsulation
    lambda b: b[:12] + struct.pack('<I', 10_000) + b[16:],        # frame_id longer than the message
    lambda b: b[:12] + struct.pack('<I', 0) + b[16:],             # a string without its NUL
    lambda b: b[:16] + b'X' + b[17:],  # frame_id's NUL overwritten (length 1)
])
def test_inconsistent_lengths_are_cdr_errors_with_the_cdr_reason(mutate):
    data = cdr.ImageWriter('', 1, 1).serialize(np.ones((1, 1)), 1, 2)
    with pytest.raises(cdr.CdrError) as err:
        cdr.read_image(mutate(data))
    assert err.value.reason == 'cdr'


def test_a_data_length_beyond_the_message_is_refused():
    w = cdr.ImageWriter('', 1, 2)
    data = bytearray(w.serialize(np.ones((1, 2)), 1, 2))
    struct.pack_into('<I', data, w.data_offset - 4, 9)
    with pytest.raises(cdr.CdrError, match='overruns'):
        cdr.read_image(bytes(data))
