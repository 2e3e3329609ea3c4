"""Classification through the skin's measurement chain: accuracy vs ADC bits and vs measurement
noise, on the paper's protocol.

Protocol (as :mod:`tactile_experiments.reproduce`): ``n_splits`` splits by perturbation
(``splits.perturbation_splits`` with ``split_seed``), 60 % of the perturbations for training
(development 40 % + validation 20 %), C chosen on the validation split (relative grid
``C = 2^k / mean ||x||^2``, ascending, early stop after ``patience`` worse scores), the linear
DAGSVM refitted on development + validation and tested on the rest. The measurement matrix of
split s is drawn with seed ``phi_seed + s``, the chain (gains, noise) with seed
``chain_seed + s``, so a mean over splits also averages over Phi draws and noise draws. The
ideal chain reproduces ``reproduce``'s ``sbhe:m`` cells at 60 % training exactly (same Phi, same
Gram, same C search).

The chain measures the dataset's raw 64 x 64 images (the paper's taxel readings: the simulated
presses plus N(0, 0.001 N) per taxel, clipped to [0, 0.02] N), so the paper's taxel noise is
always in; ``sigma_x`` adds more. Full scale policies:

``'worst'``
    :func:`tactile_cs.core.chain.worst_case_full_scale` of the split's Phi over the taxel range:
    no press can saturate (0.64 N for an SBHE draw that keeps a DC row, else 0.32 N).
``'fit'``
    The largest ``|analog sum|`` over the training (development + validation) observations of
    the split: the range a lab would calibrate on its training presses; test measurements beyond
    it saturate (counted).
a number
    A fixed full scale, N of the analog sum.

Every task (one chain setting, one m, one split) is seeded from its parameters and runs on the
sweep engine (:mod:`tactile_experiments.sweep`): serial, LocalCluster or a cluster, same bytes.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from tactile_experiments.reproduce import TRAIN_SETTINGS
from tactile_experiments.sweep import canonical_json

#: "reaches the ideal": mean paired accuracy difference to the ideal chain >= -0.5 points
REACH_TOLERANCE = 0.005
#: the paper's printed accuracies for compressed SBHE features at 60 % training (Sec. results)
PAPER_ACCURACY_60 = {16: 0.932}
_TASK_FIELDS = ('kind', 'm', 'split', 'bits', 'full_scale', 'sigma_x', 'sigma_y', 'gain_sigma',
                'train_pct', 'split_seed', 'phi_seed', 'chain_seed', 'block_size', 'C_step_log2',
                'patience')


@dataclass(frozen=True)
class StudyData:
    """What every task reads (sent once to each worker).

    Attributes:
        images: (K, 4096) float32 raw 64 x 64 images, row-major, N.
        labels: (K,) int64 class indices.
        perturbation: (K,) int64 perturbation index of each observation.
        class_names: the classes.
        taxel_range: (lo, hi) N, the range taxel readings are clipped to.
        noise_sigma: the dataset's taxel noise, N (for the reference lines of the figures).
    """
    images: np.ndarray
    labels: np.ndarray
    perturbation: np.ndarray
    class_names: tuple
    taxel_range: tuple = (0.0, 0.02)
    noise_sigma: float = 0.001


def study_data(dataset) -> StudyData:
    """The raw 64 x 64 images, labels and perturbations of a TactileDataset-like object."""
    if 64 not in dataset.raw:
        raise ValueError('the chain study needs the 64x64 raw images; the dataset has '
                         f'resolutions {sorted(dataset.raw)}')
    raw = np.asarray(dataset.raw[64])
    pert = np.asarray(dataset.perturbation, dtype=np.int64)
    perts = np.unique(pert)
    if perts.size < 3 or np.any(perts < 0):
        raise ValueError('the chain study splits by perturbation: it needs at least 3 distinct '
                         f'non-negative perturbation indices (got {perts.size})')
    meta = getattr(dataset, 'meta', {}) or {}
    lo, hi = meta.get('force_range', (0.0, 0.02))
    return StudyData(images=np.ascontiguousarray(raw.reshape(raw.shape[0], -1)),
                     labels=np.asarray(dataset.labels, dtype=np.int64), perturbation=pert,
                     class_names=tuple(dataset.class_names), taxel_range=(float(lo), float(hi)),
                     noise_sigma=float(meta.get('noise_sigma', 0.001)))


def make_task(*, kind='sbhe', m, split, bits=None, full_scale=None, sigma_x=0.0, sigma_y=0.0,
              gain_sigma=0.0, train_pct=60, split_seed=0, phi_seed=0, chain_seed=0,
              block_size=32, C_step_log2=2, patience=2) -> dict:
    """One task's parameters (everything its result depends on), validated.

    ``full_scale`` is None (infinite), ``'worst'``, ``'fit'`` or a number (N of the analog sum).
    """
    if train_pct not in TRAIN_SETTINGS:
        raise ValueError(f'training size {train_pct}% is not one of {sorted(TRAIN_SETTINGS)}')
    if isinstance(full_scale, str) and full_scale not in ('worst', 'fit'):
        raise ValueError(f"full_scale must be None, 'worst', 'fit' or a number, got {full_scale!r}")
    if bits is not None and full_scale is None:
        raise ValueError('bits needs a full_scale policy or value')
    task = dict(kind=kind, m=int(m), split=int(split), bits=None if bits is None else int(bits),
                full_scale=full_scale if full_scale is None or isinstance(full_scale, str)
                else float(full_scale), sigma_x=float(sigma_x), sigma_y=float(sigma_y),
                gain_sigma=float(gain_sigma), train_pct=int(train_pct), split_seed=int(split_seed),
                phi_seed=int(phi_seed), chain_seed=int(chain_seed), block_size=int(block_size),
                C_step_log2=int(C_step_log2), patience=int(patience))
    _chain_of(task, full_scale=1.0)   # validates the chain fields (ranges, types)
    return task


def _chain_of(task: dict, full_scale):
    from tactile_cs.core.chain import ChainSpec
    return ChainSpec(bits=task['bits'], full_scale=full_scale, sigma_x=task['sigma_x'],
                     sigma_y=task['sigma_y'], gain_sigma=task['gain_sigma'],
                     seed=task['chain_seed'] + task['split'])


def _split_masks(data: StudyData, task: dict):
    from tactile_classify.core.splits import observation_masks, perturbation_splits
    perts = np.unique(data.perturbation)
    dev_f, val_f = TRAIN_SETTINGS[task['train_pct']]
    # split s depends only on (split_seed, s), not on how many splits are drawn
    split = perturbation_splits(len(perts), dev_f, val_f, task['split'] + 1,
                                task['split_seed'])[task['split']]
    return observation_masks(data.perturbation, split, perts)


def chain_features(data: StudyData, task: dict, operator, train_mask) -> tuple:
    """Features of every observation through the task's chain.

    Returns:
        (X (K, m) float64 in software y units, clipped (K, m) bool, resolved full scale N or
        None, the ChainSpec used)
    """
    from tactile_cs.core.chain import MeasurementChain, worst_case_full_scale

    fs = task['full_scale']
    if fs == 'worst':
        fs = worst_case_full_scale(operator, data.taxel_range)
    elif fs == 'fit':
        analog = MeasurementChain(_chain_of(dict(task, bits=None), None), operator)
        y = analog.measure(data.images[train_mask]).y
        # the training set's largest analog sum, in N (hardware units)
        fs = float(np.abs(y).max()) * analog.weight_scale
        if fs <= 0:
            raise ValueError('full_scale fit: the training measurements are all zero')
    chain = _chain_of(task, fs)
    out = MeasurementChain(chain, operator).measure(data.images)
    return np.asarray(out.y, dtype=np.float64), out.clipped, fs, chain


def evaluate_task(task: dict, data: StudyData) -> dict:
    """Train and test one DAGSVM on one split through one chain (the sweep's task function).

    Returns:
        JSON-ready record: the task's parameters plus accuracy, best_C, best_C_rel_log2,
        val_best, n_dev / n_val / n_test, full_scale_N (resolved), lsb_N, clipped_train /
        clipped_test (fractions of measurements that saturated), taxels_used, phi and chain
        fingerprints.
    """
    from tactile_classify.core.dagsvm import default_C_grid, fit_with_validation
    from tactile_cs.core.chain import MeasurementChain
    from tactile_cs.core.sbhe import make_operator

    op = make_operator(task['kind'], data.images.shape[1], task['m'], task['block_size'],
                       task['phi_seed'] + task['split'])
    dev, val, test = _split_masks(data, task)
    X, clipped, fs, chain = chain_features(data, task, op, dev | val)
    y = data.labels
    # the Gram matrix as reproduce computes it (exact_gram: the same bits on any BLAS): over the
    # training rows in observation order, then sliced to [dev; val]
    from tactile_common.core.exact import exact_gram
    rows = np.flatnonzero(dev | val)
    K = exact_gram(X[rows])
    pos = np.full(len(y), -1, dtype=np.int64)
    pos[rows] = np.arange(len(rows))
    idx = np.concatenate([np.flatnonzero(dev), np.flatnonzero(val)])
    gram = K[np.ix_(pos[idx], pos[idx])]
    info = {}
    model, best_C, val_scores = fit_with_validation(
        X[dev], y[dev], X[val], y[val], default_C_grid(task['C_step_log2']),
        patience=task['patience'], gram=gram, info=info)
    pred = model.predict(X[test], exact=True)
    lsb = None if chain.bits is None else MeasurementChain(chain, op).lsb
    return {**task,
            'accuracy': float(np.mean(pred == y[test])),
            'best_C': float(best_C), 'best_C_rel_log2': float(np.log2(best_C / info['C_unit'])),
            'val_best': float(np.nanmax(val_scores)),
            'n_dev': int(dev.sum()), 'n_val': int(val.sum()), 'n_test': int(test.sum()),
            'full_scale_N': fs, 'lsb_N': lsb,
            'clipped_train': float(clipped[dev | val].mean()),
            'clipped_test': float(clipped[test].mean()),
            'taxels_used': int(op.taxels_used().size),
            'phi': op.spec.fingerprint, 'chain': chain.fingerprint}


# -- the study: which tasks, and what they say -------------------------------------------------

@dataclass(frozen=True)
class StudyConfig:
    """The chain study's sweep. Defaults: the committed run."""
    m_values: tuple = (16, 64, 256)
    bits: tuple = tuple(range(1, 17))
    full_scales: tuple = ('worst', 'fit')
    fit_bits: tuple | None = (2, 4, 6, 8, 12)   # bits of the 'fit' policy (None: ``bits``)
    sigma_y: tuple = (1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1, 3e-1)
    kind: str = 'sbhe'
    n_splits: int = 10
    train_pct: int = 60
    split_seed: int = 0
    phi_seed: int = 0
    chain_seed: int = 0
    block_size: int = 32
    C_step_log2: int = 2
    patience: int = 2
    extra: dict = field(default_factory=dict)   # fixed chain fields for every task (sigma_x...)

    def __post_init__(self):
        for name in ('m_values', 'bits', 'full_scales', 'sigma_y'):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        if self.fit_bits is not None:
            object.__setattr__(self, 'fit_bits', tuple(self.fit_bits))
        if self.n_splits < 1:
            raise ValueError(f'n_splits must be >= 1, got {self.n_splits}')
        unknown = set(self.extra) - {'sigma_x', 'gain_sigma'}
        if unknown:
            raise ValueError(f'extra chain fields must be among sigma_x, gain_sigma; got '
                             f'{sorted(unknown)}')


def quick_study_config(**overrides) -> StudyConfig:
    """A few tasks on a coarse C grid (seconds on a small dataset; for tests)."""
    base = dict(m_values=(16,), bits=(2, 8), full_scales=('worst',), fit_bits=None,
                sigma_y=(0.03,), n_splits=2,
                C_step_log2=5, patience=1)
    base.update(overrides)
    return StudyConfig(**base)


def _common(cfg: StudyConfig) -> dict:
    return dict(kind=cfg.kind, train_pct=cfg.train_pct, split_seed=cfg.split_seed,
                phi_seed=cfg.phi_seed, chain_seed=cfg.chain_seed, block_size=cfg.block_size,
                C_step_log2=cfg.C_step_log2, patience=cfg.patience, **cfg.extra)


def study_tasks(cfg: StudyConfig) -> list[dict]:
    """Every task of the study, in canonical order: per m, the ideal chain, then bits per full
    scale policy (no added noise), then sigma_y (no ADC), each over the splits."""
    common = _common(cfg)
    tasks = []
    for m in cfg.m_values:
        settings = [dict()]
        settings += [dict(bits=b, full_scale=fs) for fs in cfg.full_scales
                     for b in (cfg.fit_bits if fs == 'fit' and cfg.fit_bits else cfg.bits)]
        settings += [dict(sigma_y=s) for s in cfg.sigma_y if s > 0]
        for st in settings:
            for split in range(cfg.n_splits):
                tasks.append(make_task(m=m, split=split, **common, **st))
    return tasks


def _summary(values) -> dict:
    a = np.asarray(values, dtype=float)
    return {'mean': float(a.mean()), 'std': float(a.std(ddof=1)) if a.size > 1 else 0.0,
            'min': float(a.min()), 'max': float(a.max()), 'n': int(a.size)}


def cells(records: list[dict]) -> list[dict]:
    """Records grouped over splits: one cell per setting, in first-seen (task) order."""
    groups: dict = {}
    for r in records:
        key = canonical_json({k: r[k] for k in _TASK_FIELDS if k != 'split'})
        groups.setdefault(key, []).append(r)
    out = []
    for rs in groups.values():
        c = {k: rs[0][k] for k in _TASK_FIELDS if k != 'split'}
        c['accuracy'] = _summary([r['accuracy'] for r in rs])
        c['accuracy_per_split'] = [r['accuracy'] for r in rs]
        c['splits'] = [r['split'] for r in rs]
        c['clipped_test'] = float(np.mean([r['clipped_test'] for r in rs]))
        c['clipped_train'] = float(np.mean([r['clipped_train'] for r in rs]))
        fs = [r['full_scale_N'] for r in rs if r['full_scale_N'] is not None]
        c['full_scale_N'] = _summary(fs) if fs else None
        out.append(c)
    return out


def _is_ideal(c) -> bool:
    return c['bits'] is None and c['full_scale'] is None and c['sigma_y'] == 0.0


def _paired(c, ideal) -> float:
    """Mean over shared splits of (accuracy - ideal accuracy)."""
    a = dict(zip(c['splits'], c['accuracy_per_split'], strict=True))
    b = dict(zip(ideal['splits'], ideal['accuracy_per_split'], strict=True))
    common = sorted(set(a) & set(b))
    return float(np.mean([a[s] - b[s] for s in common]))


def findings(cell_list: list[dict], tolerance: float = REACH_TOLERANCE) -> list[dict]:
    """Per m: the ideal accuracy, the fewest bits from which on (every larger bits too) each
    full scale policy stays within ``tolerance`` of it, and the largest sigma_y up to which
    (every smaller one too) the accuracy does."""
    out = []
    for m in sorted({c['m'] for c in cell_list}):
        mine = [c for c in cell_list if c['m'] == m]
        ideal = next((c for c in mine if _is_ideal(c)), None)
        if ideal is None:
            continue
        row = {'m': m, 'ideal': ideal['accuracy'], 'paper': PAPER_ACCURACY_60.get(m),
               'tolerance': tolerance, 'bits_reached': {}, 'sigma_y_reached': None}
        for fs in sorted({c['full_scale'] for c in mine if c['bits'] is not None}, key=str):
            curve = sorted((c for c in mine if c['bits'] is not None and c['full_scale'] == fs),
                           key=lambda c: c['bits'])
            reached = None
            for c in reversed(curve):
                if _paired(c, ideal) >= -tolerance:
                    reached = c['bits']
                else:
                    break
            row['bits_reached'][str(fs)] = {
                'bits': reached,
                'deficit_points': {str(c['bits']): 100 * _paired(c, ideal) for c in curve}}
        noisy = sorted((c for c in mine if c['bits'] is None and c['sigma_y'] > 0),
                       key=lambda c: c['sigma_y'])
        ok = None
        for c in noisy:
            if _paired(c, ideal) >= -tolerance:
                ok = c['sigma_y']
            else:
                break
        row['sigma_y_reached'] = ok
        out.append(row)
    return out


def run_study(data: StudyData, cfg: StudyConfig | None = None, *, workers: int = 0,
              scheduler: str | None = None, progress: bool = True) -> tuple[dict, object]:
    """Run the study on the sweep engine.

    Returns:
        (results: JSON-ready dict with no timing, byte-identical for any executor; the SweepRun
        with its timing)
    """
    from tactile_experiments.sweep import run_sweep

    cfg = cfg or StudyConfig()
    tasks = study_tasks(cfg)
    run = run_sweep(evaluate_task, tasks, data, workers=workers, scheduler=scheduler,
                    progress=progress, desc='chain study')
    return assemble(cfg, data, run.results), run


def assemble(cfg: StudyConfig, data: StudyData | dict, records: list[dict]) -> dict:
    """The study's results dict from its records (``data``: a StudyData, or the 'dataset' entry
    of an earlier results dict)."""
    if isinstance(data, StudyData):
        info = {'n_observations': int(len(data.labels)),
                'n_perturbations': int(np.unique(data.perturbation).size),
                'class_names': list(data.class_names), 'taxel_range_N': list(data.taxel_range),
                'taxel_noise_sigma_N': data.noise_sigma}
    else:
        info = dict(data)
    cl = cells(records)
    return {
        'format': 'tactile_experiments.chain_study', 'version': 1,
        'settings': asdict(cfg),
        'protocol': 'splits by perturbation; dev + val = the training size; C on val; linear '
                    'DAGSVM refitted on dev + val; phi seed = phi_seed + split; chain seed = '
                    'chain_seed + split',
        'dataset': info,
        'folded_taxel_noise_N': info['taxel_noise_sigma_N'] * math.sqrt(cfg.block_size),
        'cells': cl,
        'findings': findings(cl),
        'records': list(records),
    }


# -- outputs ---------------------------------------------------------------------------------

def plot_study(results: dict, out) -> list:
    """Write chain_bits.png and chain_sigma_y.png into ``out``; return their paths."""
    from pathlib import Path

    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    out = Path(out)
    cl = results['cells']
    ms = sorted({c['m'] for c in cl})
    colours = dict(zip(ms, plt.rcParams['axes.prop_cycle'].by_key()['color'], strict=False))
    n_classes = len(results['dataset']['class_names'])
    n_splits = results['settings']['n_splits']
    paths = []

    fig, ax = plt.subplots(figsize=(7.0, 4.4))
    styles = {'worst': ('-', 'o', 'full scale = worst case (no press saturates)'),
              'fit': ('--', 's', 'full scale = max of the training sums')}
    for m in ms:
        ideal = next((c for c in cl if c['m'] == m and _is_ideal(c)), None)
        if ideal is not None:
            ax.axhline(100 * ideal['accuracy']['mean'], color=colours[m], linestyle=':', lw=1)
        for fs in sorted({c['full_scale'] for c in cl if c['bits'] is not None}, key=str):
            curve = sorted((c for c in cl if c['m'] == m and c['bits'] is not None
                            and c['full_scale'] == fs), key=lambda c: c['bits'])
            if not curve:
                continue
            ls, mk, what = styles.get(fs, ('-.', '^', f'full scale {fs} N'))
            ax.errorbar([c['bits'] for c in curve], [100 * c['accuracy']['mean'] for c in curve],
                        yerr=[100 * c['accuracy']['std'] for c in curve], color=colours[m],
                        linestyle=ls, marker=mk, ms=4, capsize=2, label=f'm = {m}, {what}')
    ax.axhline(100 / n_classes, color='k', linestyle=':', lw=1, label=f'chance (1/{n_classes})')
    ax.set_xlabel('ADC bits per measurement')
    ax.set_ylabel('test accuracy (%)')
    ax.set_ylim(0, 102)
    bits = sorted({c['bits'] for c in cl if c['bits'] is not None})
    if bits:
        ax.set_xticks(bits)
    ax.set_title(f'Accuracy vs ADC bits (SBHE, mean ± std over {n_splits} splits;\n'
                 'dotted: the ideal float chain y = Phi x of the same splits)', fontsize=10)
    ax.legend(fontsize=7, loc='lower right')
    fig.tight_layout()
    paths.append(out / 'chain_bits.png')
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7.0, 4.4))
    for m in ms:
        ideal = next((c for c in cl if c['m'] == m and _is_ideal(c)), None)
        curve = sorted((c for c in cl if c['m'] == m and c['bits'] is None and c['sigma_y'] > 0),
                       key=lambda c: c['sigma_y'])
        if ideal is not None:
            ax.axhline(100 * ideal['accuracy']['mean'], color=colours[m], linestyle=':', lw=1)
        if curve:
            ax.errorbar([c['sigma_y'] for c in curve], [100 * c['accuracy']['mean'] for c in curve],
                        yerr=[100 * c['accuracy']['std'] for c in curve], color=colours[m],
                        marker='o', ms=4, capsize=2, label=f'm = {m}')
    folded = results['folded_taxel_noise_N']
    ax.axvline(folded, color='grey', linestyle='--', lw=1,
               label=f'taxel noise folded into one sum ({folded:.4f} N)')
    ax.axhline(100 / n_classes, color='k', linestyle=':', lw=1, label=f'chance (1/{n_classes})')
    ax.set_xscale('log')
    ax.set_xlabel('measurement noise sigma_y after the sum (N of the analog sum)')
    ax.set_ylabel('test accuracy (%)')
    ax.set_ylim(0, 102)
    ax.set_title(f'Accuracy vs measurement noise (SBHE, no ADC, mean ± std over {n_splits} '
                 'splits;\ndotted: the ideal float chain)', fontsize=10)
    ax.legend(fontsize=7, loc='lower left')
    fig.tight_layout()
    paths.append(out / 'chain_sigma_y.png')
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    return paths


def study_markdown(results: dict, run_meta: dict | None = None) -> str:
    """The study's tables and findings as Markdown."""
    cl = results['cells']
    s = results['settings']
    lines = ['# Classification through the measurement chain', '',
             f"{s['kind'].upper()} m = {', '.join(map(str, s['m_values']))}; {s['n_splits']} "
             f"splits by perturbation, {s['train_pct']} % training (the paper's protocol), "
             f"linear DAGSVM; accuracy = test accuracy in %, mean ± std over splits. Dataset: "
             f"{results['dataset']['n_observations']} observations, "
             f"{len(results['dataset']['class_names'])} classes. The chain measures the raw "
             f"images (the paper's taxel noise, "
             f"{results['dataset']['taxel_noise_sigma_N']:g} N per taxel, is in them: folded "
             f"into one 32-taxel sum it is {results['folded_taxel_noise_N']:.4f} N).", '']
    if run_meta:
        lines += [f"Run: `{run_meta.get('command', '?')}`, commit {run_meta.get('commit', '?')}, "
                  f"{run_meta.get('date', '?')}, {run_meta.get('executor', '?')}, "
                  f"{run_meta.get('tasks', '?')} tasks in {run_meta.get('wall_s', 0):.0f} s, "
                  f"load average {run_meta.get('loadavg', '?')}.", '']
    lines += ['## Where the ideal float accuracy is reached', '',
              f'"Reached": the mean paired difference to the ideal chain (same splits, same Phi) '
              f'is at least -{100 * REACH_TOLERANCE:g} points, at that setting and every finer '
              'one.', '',
              '| m | ideal float (%) | paper (%) | bits, worst-case full scale | bits, fitted '
              'full scale | largest sigma_y (N), no ADC |', '|---|---|---|---|---|---|']
    def fmt_bits(reached, key):
        v = reached.get(key)
        return '–' if v is None else ('not reached' if v['bits'] is None else str(v['bits']))

    for f in results['findings']:
        b = f['bits_reached']
        paper = '–' if f['paper'] is None else f"{100 * f['paper']:.1f}"
        sy = 'not reached' if f['sigma_y_reached'] is None else f"{f['sigma_y_reached']:g}"
        lines.append(f"| {f['m']} | {100 * f['ideal']['mean']:.1f} ± {100 * f['ideal']['std']:.1f}"
                     f" | {paper} | {fmt_bits(b, 'worst')} | {fmt_bits(b, 'fit')} | {sy} |")
    lines += ['', '## Accuracy vs ADC bits', '']
    policies = sorted({c['full_scale'] for c in cl if c['bits'] is not None}, key=str)
    ms = sorted({c['m'] for c in cl})
    head = ['bits'] + [f'm={m} {fs}' for m in ms for fs in policies]
    lines += ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for b in sorted({c['bits'] for c in cl if c['bits'] is not None}):
        row = [str(b)]
        for m in ms:
            for fs in policies:
                c = next((c for c in cl if c['m'] == m and c['bits'] == b
                          and c['full_scale'] == fs), None)
                row.append('–' if c is None else
                           f"{100 * c['accuracy']['mean']:.1f} ± {100 * c['accuracy']['std']:.1f}"
                           + (f" ({100 * c['clipped_test']:.2g} % saturated)"
                              if c['clipped_test'] else ''))
        lines.append('| ' + ' | '.join(row) + ' |')
    ideal_row = ['float (ideal)']
    for m in ms:
        c = next((c for c in cl if c['m'] == m and _is_ideal(c)), None)
        for _ in policies:
            ideal_row.append('–' if c is None else f"{100 * c['accuracy']['mean']:.1f} ± "
                                                   f"{100 * c['accuracy']['std']:.1f}")
    lines.append('| ' + ' | '.join(ideal_row) + ' |')
    fits = {m: [c['full_scale_N'] for c in cl if c['m'] == m and c['full_scale'] == 'fit'
                and c['full_scale_N']] for m in ms}
    if any(fits.values()):
        lines += ['', 'Fitted full scales (N, mean over splits): ' + ', '.join(
            f"m = {m}: {np.mean([f['mean'] for f in v]):.3f}" for m, v in fits.items() if v)
            + '; worst case: 0.64 N with a DC row kept, 0.32 N without.']
    lines += ['', '## Accuracy vs measurement noise sigma_y (no ADC)', '',
              '| sigma_y (N) | ' + ' | '.join(f'm={m}' for m in ms) + ' |',
              '|---|' + '---|' * len(ms)]
    for sy in sorted({c['sigma_y'] for c in cl if c['bits'] is None}):
        row = ['0 (ideal)' if sy == 0 else f'{sy:g}']
        for m in ms:
            c = next((c for c in cl if c['m'] == m and c['bits'] is None
                      and c['full_scale'] is None and c['sigma_y'] == sy), None)
            row.append('–' if c is None else
                       f"{100 * c['accuracy']['mean']:.1f} ± {100 * c['accuracy']['std']:.1f}")
        lines.append('| ' + ' | '.join(row) + ' |')
    return '\n'.join(lines) + '\n'
