"""Device clock -> ROS clock mapping, and the calibration file (bad files refused with a reason)."""

import json

import numpy as np
import pytest

from tactile_common.core.errors import InvalidFileError
from tactile_driver.core.calibration import (
    Calibration,
    load_calibration,
    save_calibration,
    tare,
)
from tactile_driver.core.timesync import DeviceClockMapper

pytestmark = pytest.mark.pure

OFFSET = 5_000_000_000_000  # host - device, ns


def simulate_link(n=3000, period_ns=10_000_000, skew_ppm=0.0, seed=0, spike_every=50):
    """Device stamps + receive times with a 0.2..1 ms random delay and 40 ms spikes."""
    rng = np.random.default_rng(seed)
    device = np.arange(n, dtype=np.int64) * period_ns + 123
    true_host = OFFSET + (device * (1 + skew_ppm * 1e-6)).astype(np.int64)
    delay = rng.integers(200_000, 1_000_000, n)
    delay[::spike_every] += 40_000_000
    # a serial line delivers in order: frames behind a delayed one arrive just after it
    # (100 us of wire time each), in separate reads
    receive = true_host + delay
    for k in range(1, n):
        receive[k] = max(receive[k], receive[k - 1] + 100_000)
    return device, true_host, receive


def test_offset_is_the_minimum_delay_and_spikes_do_not_move_stamps():
    device, true_host, receive = simulate_link()
    m = DeviceClockMapper(window_s=10.0)
    stamps = np.array([m.update(int(d), int(r)) for d, r in zip(device, receive)])
    err = stamps - true_host
    assert (stamps <= receive).all()                  # never later than the frame arrived
    assert (err >= 0).all()                           # never earlier than acquisition
    assert np.median(err[100:]) < 250_000             # ~ the least delay (0.2 ms), not the mean
    assert err[100:].max() < 1_000_000                # spikes of 40 ms do not leak into stamps
    assert (np.diff(stamps) > 0).all()
    naive = receive - true_host
    assert naive.max() > 40_000_000                   # what stamping on arrival would have given


def test_skew_is_tracked_within_window_times_skew():
    device, true_host, receive = simulate_link(n=6000, skew_ppm=100.0)
    m = DeviceClockMapper(window_s=5.0)
    err = np.array([m.update(int(d), int(r)) for d, r in zip(device, receive)]) - true_host
    # 100 ppm over a 5 s window: at most 0.5 ms behind the drifting offset + least delay
    assert np.abs(err[600:]).max() < 500_000 + 1_000_000


def test_device_reset_restarts_the_estimate():
    m = DeviceClockMapper()
    for k in range(10):
        m.update(10_000_000_000 + k * 10_000_000, OFFSET + k * 10_000_000)
    first = m.offset_ns
    s = m.update(5, OFFSET + 200_000_000)         # device rebooted: clock back near zero
    assert m.resets == 1 and m.offset_ns == OFFSET + 200_000_000 - 5 != first
    assert s == OFFSET + 200_000_000


def cal_file(tmp_path, **override):
    doc = {'format': 'tactile_driver.calibration', 'version': 1, 'n_side': 2,
           'offset': [[0.0, 0.1], [0.2, 0.3]], 'gain': [[1.0, 1.0], [2.0, 0.0]], 'tare_frames': 5}
    doc.update(override)
    path = tmp_path / 'cal.json'
    path.write_text(json.dumps(doc))
    return path


def test_calibration_round_trip_and_apply(tmp_path):
    cal = load_calibration(cal_file(tmp_path))
    np.testing.assert_allclose(cal.apply(np.ones((2, 2), np.float32)), [[1.0, 0.9], [1.6, 0.0]],
                               rtol=1e-6)
    out = save_calibration(cal, tmp_path / 'again.json')
    again = load_calibration(out)
    np.testing.assert_array_equal(again.offset, cal.offset)
    np.testing.assert_array_equal(again.gain, cal.gain)
    assert not list(tmp_path.glob('*.tmp'))


def test_tare_averages_frames_and_keeps_gain():
    rng = np.random.default_rng(0)
    zero = rng.random((4, 4)).astype(np.float32)
    frames = zero + rng.normal(0, 1e-4, (200, 4, 4))
    gain = np.full((4, 4), 2.0, np.float32)
    cal = tare(frames, Calibration(np.zeros((4, 4), np.float32), gain))
    np.testing.assert_allclose(cal.offset, zero, atol=5e-5)
    np.testing.assert_array_equal(cal.gain, gain)
    assert cal.tare_frames == 200
    assert np.abs(cal.apply(frames[0])).max() < 1e-3


@pytest.mark.parametrize('override, problem', [
    ({'format': 'something'}, 'format is'),
    ({'version': 2}, 'version 2 is not supported'),
    ({'n_side': 3}, 'offset must be a list of 3 rows'),
    ({'n_side': True}, 'n_side must be an integer'),
    ({'gain': [[1.0, 1.0], [1.0, -1.0]]}, 'gain must be >= 0'),
    ({'offset': [[0.0, 'x'], [0.0, 0.0]]}, 'offset must hold numbers only'),
    ({'gain': [[1.0, 1.0], [1.0]]}, 'gain must be a list of 2 rows of 2 numbers'),
    ({'extra': 1}, "unknown fields ['extra']"),
    ({'tare_frames': -1}, 'tare_frames must be a non-negative integer'),
])
def test_bad_calibration_files_are_refused_naming_file_and_reason(tmp_path, override, problem):
    path = cal_file(tmp_path, **override)
    with pytest.raises(InvalidFileError, match='cal.json') as info:
        load_calibration(path)
    assert problem in str(info.value)


@pytest.mark.parametrize('text, problem', [
    ('{"format": "tactile_driver.calibration", "version": 1, "n_side": 1, "offset": [[NaN]], '
     '"gain": [[1]], "tare_frames": 0}', 'offset contains NaN or Inf'),
    ('[' * 100000, 'nested too deeply'),
    ('not json', 'not valid JSON'),
    ('[1, 2]', 'must be a JSON object'),
])
def test_malformed_calibration_text_is_refused(tmp_path, text, problem):
    path = tmp_path / 'cal.json'
    path.write_text(text)
    with pytest.raises(InvalidFileError, match=problem):
        load_calibration(path)


def test_missing_and_binary_calibration_files(tmp_path):
    with pytest.raises(InvalidFileError, match='cannot read'):
        load_calibration(tmp_path / 'nope.json')
    (tmp_path / 'bin.json').write_bytes(b'\xff\xfe\x00')
    with pytest.raises(InvalidFileError, match='not UTF-8'):
        load_calibration(tmp_path / 'bin.json')


def test_frames_of_one_read_get_distinct_stamps_before_arrival():
    m = DeviceClockMapper()
    m.update(0, OFFSET + 500_000)
    # three frames read at once, 20 ms late: the delayed reader, not the device
    stamps = m.update_many([10_000_000, 20_000_000, 30_000_000], OFFSET + 50_000_000)
    assert stamps == [OFFSET + 10_500_000, OFFSET + 20_500_000, OFFSET + 30_500_000]
    # all three arriving at 30.5 ms: the last one sets the offset, none shares a stamp
    m2 = DeviceClockMapper()
    stamps = m2.update_many([10_000_000, 20_000_000, 30_000_000], OFFSET + 30_500_000)
    assert stamps == [OFFSET + 10_500_000, OFFSET + 20_500_000, OFFSET + 30_500_000]
