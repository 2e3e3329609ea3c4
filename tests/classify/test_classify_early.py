"""One decision per press (tactile_classify.core.early): the rules, the evidence, the detector."""

import numpy as np
import pytest

from tactile_classify.core.early import (
    ConsecutiveRule,
    ContactDetector,
    SequentialRule,
    accumulate_log_proba,
    anytime_log_evidence,
    fit_evidence_weight,
)

pytestmark = pytest.mark.pure


def stream_of(tops, conf, M=4):
    """(F, M) probabilities: frame f puts ``conf[f]`` on class ``tops[f]``, the rest evenly."""
    F = len(tops)
    p = np.tile((1 - np.asarray(conf, float))[:, None] / (M - 1), (1, M))
    p[np.arange(F), tops] = conf
    return p


def times(F, dt=1e-3):
    return np.arange(F) * dt


def test_consecutive_rule_waits_for_k_frames_over_the_threshold():
    p = stream_of([2] * 8, [0.5, 0.95, 0.95, 0.5, 0.95, 0.96, 0.97, 0.99])
    d = ConsecutiveRule(threshold=0.9, k=3).decide(p, times(8))
    assert (d.label, d.frame, d.time) == (2, 6, pytest.approx(0.006))
    assert d.confidence == pytest.approx(0.97)
    assert ConsecutiveRule(threshold=0.9, k=1).decide(p, times(8)).frame == 1
    assert ConsecutiveRule(threshold=0.99, k=1).decide(p, times(8)).frame == 7
    assert ConsecutiveRule(threshold=0.9, k=5).decide(p, times(8)) is None


def test_consecutive_rule_restarts_the_run_when_the_top_class_changes():
    p = stream_of([1, 1, 3, 3, 3], [0.95] * 5)
    d = ConsecutiveRule(threshold=0.9, k=3).decide(p, times(5))
    assert (d.label, d.frame) == (3, 4)


def test_sequential_rule_accumulates_until_the_posterior_reaches_the_threshold():
    p = stream_of([1] * 10, [0.4] * 10)      # 0.4 against 0.2 each: log-ratio ln 2 per frame
    # posterior after n frames: 2^n / (2^n + 3); >= 0.99 first at n = 9 (frame 8)
    d = SequentialRule(threshold=0.99).decide(p, times(10))
    assert (d.label, d.frame) == (1, 8)
    assert d.confidence == pytest.approx(2 ** 9 / (2 ** 9 + 3))
    # half the weight: twice the frames are needed (n w ln 2 >= ln 297 -> n = 17 > 10)
    assert SequentialRule(threshold=0.99, weight=0.5).decide(p, times(10)) is None
    assert SequentialRule(threshold=0.5, min_frames=4).decide(p, times(10)).frame == 3


def test_a_higher_threshold_decides_later_and_never_earlier():
    rng = np.random.default_rng(0)
    P = rng.dirichlet(np.ones(5) * 0.6, size=(40, 60))
    P[..., 2] += 0.15
    P /= P.sum(axis=2, keepdims=True)
    frames = [SequentialRule(threshold=t, weight=0.7).decide_batch(P, times(60))['frame']
              for t in (0.8, 0.95, 0.99)]
    for lo, hi in zip(frames, frames[1:], strict=False):
        both = (lo >= 0) & (hi >= 0)
        assert np.all(hi[both] >= lo[both]) and np.all(lo[hi >= 0] >= 0)


@pytest.mark.parametrize('rule', [ConsecutiveRule(threshold=0.8, k=2),
                                  SequentialRule(threshold=0.97, weight=0.8)],
                         ids=['consecutive', 'sequential'])
def test_the_stream_decides_once_per_press_as_the_batch_does(rule):
    rng = np.random.default_rng(1)
    P = rng.dirichlet(np.ones(4) * 0.5, size=(30, 25))
    P[:8] = 0.25            # presses without evidence: never decided
    batch = rule.decide_batch(P, times(25))
    st = rule.stream()
    for s in range(30):
        st.reset()
        got = [st.update(P[s, f], f * 1e-3) for f in range(25)]
        fired = [i for i, d in enumerate(got) if d is not None]
        assert len(fired) <= 1
        if batch['decided'][s]:
            assert fired == [batch['frame'][s]] and got[fired[0]].label == batch['label'][s]
        else:
            assert fired == []
    assert batch['decided'].any() and not batch['decided'].all()


def test_frames_off_the_press_add_no_evidence_and_cannot_decide():
    p = stream_of([0] * 6, [0.9] * 6)
    valid = np.array([[False, False, True, True, True, True]])
    r = SequentialRule(threshold=0.5).decide_batch(p[None], times(6), valid)
    assert r['frame'][0] == 2 and r['time'][0] == pytest.approx(0.002)
    L = accumulate_log_proba(p[None], valid)[0]
    np.testing.assert_allclose(L[1], 0.0)
    np.testing.assert_allclose(L[3], 2 * np.log(p[0]))
    r = ConsecutiveRule(threshold=0.5, k=3).decide_batch(p[None], times(6), valid)
    assert r['frame'][0] == 4


def test_undecided_presses_report_no_label_and_no_time():
    p = stream_of([0, 1, 2, 3], [0.3] * 4)
    r = SequentialRule(threshold=0.999).decide_batch(p[None], times(4))
    assert not r['decided'][0] and r['label'][0] == -1 and r['frame'][0] == -1
    assert np.isnan(r['time'][0]) and np.isnan(r['confidence'][0])


def test_anytime_evidence_replaces_the_partial_frame_by_the_longer_prefix():
    # two levels (k = m / 2, m), two frames, three classes
    lp = np.log(np.array([
        [[[0.5, 0.25, 0.25], [0.6, 0.2, 0.2]]],      # prefix level
        [[[0.7, 0.2, 0.1], [0.8, 0.1, 0.1]]],        # full frames
    ]))
    ev = anytime_log_evidence(lp)
    assert ev.shape == (1, 4, 3)
    np.testing.assert_allclose(ev[0, 0], lp[0, 0, 0])                  # frame 0, half
    np.testing.assert_allclose(ev[0, 1], lp[1, 0, 0])                  # frame 0, whole
    np.testing.assert_allclose(ev[0, 2], lp[1, 0, 0] + lp[0, 0, 1])    # + frame 1, half
    np.testing.assert_allclose(ev[0, 3], lp[1, 0, 0] + lp[1, 0, 1])    # + frame 1, whole
    r = SequentialRule(threshold=0.8).decide_evidence(ev, np.arange(4) * 0.5e-3)
    assert r['frame'][0] == 2 and r['time'][0] == pytest.approx(1e-3)


def test_evidence_weight_undoes_frames_that_repeat_the_same_evidence():
    rng = np.random.default_rng(2)
    S, n, M, repeat = 400, 6, 4, 4
    y = rng.integers(0, M, S)
    # calibrated frames: logits centred on the true class, independent between frames
    Z = rng.normal(0, 1.0, (S, n, M))
    Z[np.arange(S), :, y] += 1.0
    P = np.exp(Z) / np.exp(Z).sum(axis=2, keepdims=True)
    w_indep = fit_evidence_weight(P, y, log10_range=(-2.0, 1.0))
    w_rep = fit_evidence_weight(np.repeat(P, repeat, axis=1), y, log10_range=(-2.0, 1.0))
    assert w_rep == pytest.approx(w_indep / repeat, rel=0.15)


def test_contact_detector_alarms_after_contact_and_not_at_rest():
    rng = np.random.default_rng(3)
    D = 16
    rest = rng.normal(0, 1, (20_000, D))
    det = ContactDetector(drift=0.5, arl=20_000).fit(rest)
    # a long quiet stream: few false alarms
    quiet = rng.normal(0, 1, (1, 20_000, D))
    assert det.in_contact(quiet).sum() < 0.02 * 20_000
    # contact from frame 20 (400 rest frames in all: 0.02 false alarms expected): a shift on a
    # quarter of the features, about 3 rest standard deviations of the statistic per frame
    F = 150
    X = rng.normal(0, 1, (20, F, D))
    X[:, 20:, :4] += 2.0
    onset = det.onset_frame(X)
    assert np.all(onset >= 20) and np.all(onset < 30)
    inside = det.in_contact(X)
    assert not inside[:, :20].any() and inside[:, 50:].all()


def test_contact_detector_ends_the_press_after_quiet_frames():
    rng = np.random.default_rng(4)
    det = ContactDetector(drift=0.5, arl=500, n_off=10).fit(rng.normal(0, 1, (5_000, 8)))
    X = rng.normal(0, 1, (1, 300, 8))
    X[:, 50:150] += 2.0
    inside = det.in_contact(X)[0]
    assert inside[60:150].all() and not inside[170:].any()


def test_contact_detector_stream_starts_and_ends_presses_as_the_batch_does():
    rng = np.random.default_rng(5)
    det = ContactDetector(drift=0.5, arl=500, n_off=10, off_level=2.0).fit(
        rng.normal(0, 1, (5_000, 8)))
    X = rng.normal(0, 1, (300, 8))
    X[40:120] += 2.0
    X[200:260] += 2.0
    batch = det.in_contact(X[None])[0]
    st = det.stream()
    live, starts, ends = [], [], []
    for f in range(300):
        live.append(st.update(X[f]))
        if st.started:
            starts.append(f)
        if st.ended:
            ends.append(f)
    live = np.array(live)
    assert starts == [int(i) for i in np.flatnonzero(np.diff(batch.astype(int)) == 1) + 1]
    assert len(ends) == len(starts) == 2
    # the stream reports the quiet run that ends a press as in the press; otherwise the same
    for e in ends:
        live[e - 9:e] = False
    np.testing.assert_array_equal(live, batch)


@pytest.mark.parametrize('make, match', [
    (lambda: ConsecutiveRule(threshold=1.5, k=2), 'threshold'),
    (lambda: ConsecutiveRule(threshold=0.9, k=0), 'k'),
    (lambda: SequentialRule(threshold=0.9, weight=0.0), 'weight'),
    (lambda: SequentialRule(threshold=0.9, min_frames=0), 'min_frames'),
])
def test_bad_rule_parameters_are_rejected(make, match):
    with pytest.raises(ValueError, match=match):
        make().decide_batch(np.full((1, 3, 2), 0.5), times(3))


def test_bad_press_arrays_are_rejected():
    with pytest.raises(ValueError, match='proba must be'):
        SequentialRule().decide(np.full((3, 2), 0.5), times(4))
    with pytest.raises(ValueError, match='finite'):
        ConsecutiveRule().stream().update([np.nan, 1.0], 0.0)
    with pytest.raises(ValueError, match='X_rest'):
        ContactDetector().fit(np.zeros((1, 3)))
