"""The viewers' pure core (no rclpy): colour map, label scoring, latency, decimation, CDR stamps."""

import numpy as np
import pytest

from tactile_tools.viewers.core import (
    LUT,
    ArrivalRate,
    Decimator,
    LabelScore,
    LatencyWindow,
    ViewerState,
    cdr_header,
    heatmap_rgb,
    stats,
)

pytestmark = pytest.mark.pure


def test_heatmap_is_the_lut_on_a_fixed_scale_and_clips():
    img = np.array([[0.0, 0.01, 0.02], [-1.0, 5.0, np.nan]], dtype=np.float32)
    rgb = heatmap_rgb(img, 0.0, 0.02)
    assert rgb.shape == (2, 3, 3) and rgb.dtype == np.uint8
    assert rgb[0, 0].tolist() == [68, 1, 84]          # viridis dark end
    assert rgb[0, 2].tolist() == [253, 231, 37]       # bright end
    assert rgb[0, 1].tolist() == LUT[128].tolist()    # 0.5 -> round(127.5) = 128
    assert rgb[1, 0].tolist() == rgb[0, 0].tolist() and rgb[1, 1].tolist() == rgb[0, 2].tolist()
    assert rgb[1, 2].tolist() == rgb[0, 0].tolist()   # NaN -> lowest colour
    auto = heatmap_rgb(np.array([[2.0, 4.0]]), 0.0, 0.0)   # vmax <= vmin: frame's own range
    assert auto[0, 0].tolist() == LUT[0].tolist() and auto[0, 1].tolist() == LUT[-1].tolist()
    assert heatmap_rgb(np.full((2, 2), 3.0), 0, 0).shape == (2, 2, 3)   # flat frame: no 0/0


def test_lut_is_monotonic_in_brightness():
    luma = LUT.astype(float) @ [0.299, 0.587, 0.114]
    assert np.all(np.diff(luma) >= -0.5) and LUT.shape == (256, 3)


def test_label_score_matches_by_stamp_in_either_order():
    s = LabelScore(pending=3)
    s.add('pred', 1, 'cup')
    s.add('truth', 1, 'cup')        # pred first
    s.add('truth', 2, 'drill')
    s.add('pred', 2, 'cup')         # truth first, wrong
    s.add('pred', 3, 'cup')         # never gets a truth
    assert (s.matched, s.correct) == (2, 1) and s.accuracy == 0.5
    classes, m = s.confusion()
    assert classes == ['cup', 'drill']
    assert m == [[1, 0], [1, 0]]    # row = truth, column = prediction
    for k in range(10, 20):         # pending predictions are bounded
        s.add('pred', k, 'cup')
    assert len(s._pred) == 3
    assert LabelScore().accuracy is None


def test_latency_percentiles_and_rate():
    w = LatencyWindow(n=100)
    assert w.percentiles() is None
    for i in range(200):
        w.add(i / 1000.0)           # only the last 100 (0.100 .. 0.199 s) are kept
    p = w.percentiles()
    assert (p['n'] == 100 and p['p50_ms'] == pytest.approx(149.5)
            and p['p99_ms'] == pytest.approx(198.01))
    r = ArrivalRate(window_s=2.0)
    for i in range(300):
        r.add(i * 0.01)             # 100 Hz for 3 s
    assert r.rate(2.99) == pytest.approx(100.0, rel=0.01)
    assert r.rate(10.0) == 0.0


def test_rate_is_timed_by_stamps_when_the_viewer_drains_a_burst():
    """A 50 Hz stream received by a viewer that stalls for 0.4 s twice a second and then drains
    the queue: arrival times alone report ~70 Hz, the stamps 50 Hz."""
    by_arrival, by_stamp = ArrivalRate(), ArrivalRate()
    for i in range(150):                       # 3 s at 50 Hz
        stamp = i * 0.02
        phase = stamp % 0.5
        arrival = stamp - phase + 0.4 if phase < 0.4 else stamp   # held back, then a burst
        by_arrival.add(arrival)
        by_stamp.add(arrival, stamp)
    now = 2.5                                  # just after a burst
    assert by_arrival.rate(now) > 70
    assert by_stamp.rate(now) == pytest.approx(50.0, rel=0.02)
    assert by_stamp.rate(10.0) == 0.0          # silence still reads 0


def test_decimator_holds_the_rate():
    d = Decimator(30.0)
    passed = sum(d.due(i / 1000.0) for i in range(3000))     # 1 kHz for 3 s
    assert 89 <= passed <= 91
    d = Decimator(30.0)
    assert d.due(0.0) and d.due(100.0) and not d.due(100.001)  # after a stall: no burst


def _header_cdr(sec, nanosec, frame, little=True):
    import struct
    e = '<' if little else '>'
    raw = frame.encode() + b'\0'
    return bytes([0, 1 if little else 0, 0, 0]) + struct.pack(e + 'iII', sec, nanosec,
                                                              len(raw)) + raw


def test_cdr_header_reads_stamp_and_frame():
    assert cdr_header(_header_cdr(3, 5, 'cup')) == (3_000_000_005, 'cup')
    assert cdr_header(_header_cdr(7, 1, 'x', little=False)) == (7_000_000_001, 'x')
    assert cdr_header(_header_cdr(1, 0, '')) == (1_000_000_000, '')


def test_cdr_header_equals_rclpy_serialisation():
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Header

    from tactile_common.ros.conversions import array_to_image, ns_to_stamp
    cdr = serialize_message(Header(stamp=ns_to_stamp(12_345_678_901), frame_id='salmon_can'))
    assert cdr_header(cdr) == (12_345_678_901, 'salmon_can')
    img = serialize_message(array_to_image(np.ones((4, 4)), ns_to_stamp(99), 'tactile_skin'))
    assert cdr_header(img) == (99, 'tactile_skin')


def test_viewer_state_shows_the_truth_of_the_shown_prediction():
    st = ViewerState()
    st.on_label('truth', _header_cdr(1, 0, 'cup'), 1_000_000_000)
    st.on_label('truth', _header_cdr(2, 0, 'drill'), 2_000_000_000)
    st.on_label('pred', _header_cdr(1, 0, 'cup'), 1_010_000_000)    # late prediction of frame 1
    f = stats(st.frame(2.0))
    assert (f['pred'], f['truth']) == ('cup', 'cup')                # not the newer 'drill'
    assert f['matched'] == 1 and f['accuracy'] == 1.0
    assert f['latency']['classifier']['p50_ms'] == pytest.approx(10.0)


# -- class probabilities and decisions per press ---------------------------------------------------

def _proba_cdr(values, names, sec=5, nanosec=0):
    from tactile_common.core.cdr import ImageWriter
    v = np.asarray(values, dtype=np.float32).reshape(1, -1)
    return ImageWriter(','.join(names), 1, v.shape[1]).serialize(v, sec, nanosec)


def _decision(press, name, stamp_s, confidence=0.95, t=0.0123):
    import json
    return json.dumps({'press': press, 'class': name, 'confidence': confidence,
                       'time_since_onset_s': t, 'frames': 13, 'rule': 'consecutive',
                       'threshold': 0.9, 'stamp': {'sec': stamp_s, 'nanosec': 0},
                       'onset': {'sec': stamp_s, 'nanosec': 0}})


def test_probabilities_show_the_top_classes_of_the_newest_frame_highest_first():
    st = ViewerState(top_classes=3)
    assert stats(st.frame(0.0))['probabilities'] is None
    st.on_probabilities(_proba_cdr([0.1, 0.6, 0.05, 0.25], ['cup', 'drill', 'can', 'ball']), 1)
    p = stats(st.frame(0.0))['probabilities']
    assert p['stamp_ns'] == 5_000_000_000 and p['classes'] == 4
    assert [n for n, _ in p['top']] == ['drill', 'ball', 'cup']
    assert [q for _, q in p['top']] == pytest.approx([0.6, 0.25, 0.1])
    st.on_probabilities(_proba_cdr([0.9, 0.1], ['cup', 'drill'], sec=6), 2)
    assert stats(st.frame(0.0))['probabilities']['top'][0] == ['cup', pytest.approx(0.9)]


def test_malformed_probabilities_are_counted_as_drops_and_keep_the_last_good_ones():
    from tactile_common.core.cdr import ImageWriter
    st = ViewerState()
    st.on_probabilities(_proba_cdr([0.3, 0.7], ['cup', 'drill']), 1)
    good = _proba_cdr([0.5, 0.5], ['a', 'b'])
    bad = [
        _proba_cdr([0.2, 0.3, 0.5], ['a', 'b']),          # 3 columns, 2 names
        _proba_cdr([0.5, float('nan')], ['a', 'b']),      # not finite
        ImageWriter('a,b', 2, 1).serialize(np.array([0.5, 0.5]), 5, 0),   # 2 x 1, not 1 x 2
        good[:20],                                         # truncated
        b'',
        good.replace(b'32FC1', b'64FC1'),                  # another encoding
    ]
    for cdr in bad:
        st.on_probabilities(cdr, 2)                        # never raises
    f = stats(st.frame(0.0))
    assert f['drops']['probabilities'] == len(bad)
    assert f['probabilities']['top'][0][0] == 'drill' and f['counts']['probabilities'] == 1


def test_decisions_are_judged_by_the_true_label_of_the_deciding_frame_in_either_order():
    st = ViewerState()
    st.on_label('truth', _header_cdr(1, 0, 'cup'), 0)
    st.on_decision(_decision(0, 'cup', 1), 0)            # truth first, right
    st.on_decision(_decision(1, 'cup', 2), 0)            # decision first ...
    st.on_label('truth', _header_cdr(2, 0, 'drill'), 0)  # ... then its frame's truth: wrong
    st.on_decision(_decision(2, 'can', 3, confidence=0.5, t=0.0301), 0)   # truth never comes
    f = stats(st.frame(0.0))
    d = f['decisions']                                   # newest first
    assert [x['press'] for x in d] == [2, 1, 0]
    assert [x['correct'] for x in d] == [None, False, True]
    assert [x['truth'] for x in d] == [None, 'drill', 'cup']
    assert d[0]['class'] == 'can' and d[0]['confidence'] == 0.5
    assert d[0]['time_ms'] == pytest.approx(30.1)
    assert f['presses'] == {'decided': 3, 'judged': 2, 'correct': 1, 'accuracy': 0.5}


def test_only_the_last_n_decisions_are_listed_but_all_are_counted():
    st = ViewerState(decisions_n=4)
    for k in range(10):
        st.on_label('truth', _header_cdr(k + 1, 0, 'cup'), 0)
        st.on_decision(_decision(k, 'cup' if k % 2 else 'drill', k + 1), 0)
    f = stats(st.frame(0.0))
    assert [x['press'] for x in f['decisions']] == [9, 8, 7, 6]
    assert f['presses'] == {'decided': 10, 'judged': 10, 'correct': 5, 'accuracy': 0.5}


@pytest.mark.parametrize('text', [
    'not json', b'\xff\xfe', '[]', '3', 'null', '{}', '[' * 100_000,
    _decision(0, 'cup', 1).replace('"press": 0', '"press": "zero"'),
    _decision(0, 'cup', 1).replace('"press": 0', '"press": true'),
    _decision(0, 'cup', 1).replace('"class": "cup"', '"class": 7'),
    _decision(0, 'cup', 1).replace('"class": "cup"', '"class": ""'),
    _decision(0, 'cup', 1).replace('"confidence": 0.95', '"confidence": NaN'),
    _decision(0, 'cup', 1).replace('"confidence": 0.95', '"confidence": "high"'),
    _decision(0, 'cup', 1).replace('"time_since_onset_s": 0.0123, ', ''),
    _decision(0, 'cup', 1).replace('"stamp": {"sec": 1, "nanosec": 0}', '"stamp": 1'),
    _decision(0, 'cup', 1).replace('"stamp": {"sec": 1, "nanosec": 0}',
                                   '"stamp": {"sec": 1.5, "nanosec": 0}'),
    _decision(0, 'cup', 1).replace('"stamp": {"sec": 1, "nanosec": 0}',
                                   '"stamp": {"sec": -1, "nanosec": 0}'),
])
def test_a_malformed_decision_is_counted_as_a_drop_not_raised(text):
    st = ViewerState()
    st.on_decision(text, 0)
    f = stats(st.frame(0.0))
    assert f['drops']['decision'] == 1 and f['decisions'] == []
    assert f['presses']['decided'] == 0
    st.on_decision(_decision(0, 'cup', 1), 0)             # and the next good one still shows
    assert stats(st.frame(0.0))['presses']['decided'] == 1
