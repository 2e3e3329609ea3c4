"""Every valid 32FC1 image is accepted, only malformed ones are dropped.

``sensor_msgs/Image`` allows padded rows (``step >= width * 4``) and big-endian data
(``is_bigendian = 1``): both give the same array as the plain layout; a layout whose sizes do not
add up is ``dropped.layout``.
"""

from __future__ import annotations

import array

import numpy as np
import pytest
from rclpy.node import Node
from sensor_msgs.msg import Image

from tactile_common.ros import topics
from tactile_common.ros.conversions import MessageError, array_to_image, image_to_array, ns_to_stamp
from tactile_cs.nodes.compressor_node import CompressorNode

from helpers.graph import RosGraph

pytestmark = pytest.mark.pure

FRAME = np.random.default_rng(3).uniform(0.0, 0.01, (64, 64)).astype(np.float32)


def padded(values: np.ndarray, step: int, big_endian: bool = False, stamp_s: int = 1) -> Image:
    """A 32FC1 image whose rows are ``step`` bytes (padding filled with 0xAB)."""
    h, w = values.shape
    rows = np.full((h, step), 0xAB, np.uint8)
    rows[:, :4 * w] = values.astype('>f4' if big_endian else '<f4').view(np.uint8).reshape(h, 4 * w)
    msg = array_to_image(values, ns_to_stamp(stamp_s * 10 ** 9), 'skin')
    msg.step, msg.is_bigendian = step, int(big_endian)
    msg.data = array.array('B', rows.tobytes())
    return msg


@pytest.mark.parametrize('step,big_endian', [(256, True), (260, False), (260, True), (1024, False)])
def test_valid_layouts_give_the_same_array(step, big_endian):
    a = image_to_array(padded(FRAME, step, big_endian), (64, 64))
    assert a.dtype == np.float32 and a.shape == (64, 64)
    np.testing.assert_array_equal(a, FRAME)


@pytest.mark.parametrize('case', ['step_shorter_than_row', 'padded_data_too_short',
                                  'padded_data_too_long', 'unpadded_data_for_padded_step'])
def test_malformed_layouts_are_rejected(case):
    msg = padded(FRAME, 260)
    if case == 'step_shorter_than_row':
        msg = padded(FRAME, 252 + 4)
        msg.step = 252
    elif case == 'padded_data_too_short':
        msg.data = msg.data[:-1]
    elif case == 'padded_data_too_long':
        msg.data = msg.data + array.array('B', [0])
    else:
        msg = array_to_image(FRAME, ns_to_stamp(0), 'skin')
        msg.step = 260
    with pytest.raises(MessageError) as err:
        image_to_array(msg, (64, 64))
    assert err.value.reason == 'layout'


@pytest.mark.ros
def test_compressor_measures_padded_and_big_endian_images_like_plain_ones():
    g = RosGraph()
    try:
        comp = g.add(CompressorNode(context=g.ctx))
        src = g.add(Node('image_source', context=g.ctx))
        got = []
        src.create_subscription(Image, 'tactile/measurements', got.append, 100)
        pub = topics.IMAGE.publisher(src)
        g.spin_until(lambda: pub.get_subscription_count()
                     and comp._meas_pub.get_subscription_count(),
                     10.0, 'matching')
        pub.publish(array_to_image(FRAME, ns_to_stamp(10 ** 9), 'skin'))          # the reference
        pub.publish(padded(FRAME, 260, stamp_s=2))                             # padded rows
        pub.publish(padded(FRAME, 256, big_endian=True, stamp_s=3))
        pub.publish(padded(FRAME, 320, big_endian=True, stamp_s=4))
        g.spin_until(lambda: len(got) == 4, 10.0, 'four measurements')
        assert dict(comp.counter.dropped) == {}
        ref = image_to_array(got[0])
        for m in got[1:]:
            np.testing.assert_array_equal(image_to_array(m), ref)
        bad = padded(FRAME, 260)
        bad.data = bad.data[:-4]
        pub.publish(bad)
        g.spin_until(lambda: comp.counter.dropped['layout'] == 1, 10.0, 'the malformed one dropped')
    finally:
        g.close()
