"""Deciding while the press is still happening: the offline experiment.

Every object is pressed under every perturbation as a press in time (``tactile_sim.core.press``:
approach, contact onset, 10 mm deepening over ``press_ms[0]`` ms, hold, release) at 1 kHz, each
frame measured by one SBHE (m = max ``m_values``; the first k rows of an SBHE draw are the SBHE of
m = k with the same seed, so m = 16 and every prefix of the anytime variant are column prefixes
of the same frames). The perturbations are split as the paper does (development 40 %,
validation 20 %, test 40 %).

Two things the classifier may know about the press (``modes``):

``'known'``   the arm's travel past the object's top (the paper's protocol presses 10 mm past
              the top, so it knows where the top is); depth bins index the models.
``'detected'`` only the skin: a CUSUM contact detector fitted on the approach frames alarms, and
              the arm's travel since the alarm indexes the models (trained on the same detector's
              alarms on training presses).

Per depth bin one calibrated DAGSVM (``tactile_classify.core.partial``); per frame class
probabilities; per press one decision by the sequential rule (accumulated evidence with a
tempering weight) or the k-consecutive rule. The evidence weight and the operating threshold
are chosen on the validation presses with the development-only models; everything reported is
on the test presses, with times since the geometric contact onset (the first taxel touching).

``run(cfg)`` returns a JSON-ready dict; ``write_outputs`` writes it with the figures.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from tactile_classify.core.calibration import (
    PairwiseCouplingCalibrator,
    SoftmaxCalibrator,
    expected_calibration_error,
    negative_log_likelihood,
    pair_scores,
    reliability_curve,
)
from tactile_classify.core.dagsvm import dag_decide
from tactile_classify.core.early import (
    ConsecutiveRule,
    ContactDetector,
    SequentialRule,
    accumulate_log_proba,
    anytime_log_evidence,
    fit_evidence_weight,
)
from tactile_classify.core.partial import DepthBinnedClassifier
from tactile_classify.core.splits import observation_masks, perturbation_splits

PRESS, HOLD = 1, 2          # tactile_sim.core.press phase codes
_CHUNK = 20_000             # frames per predict call (bounds the coupling's (k, M+1, M+1) arrays)


@dataclass
class EarlyConfig:
    """What to run. The defaults are the issue's operating point."""
    seed: int = 0                    # press noise (speed i: SeedSequence([seed, i]))
    split_seed: int = 0
    phi_seed: int = 0
    mesh_dir: str | None = None
    objects: tuple | None = None     # class ids; None = the paper's 16
    perturbations: tuple | None = None   # indices into perturbation_grid(); None = all 360
    rate_hz: float = 1000.0
    depth_mm: float = 10.0
    press_ms: tuple = (100.0, 30.0)  # the first is the training speed
    approach_ms: float = 10.0
    hold_ms: float = 20.0
    release_ms: float = 20.0
    noise_sigma: float = 0.001
    m_values: tuple = (16, 64)
    prefix_levels: tuple = (4, 8, 16, 32, 64)    # anytime: prefix models (known mode)
    modes: tuple = ('known', 'detected')
    edges_mm: tuple = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 9.95, 10.0)
    detected_edges_mm: tuple = (-0.001, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0)
    dev_frac: float = 0.40
    val_frac: float = 0.20
    C_step_log2: int = 2
    patience: int = 2
    thresholds: tuple = (0.5, 0.7, 0.8, 0.9, 0.95, 0.98, 0.99, 0.995, 0.999, 0.9999)
    target_val_accuracy: float = 0.97    # operating threshold: the smallest reaching it on val
    consecutive: tuple = ((0.8, 3), (0.9, 3), (0.9, 5), (0.95, 5))
    detector_drift: float = 0.5
    detector_arl: float = 10_000.0
    ece_bins: int = 15
    anchor_ms: float = 20.0              # ACTS: classification within 20 ms of contact


def quick_config(**over) -> EarlyConfig:
    """A few objects and poses, two bins, two levels: seconds, for tests."""
    base = dict(objects=('racquetball', 'cracker_box', 'tuna_can', 'banana'),
                perturbations=tuple(range(0, 360, 12)), press_ms=(40.0, 20.0), hold_ms=5.0,
                release_ms=5.0, approach_ms=5.0, m_values=(8, 16), prefix_levels=(8, 16),
                edges_mm=(0.0, 4.0, 9.95, 10.0), detected_edges_mm=(-0.001, 4.0, 10.0),
                dev_frac=0.5, val_frac=0.25, C_step_log2=6, thresholds=(0.9, 0.99),
                consecutive=((0.9, 2),), detector_arl=50.0)
    base.update(over)
    return EarlyConfig(**base)


# ---------------------------------------------------------------------------- data
def _operator(cfg: EarlyConfig):
    """The SBHE of the largest m, and whether its row prefixes are the smaller SBHEs."""
    from tactile_cs.core.sbhe import make_operator
    top = max(max(cfg.m_values), max(cfg.prefix_levels))
    op = make_operator('sbhe', 4096, top, 32, cfg.phi_seed)
    dense = op.to_dense()
    prefix_ok = all(np.array_equal(make_operator('sbhe', 4096, k, 32, cfg.phi_seed).to_dense(),
                                   dense[:k])
                    for k in sorted(set(cfg.m_values) | set(cfg.prefix_levels)) if k < top)
    return op, prefix_ok


def _speed_seed(seed: int, i: int) -> int:
    return int(np.random.SeedSequence([int(seed), int(i)]).generate_state(1)[0])


def simulate(cfg: EarlyConfig, op, progress: bool = True) -> tuple[list, object]:
    """Press datasets, one per speed (the training speed: every perturbation; the others: test
    perturbations only), and the split."""
    from tactile_sim.core.press import PressProfile, generate_press_dataset, press_schedule

    perts = np.arange(360) if cfg.perturbations is None else np.asarray(cfg.perturbations)
    split = perturbation_splits(len(perts), cfg.dev_frac, cfg.val_frac, 1, cfg.split_seed)[0]
    out = []
    for i, press_ms in enumerate(cfg.press_ms):
        prof = PressProfile(depth=cfg.depth_mm * 1e-3, press_s=press_ms * 1e-3,
                            hold_s=cfg.hold_ms * 1e-3, release_s=cfg.release_ms * 1e-3,
                            approach_s=cfg.approach_ms * 1e-3)
        sched = press_schedule(prof, cfg.rate_hz)
        which = perts if i == 0 else perts[split.test]
        ds = generate_press_dataset(list(cfg.objects) if cfg.objects else None, sched,
                                    perturbations=which, noise_sigma=cfg.noise_sigma,
                                    seed=_speed_seed(cfg.seed, i), mesh_dir=cfg.mesh_dir,
                                    transform=op.apply, transform_name=op.spec.fingerprint,
                                    progress=progress)
        out.append(ds)
    return out, split


@dataclass
class _Presses:
    """The per-frame view of one press dataset for one mode and level."""
    X: np.ndarray          # (S, F, D) float32 features
    y: np.ndarray          # (S,)
    depth: np.ndarray      # (S, F) m, what indexes the models
    valid: np.ndarray      # (S, F) frames the classifier sees
    tso: np.ndarray        # (S, F) s since contact onset
    press_depth: np.ndarray    # (S, F) m, the arm's travel past the object's top
    alarm: np.ndarray | None   # (S,) alarm frame (detected mode), -1 none


def _view(ds, rows, mode: str, detector, level: int) -> _Presses:
    X = ds.frames[rows]
    sched = ds.schedule
    S, F = X.shape[:2]
    in_press = np.isin(sched.phases, (PRESS, HOLD))[None, :].repeat(S, axis=0)
    p = np.broadcast_to(sched.depths[None, :], (S, F))
    tso = ds.time_since_onset[rows]
    if mode == 'known':
        return _Presses(X, ds.labels[rows], np.array(p), in_press & (p > 0), tso, np.array(p), None)
    contact = detector.in_contact(X[:, :, :level])
    alarm = np.where(contact.any(axis=1), np.argmax(contact, axis=1), -1)
    f = np.arange(F)[None, :]
    # the first detected press only, from its alarm until it ends or the release starts
    first_run = contact & (np.cumsum(~contact & (f > alarm[:, None]), axis=1) == 0)
    valid = first_run & (alarm[:, None] >= 0) & (f >= alarm[:, None]) & \
        (sched.phases[None, :] != 3)
    # a false alarm while approaching sees more travel than the press depth: count it as full
    travel = np.minimum(p - sched.depths[np.maximum(alarm, 0)][:, None], sched.profile.depth)
    return _Presses(X, ds.labels[rows], np.where(valid, travel, np.nan), valid, tso, np.array(p),
                    alarm)


def _training_frames(v: _Presses, edges_m: np.ndarray, rng) -> tuple[np.ndarray, np.ndarray]:
    """One random valid frame per press per depth bin -> (press index, frame index) arrays."""
    b = np.searchsorted(edges_m, np.nan_to_num(v.depth, nan=-np.inf), side='left') - 1
    ok = v.valid & (b >= 0) & (b < len(edges_m) - 1)
    ss, ff = [], []
    for s in range(v.X.shape[0]):
        for k in np.unique(b[s][ok[s]]).tolist():
            frames = np.flatnonzero(ok[s] & (b[s] == k))
            ss.append(s)
            ff.append(int(frames[rng.integers(frames.size)]))
    return np.asarray(ss, dtype=np.int64), np.asarray(ff, dtype=np.int64)


def _score(clf: DepthBinnedClassifier, v: _Presses, level: int, use: str):
    """Per-frame DAG labels (S, F) (-1 off the press) and probabilities (S, F, M) (uniform off)."""
    S, F = v.valid.shape
    M = len(clf.classes_)
    dag = np.full((S, F), -1, dtype=np.int64)
    P = np.full((S, F, M), 1.0 / M)
    s, f = np.nonzero(v.valid)
    for lo in range(0, s.size, _CHUNK):
        ss, ff = s[lo:lo + _CHUNK], f[lo:lo + _CHUNK]
        lab, prob = clf.predict_with_proba(v.X[ss, ff, :level].astype(np.float64), v.depth[ss, ff],
                                           use=use)
        dag[ss, ff] = np.searchsorted(clf.classes_, lab)
        P[ss, ff] = prob
    return dag, P


# ---------------------------------------------------------------------------- metrics
def _quantiles(a) -> dict:
    a = np.asarray(a, dtype=np.float64)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return {'n': 0}
    q = np.percentile(a, [10, 25, 50, 75, 90])
    return {'n': int(a.size), 'p10': float(q[0]), 'p25': float(q[1]), 'median': float(q[2]),
            'p75': float(q[3]), 'p90': float(q[4]), 'mean': float(a.mean())}


def _per_class(r: dict, y_idx: np.ndarray, names) -> dict:
    """{class: {'correct', 'median_time_ms'}} of one rule's decisions."""
    out = {}
    for c, name in enumerate(names):
        rows = y_idx == c
        ok = r['decided'][rows] & (r['label'][rows] == c)
        t = r['time'][rows][r['decided'][rows]] * 1e3
        out[name] = {'correct': float(ok.mean()) if rows.any() else None,
                     'median_time_ms': float(np.median(t)) if t.size else None}
    return out


def _decision_summary(r: dict, v: _Presses, y_idx: np.ndarray) -> dict:
    S = len(y_idx)
    decided = r['decided']
    correct = decided & (r['label'] == y_idx)
    rows = np.flatnonzero(decided)
    f = r['frame'][rows]
    depth_mm = v.press_depth[rows, f] * 1e3
    conf = r['confidence'][rows]
    return {'presses': S, 'decided': float(decided.mean()), 'correct': float(correct.mean()),
            'accuracy_of_decided': float(correct[rows].mean()) if rows.size else None,
            'time_ms': _quantiles(r['time'][rows] * 1e3),
            'depth_mm': _quantiles(depth_mm),
            'decision_ece': (_ece_binary(conf, correct[rows]) if rows.size else None)}


def _ece_binary(conf, correct, n_bins: int = 15) -> float:
    """ECE of one confidence per decision against its correctness."""
    conf = np.asarray(conf, dtype=np.float64)
    b = np.clip(np.ceil(conf * n_bins).astype(np.int64) - 1, 0, n_bins - 1)
    err = 0.0
    for k in np.unique(b).tolist():
        m = b == k
        err += m.sum() / conf.size * abs(float(np.mean(correct[m])) - float(np.mean(conf[m])))
    return float(err)


def _time_curves(v: _Presses, y_idx, dag, post, rate_hz) -> dict:
    """Accuracy against time since contact onset, on a grid of one frame: per-frame DAG
    decisions and the argmax of the accumulated posterior (frames off the press count as
    wrong; both over all presses)."""
    step = 1.0 / rate_hz
    k = np.rint(v.tso / step).astype(np.int64)
    lo, hi = int(k.min()), int(k.max())
    frame_ok = (dag == y_idx[:, None]) & v.valid
    seen = np.maximum.accumulate(v.valid, axis=1)
    post_ok = (np.argmax(post, axis=2) == y_idx[:, None]) & seen
    t, fa, pa, n = [], [], [], []
    for kk in range(lo, hi + 1):
        m = k == kk
        if m.sum() < 0.5 * len(y_idx):
            continue
        t.append(kk * step * 1e3)
        fa.append(float(frame_ok[m].mean()))
        pa.append(float(post_ok[m].mean()))
        n.append(int(m.sum()))
    return {'time_ms': t, 'frame_accuracy': fa, 'accumulated_accuracy': pa, 'n': n}


def _pick_threshold(rule_kw, P_val, v_val, y_val, thresholds, target) -> float:
    """The smallest threshold whose correct-decision fraction on validation presses reaches
    ``target`` (else the largest)."""
    for thr in sorted(thresholds):
        r = SequentialRule(threshold=thr, **rule_kw).decide_batch(P_val, v_val.tso, v_val.valid)
        if np.mean(r['decided'] & (r['label'] == y_val)) >= target:
            return float(thr)
    return float(max(thresholds))


def _histogram(times_ms, width_ms: float = 2.0) -> dict:
    a = np.asarray(times_ms, dtype=np.float64)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return {'edges_ms': [], 'count': []}
    edges = np.arange(math.floor(a.min() / width_ms) * width_ms, a.max() + width_ms, width_ms)
    if edges.size < 2:
        edges = np.array([edges[0], edges[0] + width_ms])
    c, e = np.histogram(a, bins=edges)
    return {'edges_ms': e.tolist(), 'count': c.astype(int).tolist()}


# ---------------------------------------------------------------------------- the run
def run(cfg: EarlyConfig | None = None, progress: bool = True) -> dict:
    """Simulate, train, decide, measure. Returns the JSON-ready results (no timings: the same
    seeds give the same bytes)."""
    from tqdm import tqdm

    cfg = cfg or EarlyConfig()
    op, prefix_ok = _operator(cfg)
    datasets, split = simulate(cfg, op, progress)
    train_ds = datasets[0]
    dev, val, test = observation_masks(train_ds.perturbation, split,
                                       np.unique(train_ds.perturbation))
    levels = sorted(set(cfg.m_values) | set(cfg.prefix_levels))
    edges = {'known': np.asarray(cfg.edges_mm) * 1e-3,
             'detected': np.asarray(cfg.detected_edges_mm) * 1e-3}
    jobs = [(mode, lv) for mode in cfg.modes
            for lv in (levels if mode == 'known' else sorted(cfg.m_values))]
    results = {'settings': asdict(cfg), 'operator': {'fingerprint': op.spec.fingerprint,
                                                     'prefix_rows_are_smaller_sbhe': prefix_ok},
               'classes': list(train_ds.class_names),
               'split': {'dev_presses': int(dev.sum()), 'val_presses': int(val.sum()),
                         'test_presses': int(test.sum())},
               'onset_depth_mm': _quantiles(train_ds.onset_depth * 1e3),
               'detector': {}, 'models': {}, 'configs': [], 'calibrators': {}, 'anytime': {}}
    bar = tqdm(total=len(jobs), desc='early: models', unit='model', disable=not progress)
    fitted, detectors, weights, thresholds = {}, {}, {}, {}
    val_cache = {}
    for mode, lv in jobs:
        det = None
        if mode == 'detected':
            rest = train_ds.frames[dev][:, train_ds.schedule.phases == 0, :lv]
            det = ContactDetector(drift=cfg.detector_drift, arl=cfg.detector_arl).fit(
                rest.reshape(-1, lv))
            detectors[lv] = det
        vd, vv = _view(train_ds, dev, mode, det, lv), _view(train_ds, val, mode, det, lv)
        rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, cfg.split_seed,
                                                           cfg.modes.index(mode)]))
        sd, fd = _training_frames(vd, edges[mode], rng)
        sv, fv = _training_frames(vv, edges[mode], rng)
        clf = DepthBinnedClassifier(edges=edges[mode], C_step_log2=cfg.C_step_log2,
                                    patience=cfg.patience)
        clf.fit(vd.X[sd, fd, :lv].astype(np.float64), vd.y[sd], vd.depth[sd, fd],
                vv.X[sv, fv, :lv].astype(np.float64), vv.y[sv], vv.depth[sv, fv])
        fitted[mode, lv] = clf
        results['models'][f'{mode}:{lv}'] = {
            'best_C': clf.best_C_.tolist(), 'n_train': clf.n_train_.tolist(),
            'beta': [float(c.beta_) for c in clf.calibrators_],
            'bin_classes': [int(len(c)) for c in clf.bin_classes_]}
        # the sequential rule's weight and threshold: on validation presses, development models
        _, P_val = _score(clf, vv, lv, 'dev')
        w = fit_evidence_weight(P_val, vv.y, vv.valid)
        weights[mode, lv] = w
        thresholds[mode, lv] = _pick_threshold({'weight': w}, P_val, vv, vv.y, cfg.thresholds,
                                               cfg.target_val_accuracy)
        val_cache[mode, lv] = (vv, sv, fv)
        bar.update(1)
    bar.close()
    for lv, det in detectors.items():
        results['detector'][str(lv)] = {'threshold': det.threshold_, 'drift': det.drift,
                                        'arl_frames': det.arl}
    # ---------------------------------------------------------------- test presses
    test_rows = {0: test}
    for i in range(1, len(datasets)):
        test_rows[i] = np.ones(len(datasets[i]), dtype=bool)
    for i, ds in enumerate(datasets):
        for mode, lv in jobs:
            if lv not in cfg.m_values:
                continue
            clf = fitted[mode, lv]
            v = _view(ds, test_rows[i], mode, detectors.get(lv), lv)
            results['configs'].append(_evaluate(cfg, ds, v, clf, lv, mode, i, weights[mode, lv],
                                                thresholds[mode, lv]))
            if mode == 'detected':
                alarm_ok = v.alarm >= 0
                t_alarm = v.tso[np.flatnonzero(alarm_ok), v.alarm[alarm_ok]] * 1e3
                results['detector'][str(lv)][f'press_{cfg.press_ms[i]:g}ms'] = {
                    'alarmed': float(alarm_ok.mean()),
                    'alarm_before_onset': float(np.mean(t_alarm < 0)) if t_alarm.size else None,
                    'alarm_time_ms': _quantiles(t_alarm)}
    if 'known' in cfg.modes:
        lv = max(cfg.m_values)
        results['calibrators'] = _compare_calibrators(cfg, train_ds, test, fitted['known', lv],
                                                      val_cache['known', lv], lv)
        if all(('known', k) in fitted for k in cfg.prefix_levels):
            results['anytime'] = _anytime(cfg, train_ds, dev, test, fitted, weights, thresholds)
    results['evidence_weight'] = {f'{m}:{lv}': float(w) for (m, lv), w in weights.items()}
    results['operating_threshold'] = {f'{m}:{lv}': float(t) for (m, lv), t in thresholds.items()}
    results['results_sha256'] = hashlib.sha256(
        json.dumps(results, sort_keys=True).encode('utf-8')).hexdigest()
    return results


def _evaluate(cfg, ds, v: _Presses, clf, lv, mode, speed_index, w, thr) -> dict:
    y_idx = np.searchsorted(clf.classes_, v.y)
    dag, P = _score(clf, v, lv, 'final')
    seq = SequentialRule(weight=w)
    post = seq.posterior(P, v.valid)
    curve = []
    for t in cfg.thresholds:
        r = SequentialRule(threshold=t, weight=w).decide_batch(P, v.tso, v.valid)
        curve.append({'threshold': float(t), **_decision_summary(r, v, y_idx)})
    r_op = SequentialRule(threshold=thr, weight=w).decide_batch(P, v.tso, v.valid)
    consecutive = []
    for t, k in cfg.consecutive:
        rc = ConsecutiveRule(threshold=t, k=k).decide_batch(P, v.tso, v.valid)
        consecutive.append({'threshold': float(t), 'k': int(k), **_decision_summary(rc, v, y_idx)})
    hold = np.flatnonzero(ds.schedule.phases == HOLD)
    full = {}
    if hold.size:
        f0 = int(hold[0])
        ok = v.valid[:, f0]
        full = {'frame_accuracy': float(np.mean((dag[:, f0] == y_idx) & ok)),
                'accumulated_accuracy': float(np.mean((np.argmax(post[:, f0], 1) == y_idx) & ok)),
                'end_of_hold_accumulated_accuracy': float(np.mean(
                    (np.argmax(post[:, hold[-1]], 1) == y_idx) & v.valid[:, hold[-1]]))}
    vs, fs = np.nonzero(v.valid)
    pv, yv = P[vs, fs], y_idx[vs]
    rc = reliability_curve(pv, yv, n_bins=cfg.ece_bins)
    press_ms = cfg.press_ms[speed_index]
    curves = _time_curves(v, y_idx, dag, post, cfg.rate_hz)
    return {
        'press_ms': float(press_ms), 'mode': mode, 'm': int(lv), 'evidence_weight': float(w),
        'operating_threshold': float(thr),
        'operating': {**_decision_summary(r_op, v, y_idx),
                      'histogram': _histogram(r_op['time'][r_op['decided']] * 1e3),
                      'per_class': _per_class(r_op, y_idx, ds.class_names)},
        'full_depth_ms': float(press_ms),
        'threshold_curve': curve, 'consecutive': consecutive,
        'full_depth': full,
        'frames': {'n': int(vs.size),
                   'ece': expected_calibration_error(pv, yv, n_bins=cfg.ece_bins),
                   'nll': negative_log_likelihood(pv, yv),
                   'argmax_accuracy': float(np.mean(np.argmax(pv, 1) == yv)),
                   'dag_accuracy': float(np.mean(dag[vs, fs] == yv)),
                   'argmax_agrees_with_dag': float(np.mean(np.argmax(pv, 1) == dag[vs, fs])),
                   'reliability': {k: np.asarray(a).tolist() for k, a in rc.items()}},
        'decision_ece': _decision_summary(r_op, v, y_idx)['decision_ece'],
        'accuracy_vs_time': curves,
        'at_anchor': _at_time(curves, cfg.anchor_ms),
    }


def _at_time(curves: dict, t_ms: float) -> dict:
    """The accuracy curves at the grid time nearest ``t_ms``."""
    t = np.asarray(curves['time_ms'])
    if t.size == 0:
        return {}
    i = int(np.argmin(np.abs(t - t_ms)))
    return {'time_ms': float(t[i]), 'frame_accuracy': curves['frame_accuracy'][i],
            'accumulated_accuracy': curves['accumulated_accuracy'][i]}


def _compare_calibrators(cfg, ds, test, clf: DepthBinnedClassifier, val_part, lv) -> dict:
    """Coupling (with / without sharpness) against the softmax alternatives, bin by bin: each
    fitted on the validation frames' development-model scores, tested on the test presses'
    frames of that bin scored by the final model."""
    vv, sv, fv = val_part
    vt = _view(ds, test, 'known', None, lv)
    bins = clf.bin_of(np.where(vt.valid, vt.depth, clf._edges()[-1]).reshape(-1)).reshape(
        vt.valid.shape)
    yt = np.searchsorted(clf.classes_, vt.y)
    bv = clf.bin_of(vv.depth[sv, fv])
    makers = {'coupling': lambda: PairwiseCouplingCalibrator(classes=clf.classes_, sharpen=False),
              'coupling+sharpness': lambda: PairwiseCouplingCalibrator(classes=clf.classes_),
              'softmax(margin)': lambda: SoftmaxCalibrator(classes=clf.classes_),
              'softmax(votes)': lambda: SoftmaxCalibrator(classes=clf.classes_, aggregate='votes')}
    rows, pooled = [], {k: ([], []) for k in makers}
    for b in range(len(clf.models_)):
        if len(clf.bin_classes_[b]) != len(clf.classes_):
            continue
        vm = bv == b
        Sv = pair_scores(clf.dev_models_[b], vv.X[sv[vm], fv[vm], :lv].astype(np.float64))
        ts, tf = np.nonzero(vt.valid & (bins == b))
        if ts.size == 0:
            continue
        St = pair_scores(clf.models_[b], vt.X[ts, tf, :lv].astype(np.float64))
        dag = dag_decide(St, len(clf.classes_))
        row = {'bin_mm': [round(float(clf._edges()[b] * 1e3), 6),
                          round(float(clf._edges()[b + 1] * 1e3), 6)],
               'frames': int(ts.size), 'dag_accuracy': float(np.mean(dag == yt[ts]))}
        for name, make in makers.items():
            p = make().fit(Sv, vv.y[sv[vm]]).predict_proba(St)
            row[name] = {'ece': expected_calibration_error(p, yt[ts], n_bins=cfg.ece_bins),
                         'nll': negative_log_likelihood(p, yt[ts]),
                         'argmax_accuracy': float(np.mean(np.argmax(p, 1) == yt[ts])),
                         'agrees_with_dag': float(np.mean(np.argmax(p, 1) == dag))}
            if b == len(clf.models_) - 1:
                rel = reliability_curve(p, yt[ts], n_bins=cfg.ece_bins)
                row[name]['reliability'] = {k: np.asarray(a).tolist() for k, a in rel.items()}
            pooled[name][0].append(p)
            pooled[name][1].append(yt[ts])
        rows.append(row)
    pooled_out = {}
    for name, (ps, ys) in pooled.items():
        if not ps:
            continue
        p, yy = np.concatenate(ps), np.concatenate(ys)
        pooled_out[name] = {'ece': expected_calibration_error(p, yy, n_bins=cfg.ece_bins),
                            'nll': negative_log_likelihood(p, yy),
                            'reliability': {k: np.asarray(a).tolist() for k, a in
                                            reliability_curve(p, yy, n_bins=cfg.ece_bins).items()}}
    return {'m': int(lv), 'by_bin': rows, 'pooled': pooled_out}


def _anytime(cfg, ds, dev, test, fitted, weights, thresholds) -> dict:
    """Measurements streamed one at a time (known mode, training speed, largest m): the first
    k of a frame's m measurements scored by the prefix-k models, against waiting for the frame.

    Times here are arrival times: measurement i (1-based) of frame f arrives at
    ``t_f + i / (m * rate)``, so the whole frame is there at ``t_f + 1 / rate``.
    """
    m = max(cfg.m_values)
    levels = sorted(cfg.prefix_levels)
    v = _view(ds, test, 'known', None, m)
    y_idx = np.searchsorted(fitted['known', m].classes_, v.y)
    logs, dags = [], {}
    for k in levels:
        dag, P = _score(fitted['known', k], v, k, 'final')
        logs.append(np.log(np.maximum(P, 1e-12)))
        dags[k] = dag
    ev = anytime_log_evidence(np.stack(logs), v.valid)           # (S, F * L, M)
    S, F = v.valid.shape
    frac = np.asarray(levels, dtype=np.float64) / m
    t_step = (v.tso[:, :, None] + frac[None, None, :] / cfg.rate_hz).reshape(S, F * len(levels))
    valid_step = np.repeat(v.valid, len(levels), axis=1)
    w, thr = weights['known', m], thresholds['known', m]
    out = {'m': m, 'levels': levels, 'operating_threshold': thr, 'evidence_weight': w}
    r_any = SequentialRule(threshold=thr, weight=w).decide_evidence(ev, t_step, valid_step)
    frame_ev = accumulate_log_proba(np.exp(logs[-1]), v.valid)
    r_frame = SequentialRule(threshold=thr, weight=w).decide_evidence(
        frame_ev, v.tso + 1.0 / cfg.rate_hz, v.valid)
    for name, r in (('anytime', r_any), ('frame', r_frame)):
        ok = r['decided'] & (r['label'] == y_idx)
        out[name] = {'correct': float(ok.mean()), 'decided': float(r['decided'].mean()),
                     'time_ms': _quantiles(r['time'][r['decided']] * 1e3)}
    both = r_any['decided'] & r_frame['decided']
    out['saved_ms'] = _quantiles((r_frame['time'] - r_any['time'])[both] * 1e3)
    # one frame from its first k measurements: the prefix-k models against the full model with
    # the missing measurements set to their training mean (one model for every prefix)
    full = fitted['known', m]
    hold = np.flatnonzero(ds.schedule.phases == HOLD)
    single = []
    press_frames = np.flatnonzero(ds.schedule.phases == PRESS)
    half_depth = np.abs(ds.schedule.depths[press_frames] - 0.5 * cfg.depth_mm * 1e-3)
    mid = press_frames[np.argmin(half_depth)]
    for fr in (int(mid), int(hold[0])):
        ok = v.valid[:, fr]
        Xf = v.X[ok, fr, :m].astype(np.float64)
        d = v.depth[ok, fr]
        b = full.bin_of(d)[0]
        # the missing measurements of the m-model are filled with their mean over the
        # development presses at the same instant
        mean = ds.frames[dev][:, fr, :m].astype(np.float64).mean(axis=0)
        b_depth = float(ds.schedule.depths[fr] * 1e3)
        row = {'depth_mm': b_depth, 'presses': int(ok.sum())}
        for k in levels:
            pk = float(np.mean(fitted['known', k].predict(Xf[:, :k], d) == v.y[ok]))
            imp = np.concatenate([Xf[:, :k], np.broadcast_to(mean[k:], (len(Xf), m - k))], axis=1)
            pf = float(np.mean(full.models_[b].predict(imp) == v.y[ok]))
            row[str(k)] = {'prefix_model': pk, 'full_model_mean_filled': pf}
        single.append(row)
    out['single_frame'] = single
    return out


# ---------------------------------------------------------------------------- outputs
def _label(c: dict) -> str:
    return f"{c['mode']}, m={c['m']}"


def plot(results: dict, out: Path) -> list[Path]:
    """accuracy_vs_time.png, decision_times.png, tradeoff.png, reliability.png, anytime.png."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    speeds = sorted({c['press_ms'] for c in results['configs']}, reverse=True)
    fig, axes = plt.subplots(1, len(speeds), figsize=(6 * len(speeds), 4.2), squeeze=False)
    for ax, sp in zip(axes[0], speeds, strict=True):
        for c in (c for c in results['configs'] if c['press_ms'] == sp):
            cur = c['accuracy_vs_time']
            line, = ax.plot(cur['time_ms'], cur['accumulated_accuracy'],
                            label=_label(c) + ' accumulated')
            ax.plot(cur['time_ms'], cur['frame_accuracy'], ls=':', color=line.get_color(),
                    label=_label(c) + ' single frame')
            op = c['operating']
            if op['time_ms'].get('n'):
                ax.plot([op['time_ms']['median']], [op['correct']], 'o', color=line.get_color())
        ax.axvline(sp, color='k', lw=0.8, ls='--')
        ax.axvline(20.0, color='gray', lw=0.8, ls='-.')
        ax.set_title(f'10 mm over {sp:g} ms at {results["settings"]["rate_hz"]:g} Hz '
                     '(dashed: full depth, dash-dot: 20 ms)', fontsize=9)
        ax.set_xlabel('time since contact onset (ms)')
        ax.set_ylabel('accuracy (test presses)')
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7, loc='lower right')
    fig.tight_layout()
    paths.append(out / 'accuracy_vs_time.png')
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    cs = results['configs']
    fig, axes = plt.subplots(len(speeds), max(1, len(cs) // len(speeds)),
                             figsize=(3.2 * max(1, len(cs) // len(speeds)), 2.6 * len(speeds)),
                             squeeze=False)
    for i, sp in enumerate(speeds):
        for j, c in enumerate(c for c in cs if c['press_ms'] == sp):
            h = c['operating']['histogram']
            ax = axes[i][j]
            if h['count']:
                ax.stairs(h['count'], h['edges_ms'], fill=True, alpha=0.6)
            ax.axvline(sp, color='k', lw=0.8, ls='--')
            ax.set_title(f"{_label(c)}, {sp:g} ms press\nthreshold {c['operating_threshold']:g}: "
                         f"{100 * c['operating']['correct']:.1f} % correct", fontsize=8)
            ax.set_xlabel('decision time since onset (ms)', fontsize=8)
    fig.tight_layout()
    paths.append(out / 'decision_times.png')
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4.2))
    for c in cs:
        tm = [p['time_ms'].get('median', np.nan) for p in c['threshold_curve']]
        ax.plot(tm, [p['correct'] for p in c['threshold_curve']], marker='.',
                label=f"{_label(c)}, {c['press_ms']:g} ms")
    ax.set_xlabel('median decision time since contact onset (ms)')
    ax.set_ylabel('presses decided correctly')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title('sequential rule, thresholds ' + ', '.join(f'{t:g}' for t in
                                                            results['settings']['thresholds']),
                 fontsize=8)
    fig.tight_layout()
    paths.append(out / 'tradeoff.png')
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    cal = results.get('calibrators') or {}
    if cal.get('by_bin'):
        fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
        last = cal['by_bin'][-1]
        for ax, (title, src) in zip(axes, (
                (f"full-depth bin {last['bin_mm'][0]:g}-{last['bin_mm'][1]:g} mm", last),
                ('every depth bin pooled', cal['pooled'])), strict=True):
            ax.plot([0, 1], [0, 1], color='k', lw=0.8)
            for name, r in src.items():
                if not isinstance(r, dict) or 'reliability' not in r:
                    continue
                rel = r['reliability']
                conf = np.asarray(rel['confidence'], dtype=float)
                acc = np.asarray(rel['accuracy'], dtype=float)
                used = np.isfinite(conf) & np.isfinite(acc)     # empty bins: no point
                ax.plot(conf[used], acc[used], marker='o', ms=3,
                        label=f"{name} (ECE {r['ece']:.3f})")
            ax.set_title(f'{title}, m = {cal["m"]}', fontsize=9)
            ax.set_xlabel('confidence (top-class probability)')
            ax.set_ylabel('accuracy')
            ax.legend(fontsize=7)
            ax.grid(alpha=0.3)
        fig.tight_layout()
        paths.append(out / 'reliability.png')
        fig.savefig(paths[-1], dpi=120)
        plt.close(fig)

    any_ = results.get('anytime') or {}
    if any_.get('single_frame'):
        fig, ax = plt.subplots(figsize=(6, 4.2))
        for row in any_['single_frame']:
            ks = any_['levels']
            line, = ax.plot(ks, [row[str(k)]['prefix_model'] for k in ks], marker='o',
                            label=f"{row['depth_mm']:g} mm: prefix-k model")
            ax.plot(ks, [row[str(k)]['full_model_mean_filled'] for k in ks], marker='x', ls=':',
                    color=line.get_color(),
                    label=f"{row['depth_mm']:g} mm: m={any_['m']} model, mean-filled")
        ax.set_xscale('log', base=2)
        ax.set_xlabel('measurements of the frame received (k)')
        ax.set_ylabel('single-frame accuracy (test presses)')
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        paths.append(out / 'anytime.png')
        fig.savefig(paths[-1], dpi=120)
        plt.close(fig)
    return paths


def write_outputs(results: dict, out) -> dict:
    """``<out>/early.json`` and the figures; returns {name: path}."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / 'early.json'
    path.write_text(json.dumps(results, indent=1, sort_keys=True) + '\n', encoding='utf-8')
    return {'json': path, **{p.stem: p for p in plot(results, out)}}


def summary_lines(results: dict) -> list[str]:
    """One line per configuration at its operating threshold."""
    lines = []
    for c in results['configs']:
        op = c['operating']
        t, d = op['time_ms'], op['depth_mm']
        lines.append(
            f"{c['press_ms']:5g} ms press  {c['mode']:8s} m={c['m']:<3d}"
            f" thr {c['operating_threshold']:<7g}"
            f" correct {100 * op['correct']:5.1f} %  decided {100 * op['decided']:5.1f} %"
            f"  median t {t.get('median', float('nan')):5.1f} ms"
            f" (p90 {t.get('p90', float('nan')):5.1f})"
            f"  depth {d.get('median', float('nan')):4.1f} mm  full-depth frame acc "
            f"{100 * c['full_depth'].get('frame_accuracy', float('nan')):5.1f} %"
            f"  frame ECE {c['frames']['ece']:.3f}")
    return lines


DOCS_BEGIN = '<!-- early-decision results: generated by tactile_experiments.early.markdown -->'
DOCS_END = '<!-- end of early-decision results -->'


def _pct(v) -> str:
    return '–' if v is None else f'{100 * v:.1f} %'


def markdown(results: dict) -> str:
    """The results block of docs/classification.md (between DOCS_BEGIN and DOCS_END)."""
    run = results.get('run', {})
    lines = [DOCS_BEGIN, '',
             f"Run: commit {run.get('commit', '?')}, {run.get('date', '?')}, load "
             f"{run.get('loadavg_start', '?')} → {run.get('loadavg_end', '?')}, meshes "
             f"{'YCB' if 'ycb' in str(run.get('mesh_dir', '')) else run.get('mesh_dir', '?')}; "
             f"{results['split']['test_presses']} test presses per configuration; "
             f"results_sha256 `{results['results_sha256'][:16]}…`.", '',
             '| press | depth from | m | threshold | decided correctly | decided | decision time '
             '(median, p10–p90) | depth at decision (median) | single frame at full depth | '
             'frame ECE | decision ECE | accumulated at 20 ms |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for c in results['configs']:
        op, t, d = c['operating'], c['operating']['time_ms'], c['operating']['depth_mm']
        anchor = c.get('at_anchor', {})
        source = 'arm, top known' if c['mode'] == 'known' else 'skin alarm'
        nan = float('nan')
        lines.append(
            f"| 10 mm / {c['press_ms']:g} ms | {source}"
            f" | {c['m']} | {c['operating_threshold']:g} | **{_pct(op['correct'])}** | "
            f"{_pct(op['decided'])} | **{t.get('median', nan):.1f} ms** "
            f"({t.get('p10', nan):.0f}–{t.get('p90', nan):.0f}) | "
            f"{d.get('median', nan):.1f} mm | {_pct(c['full_depth'].get('frame_accuracy'))}"
            f" | {c['frames']['ece']:.3f} | "
            f"{'–' if c['decision_ece'] is None else format(c['decision_ece'], '.3f')} | "
            f"{_pct(anchor.get('accumulated_accuracy'))} |")
    cal = results.get('calibrators') or {}
    if cal.get('by_bin'):
        names = [k for k in cal['by_bin'][-1] if isinstance(cal['by_bin'][-1][k], dict)]
        lines += ['', f"Per-frame calibration, m = {cal['m']}, arm travel known, test frames "
                  '(ECE / negative log-likelihood / argmax agrees with the DAG decision):', '',
                  '| depth bin (mm) | DAG accuracy | ' + ' | '.join(names) + ' |',
                  '|---|---|' + '---|' * len(names)]
        rows = [r for r in cal['by_bin'] if r['bin_mm'][0] in (1.0, 3.0, 5.0, 8.0)
                or r is cal['by_bin'][-1]]
        for r in rows:
            cells = [f"{r[n]['ece']:.3f} / {r[n]['nll']:.2f} / {_pct(r[n]['agrees_with_dag'])}"
                     for n in names]
            lines.append(f"| {r['bin_mm'][0]:g}–{r['bin_mm'][1]:g} | {_pct(r['dag_accuracy'])} | "
                         + ' | '.join(cells) + ' |')
        pooled = cal['pooled']
        lines.append('| every bin pooled | | ' + ' | '.join(
            f"{pooled[n]['ece']:.3f} / {pooled[n]['nll']:.2f} / –" for n in names) + ' |')
    any_ = results.get('anytime') or {}
    if any_:
        full = next(r for r in any_['single_frame'] if r['depth_mm'] == max(
            x['depth_mm'] for x in any_['single_frame']))
        ks = any_['levels']
        lines += ['', f"Anytime (m = {any_['m']}, arm travel known, training speed, threshold "
                  f"{any_['operating_threshold']:g}; arrival times): deciding on a frame's first "
                  f"k measurements gives {_pct(any_['anytime']['correct'])} correct at a median "
                  f"{any_['anytime']['time_ms']['median']:.2f} ms against "
                  f"{_pct(any_['frame']['correct'])} at "
                  f"{any_['frame']['time_ms']['median']:.2f} ms "
                  f"waiting for whole frames (median saving "
                  f"{any_['saved_ms']['median']:.2f} ms, p90 {any_['saved_ms']['p90']:.2f} ms). "
                  'One frame at full depth from its first k measurements, prefix-k model / '
                  f"m = {any_['m']} model with the missing measurements mean-filled: "
                  + ', '.join(f"k = {k}: {_pct(full[str(k)]['prefix_model'])} / "
                              f"{_pct(full[str(k)]['full_model_mean_filled'])}" for k in ks) + '.']
    det = results.get('detector') or {}
    if det:
        parts = []
        for lv, d in sorted(det.items(), key=lambda kv: int(kv[0])):
            for key, v in sorted(d.items()):
                if key.startswith('press_'):
                    n = v['alarm_time_ms']['n']
                    early = round(v['alarm_before_onset'] * n)
                    parts.append(f"m = {lv}, {key[6:]}: median alarm "
                                 f"{v['alarm_time_ms']['median']:.1f} ms after onset "
                                 f"({early} of {n} presses before it)")
        lines += ['', 'Contact detector (CUSUM, false alarms at rest one per '
                  f"{next(iter(det.values()))['arl_frames']:g} frames): " + '; '.join(parts) + '.']
    lines += ['', DOCS_END]
    return '\n'.join(lines)
