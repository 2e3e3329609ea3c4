"""serial_driver_node through a real pseudo-terminal: clean frames, garbage, bit flips,
truncation, unplug / replug (same pty path behind a link, and a new pty path), measurements
mode, tare. Real nodes in-process; every wait is a deadline."""

import os
import zlib

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image
from std_msgs.msg import Header, String
from std_srvs.srv import Trigger

from tactile_bringup.fake_device import FakeDevice, FaultPlan
from tactile_common.ros.conversions import image_to_array, stamp_to_ns
from tactile_common.ros.params import StartupError
from tactile_cs.core.sbhe import make_operator
from tactile_cs.core.spec import MeasurementSpec
from tactile_driver.core import frame as fmt
from tactile_driver.core.calibration import load_calibration
from tactile_driver.nodes.serial_driver_node import SerialDriverNode

from helpers.skin_frames import random_skin_frames

pytestmark = pytest.mark.ros

IMAGE, MEAS, SPEC, LABEL = ('/tactile/image', '/tactile/measurements', '/tactile/measurement_spec',
                            '/tactile/true_label')


def driver(graph, port, **kw):
    params = dict(port=str(port), reconnect_min_s=0.02, reconnect_max_s=0.1, **kw)
    return graph.add(SerialDriverNode(context=graph.ctx, parameter_overrides=[
        Parameter(k, value=v) for k, v in params.items()]))


def test_clean_stream_publishes_every_frame_exactly_with_mapped_stamps(graph, pty_skins):
    frames = random_skin_frames(20)
    skin = pty_skins(FakeDevice(frames, skew_ppm=50.0))
    probe = graph.probe({IMAGE: Image, LABEL: Header})
    drv = driver(graph, skin.path, frame_id='left_palm', label='banana')
    graph.spin_until(lambda: drv.state == 'connected', 10.0, 'the driver to open the pty')
    skin.send(20, rate_hz=200.0)
    got = probe.got[IMAGE]
    graph.spin_until(lambda: len(got) >= 20 and len(probe.got[LABEL]) >= 20, 15.0, '20 images')
    skin.join()
    for msg, sent_image in zip(got, frames.images):
        assert msg.header.frame_id == 'left_palm' and msg.encoding == '32FC1'
        np.testing.assert_array_equal(image_to_array(msg), sent_image)
    stamps = [stamp_to_ns(m.header.stamp) for m in got]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    # the mapped stamps keep the device's 5 ms spacing (+50 ppm) instead of the arrival jitter
    sent_dt = np.diff([s.device_time_ns for s in skin.sent])
    np.testing.assert_allclose(np.diff(stamps)[5:], sent_dt[5:], atol=2e6)
    assert stamps[-1] <= graph.nodes[-1].get_clock().now().nanoseconds
    assert [stamp_to_ns(m.stamp) for m in probe.got[LABEL]] == stamps
    assert {m.frame_id for m in probe.got[LABEL]} == {'banana'}
    assert drv.counter.published == 20 and drv.counter.total_dropped == 0


def test_faults_never_publish_a_corrupt_frame_and_every_loss_is_counted(graph, pty_skins):
    frames = random_skin_frames(12)
    plan = FaultPlan(garbage=0.3, bit_flip=0.2, truncate=0.15, drop=0.1, seed=3)
    device = FakeDevice(frames, faults=plan)
    skin = pty_skins(device)
    probe = graph.probe({IMAGE: Image, '/diagnostics': DiagnosticArray})
    drv = driver(graph, skin.path)
    graph.spin_until(lambda: drv.state == 'connected', 10.0, 'the driver to open the pty')
    skin.send(120, rate_hz=1000.0, wait=True)
    device.faults = FaultPlan()      # one last clean frame: the decoder sees the final gap
    skin.send(1, wait=True)
    intact = skin.intact
    assert 60 < len(intact) < 110 and device.stats['bit_flip'] and device.stats['truncate']
    got = probe.got[IMAGE]
    graph.spin_until(lambda: len(got) >= len(intact), 15.0, f'{len(intact)} intact frames')
    graph.spin_for(0.2)
    assert len(got) == len(intact)
    by_time = {s.device_time_ns: s for s in intact}
    for msg, sent in zip(got, intact):
        k = skin.sent.index(sent)
        np.testing.assert_array_equal(image_to_array(msg), frames.images[k % len(frames.images)])
    stats = drv.decoder.stats
    lost = len(skin.sent) - len(intact)
    assert stats['frames_missed'] == lost, stats          # every lost frame shows as a gap
    assert stats['garbage_bytes'] > 0 and stats['crc'] + stats['header_crc'] > 0
    assert stats['truncated'] > 0
    assert drv.counter.dropped['crc'] == stats['crc']
    assert by_time
    # the counts reach /diagnostics
    def reported():
        for arr in probe.got['/diagnostics']:
            for st in arr.status:
                kv = {v.key: v.value for v in st.values}
                if 'serial_driver_node' in st.name and kv.get('frames_missed') == str(lost):
                    return kv
        return None
    graph.spin_until(lambda: reported() is not None, 10.0, 'the loss counts on /diagnostics')
    kv = reported()
    assert int(kv['dropped.crc']) == stats['crc'] and int(kv['seq_gaps']) == stats['seq_gaps']
    assert int(kv['garbage_bytes']) == stats['garbage_bytes']


def test_unplug_mid_frame_and_replug_on_a_new_pty_behind_the_same_link(graph, pty_skins, tmp_path):
    link = tmp_path / 'skin0'
    frames = random_skin_frames(10)
    first = pty_skins(FakeDevice(frames), link=link)
    probe = graph.probe({IMAGE: Image})
    drv = driver(graph, link)
    graph.spin_until(lambda: drv.state == 'connected', 10.0, 'the driver to open the pty')
    first.send(5, wait=True)
    half = fmt.encode_frame(fmt.IMAGE_F32, 5, 99, frames.images[5])[:200]
    first.write(half)
    got = probe.got[IMAGE]
    graph.spin_until(lambda: len(got) >= 5 and drv.decoder.buffered == 200, 10.0,
                     '5 frames and the half frame read')
    first.unplug()
    graph.spin_until(lambda: drv.state == 'disconnected', 10.0, 'the driver to notice the unplug')
    assert drv.decoder.stats['truncated'] == 1 and drv.counter.dropped['truncated'] == 1
    # a new pty (a new /dev/pts path); the device restarts its sequence and clock
    second = pty_skins(FakeDevice(frames, clock_start_ns=7_000), link=link)
    assert os.readlink(link) == second.path
    graph.spin_until(lambda: drv.state == 'connected', 10.0, 'the driver to reconnect')
    second.send(6, wait=True)
    graph.spin_until(lambda: len(got) >= 11, 10.0, '6 more frames after the replug')
    np.testing.assert_array_equal(image_to_array(got[-1]), frames.images[5])
    assert drv.reconnects == 1
    stamps = [stamp_to_ns(m.header.stamp) for m in got]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))  # the new device clock is re-mapped


def test_port_parameter_switches_to_another_device_at_runtime(graph, pty_skins, tmp_path):
    frames = random_skin_frames(4)
    drv = driver(graph, tmp_path / 'not-there')
    graph.spin_until(lambda: drv.state == 'disconnected', 10.0, 'the open to fail')
    skin = pty_skins(FakeDevice(frames))
    probe = graph.probe({IMAGE: Image})
    drv.set_parameters([Parameter('port', value=skin.path)])
    graph.spin_until(lambda: drv.state == 'connected', 10.0, 'the driver to open the new port')
    skin.send(4, wait=True)
    graph.spin_until(lambda: len(probe.got[IMAGE]) >= 4, 10.0, '4 frames')


def test_uint16_counts_are_scaled_to_newtons(graph, pty_skins):
    frames = random_skin_frames(3)
    skin = pty_skins(FakeDevice(frames, encoding='u16', scale=2e-6))
    probe = graph.probe({IMAGE: Image})
    drv = driver(graph, skin.path, expected_side=8)
    graph.spin_until(lambda: drv.state == 'connected', 10.0, 'connect')
    skin.send(3, wait=True)
    graph.spin_until(lambda: len(probe.got[IMAGE]) >= 3, 10.0, '3 frames')
    for msg, img in zip(probe.got[IMAGE], frames.images):
        np.testing.assert_allclose(image_to_array(msg), img, atol=1.01e-6)


def test_wrong_size_and_non_finite_frames_are_dropped_and_counted(graph, pty_skins):
    skin = pty_skins(FakeDevice(random_skin_frames(2)))
    probe = graph.probe({IMAGE: Image})
    drv = driver(graph, skin.path, expected_side=8)
    graph.spin_until(lambda: drv.state == 'connected', 10.0, 'connect')
    bad = np.full((8, 8), np.nan, np.float32)
    skin.write(fmt.encode_frame(fmt.IMAGE_F32, 0, 1, np.zeros((4, 4), np.float32))
               + fmt.encode_frame(fmt.IMAGE_F32, 1, 2, bad)
               + fmt.encode_frame(fmt.IMAGE_F32, 2, 3, np.ones((8, 8), np.float32)))
    graph.spin_until(lambda: len(probe.got[IMAGE]) >= 1, 10.0, 'the good frame')
    graph.spin_for(0.2)
    assert len(probe.got[IMAGE]) == 1
    assert drv.counter.dropped['shape'] == 1 and drv.counter.dropped['non_finite'] == 1


def test_measurements_mode_publishes_what_compressor_node_would(graph, pty_skins):
    frames = random_skin_frames(8, n_side=8)
    op = make_operator('sbhe', n=64, m=16, block_size=16, seed=4)
    skin = pty_skins(FakeDevice(frames, measurement_spec=op.spec))
    drv = driver(graph, skin.path)
    graph.spin_until(lambda: drv.state == 'connected', 10.0, 'connect')
    # measurements before any spec: dropped as no_spec
    skin.write(fmt.encode_frame(fmt.MEASUREMENTS_F32, 100, 1, np.zeros(16, np.float32)))
    graph.spin_until(lambda: drv.counter.dropped['no_spec'] == 1, 10.0, 'the no_spec drop')
    skin.send(8, wait=True)
    graph.spin_until(lambda: drv.counter.published == 9, 10.0, 'the spec and 8 vectors')
    probe = graph.probe({MEAS: Image, SPEC: String})   # late joiner: the spec is latched
    graph.spin_until(lambda: len(probe.got[SPEC]) >= 1, 10.0, 'the latched spec')
    assert MeasurementSpec.from_json(probe.got[SPEC][0].data) == op.spec
    skin.send(8, wait=True)
    graph.spin_until(lambda: len(probe.got[MEAS]) >= 8, 10.0, '8 measurement vectors')
    for msg, img in zip(probe.got[MEAS], frames.images):
        assert msg.header.frame_id == op.spec.fingerprint and (msg.height, msg.width) == (1, 16)
        np.testing.assert_allclose(image_to_array(msg)[0],
                                   op.apply(img.reshape(-1).astype(np.float64)),
                                   rtol=1e-6, atol=1e-7)
    # a frame whose m disagrees with the spec is dropped
    skin.write(fmt.encode_frame(fmt.MEASUREMENTS_F32, 500, 1, np.zeros(5, np.float32)))
    graph.spin_until(lambda: drv.counter.dropped['shape'] == 1, 10.0, 'the shape drop')


@pytest.mark.parametrize('bits', [12, 20])
def test_adc_counts_from_a_chain_publish_the_chains_measurements_bit_for_bit(graph, pty_skins,
                                                                            bits):
    from tactile_cs.core.chain import ChainSpec, MeasurementChain
    frames = random_skin_frames(6, n_side=8)
    op = make_operator('sbhe', n=64, m=16, block_size=16, seed=4)
    # a small full scale: the loaded rows saturate, so end codes are counted too
    chain = ChainSpec(bits=bits, full_scale=0.08, sigma_y=1e-3, seed=2)
    device = FakeDevice(frames, measurement_spec=op.spec, chain=chain)
    skin = pty_skins(device)
    probe = graph.probe({MEAS: Image, SPEC: String, '/diagnostics': DiagnosticArray})
    drv = driver(graph, skin.path)
    graph.spin_until(lambda: drv.state == 'connected', 10.0, 'connect')
    skin.send(6, wait=True)
    graph.spin_until(lambda: len(probe.got[MEAS]) >= 6, 10.0, '6 measurement vectors')
    # the device's spec names its chain, and the driver latches it as it came
    latched = MeasurementSpec.from_json(probe.got[SPEC][-1].data)
    assert latched.chain == chain and latched.fingerprint == op.spec.fingerprint
    want = MeasurementChain(chain, op).measure(frames.images.reshape(6, -1))
    assert {s.payload_type for s in skin.sent} == {
        fmt.SPEC_JSON, fmt.MEASUREMENTS_I16 if bits <= 16 else fmt.MEASUREMENTS_I32}
    for msg, y in zip(probe.got[MEAS], want.y, strict=True):
        assert msg.header.frame_id == op.spec.fingerprint and (msg.height, msg.width) == (1, 16)
        assert image_to_array(msg)[0].tobytes() == y.astype(np.float32).tobytes()
    half = 2 ** (bits - 1)
    ends = int(np.count_nonzero((want.counts == -half) | (want.counts == half - 1)))
    assert ends >= want.clipped.sum() > 0 and drv.end_codes == ends
    assert drv.counter.total_dropped == 0

    def reported():
        return any(kv.get('end_codes') == str(ends) for arr in probe.got['/diagnostics']
                   for st in arr.status if 'serial_driver_node' in st.name
                   for kv in [{v.key: v.value for v in st.values}])
    graph.spin_until(reported, 10.0, 'end_codes on /diagnostics')
    # an intact counts frame with a code outside its bits is dropped and counted
    payload = np.float64(0.5).tobytes() + np.array([0, 2 ** 11] * 8, '<i2').tobytes()
    header = fmt.HEADER.pack(fmt.SYNC, 1, fmt.MEASUREMENTS_I16, 1, 16, 12, 99, 0, 1.0,
                             len(payload))
    head = header + zlib.crc32(header).to_bytes(4, 'little')
    skin.write(head + payload + zlib.crc32(head + payload).to_bytes(4, 'little'))
    graph.spin_until(lambda: drv.counter.dropped['bad_payload.range'] == 1, 10.0,
                     'the bad_payload.range drop')
    # intact codes of other bits than the spec's chain are dropped too
    skin.write(fmt.encode_frame(fmt.MEASUREMENTS_I16, 100, 0, np.zeros(16, np.int16), 0.5, bits=8))
    graph.spin_until(lambda: drv.counter.dropped['chain_bits'] == 1, 10.0, 'the chain_bits drop')
    assert len(probe.got[MEAS]) == 6 and drv.end_codes == ends


def test_bad_spec_from_the_device_is_dropped(graph, pty_skins):
    skin = pty_skins(FakeDevice(random_skin_frames(1)))
    drv = driver(graph, skin.path)
    graph.spin_until(lambda: drv.state == 'connected', 10.0, 'connect')
    skin.write(fmt.encode_frame(fmt.SPEC_JSON, 0, 1, '{"format": "nope"}'))
    graph.spin_until(lambda: drv.counter.dropped['bad_spec'] == 1, 10.0, 'the bad_spec drop')
    assert drv.spec is None


def test_tare_service_zeroes_the_skin_and_saves_a_calibration(graph, pty_skins, tmp_path):
    n = 8
    rng = np.random.default_rng(1)
    offset = rng.random((n, n)).astype(np.float32) * 0.005
    rest = offset + rng.normal(0, 1e-5, (40, n, n)).astype(np.float32)
    from tactile_bringup.fake_device import SkinFrames
    skin = pty_skins(FakeDevice(SkinFrames(rest, [''] * 40)))
    cal_path = tmp_path / 'cal.json'
    probe = graph.probe({IMAGE: Image})
    drv = driver(graph, skin.path, calibration_path=str(cal_path), tare_frames=20)
    graph.spin_until(lambda: drv.state == 'connected', 10.0, 'connect')
    client = graph.add(__import__('rclpy').node.Node('tare_client', context=graph.ctx)) \
        .create_client(Trigger, '/serial_driver_node/tare')
    graph.spin_until(client.service_is_ready, 10.0, 'the tare service')
    future = client.call_async(Trigger.Request())
    skin.send(40, rate_hz=400.0)
    graph.spin_until(future.done, 20.0, 'the tare response')
    res = future.result()
    assert res.success, res.message
    assert 'tared 8 x 8 taxels on 20 frames' in res.message and str(cal_path) in res.message
    cal = load_calibration(cal_path)
    np.testing.assert_allclose(cal.offset, offset, atol=1e-5)
    skin.join()
    graph.spin_until(lambda: len(probe.got[IMAGE]) >= 40, 10.0, 'the 40 rest frames')
    skin.send(5, wait=True)
    graph.spin_until(lambda: len(probe.got[IMAGE]) >= 45, 10.0, 'calibrated frames')
    assert np.abs(image_to_array(probe.got[IMAGE][-1])).max() < 1e-4   # tared to ~0
    # a new driver with the saved calibration applies it from the first frame
    drv2 = SerialDriverNode(context=graph.ctx, parameter_overrides=[
        Parameter('port', value='/nonexistent'),
        Parameter('calibration_path', value=str(cal_path))])
    try:
        np.testing.assert_array_equal(drv2.calibration.offset, cal.offset)
    finally:
        drv2.destroy_node()


def test_tare_fails_cleanly_without_frames(graph, pty_skins):
    skin = pty_skins(FakeDevice(random_skin_frames(1)))
    drv = driver(graph, skin.path, tare_frames=5, tare_timeout_s=0.3)
    graph.spin_until(lambda: drv.state == 'connected', 10.0, 'connect')
    res = drv._on_tare(Trigger.Request(), Trigger.Response())
    assert not res.success and 'tare failed: 0 of 5 frames' in res.message


def test_a_bad_calibration_file_refuses_to_start_naming_the_reason(graph, tmp_path):
    path = tmp_path / 'cal.json'
    path.write_text('{"format": "tactile_driver.calibration", "version": 1, "n_side": 1, '
                    '"offset": [[0]], "gain": [[-1]], "tare_frames": 0}')
    with pytest.raises(StartupError, match=r'calibration refused: .*cal.json: gain must be >= 0'):
        SerialDriverNode(context=graph.ctx, parameter_overrides=[
            Parameter('port', value='/nonexistent'),
            Parameter('calibration_path', value=str(path))])


def test_calibration_of_another_size_drops_frames_as_calibration_shape(graph, pty_skins, tmp_path):
    from tactile_driver.core.calibration import Calibration, save_calibration
    path = save_calibration(Calibration.identity(4), tmp_path / 'cal.json')
    skin = pty_skins(FakeDevice(random_skin_frames(2)))
    drv = driver(graph, skin.path, calibration_path=str(path))
    graph.spin_until(lambda: drv.state == 'connected', 10.0, 'connect')
    skin.send(2, wait=True)
    graph.spin_until(lambda: drv.counter.dropped['calibration_shape'] == 2, 10.0, 'two drops')


def test_label_only_on_touches_above_label_min_force(graph, pty_skins):
    from tactile_bringup.fake_device import SkinFrames
    images = np.zeros((6, 8, 8), np.float32)
    images[1::2, 3, 3] = 0.01          # frames 1, 3, 5 are touches
    skin = pty_skins(FakeDevice(SkinFrames(images, [''] * 6)))
    probe = graph.probe({IMAGE: Image, LABEL: Header})
    drv = driver(graph, skin.path, label='cup', label_min_force=0.005)
    graph.spin_until(lambda: drv.state == 'connected', 10.0, 'connect')
    skin.send(6, wait=True)
    graph.spin_until(lambda: len(probe.got[IMAGE]) >= 6, 10.0, '6 images')
    graph.spin_for(0.2)
    touched = [stamp_to_ns(m.header.stamp) for m in probe.got[IMAGE][1::2]]
    assert [stamp_to_ns(m.stamp) for m in probe.got[LABEL]] == touched


def test_example_params_file_declares_real_parameters_with_valid_values(graph):
    from pathlib import Path

    import yaml

    from tactile_driver.nodes.serial_driver_node import PARAMS
    cfg = Path(__file__).resolve().parents[2] / 'src/tactile_bringup/config/serial_driver.yaml'
    values = yaml.safe_load(cfg.read_text())['/**']['ros__parameters']
    assert set(values) == {p.name for p in PARAMS}
    node = SerialDriverNode(context=graph.ctx, parameter_overrides=[
        Parameter(k, value=v) for k, v in dict(values, port='/nonexistent').items()])
    node.destroy_node()
