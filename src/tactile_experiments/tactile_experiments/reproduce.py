"""Re-run the paper's experiments (Figs. signal size, training size, confusion) plus comparisons.

Every number comes from the same ``n_splits`` perturbation splits (``splits.perturbation_splits``
with ``seed``). Compressed features of split s use measurement seed ``phi_seed + s``, so averages
over splits are also averages over Phi draws. Each cell (features, training size, method) is
model-selected on its split's validation set and tested on its test set.

Feature keys: ``'raw:N'`` (N x N array), ``'<kind>:m'`` for kind in tactile_cs KINDS
(compressed 64 x 64 raw image), ``'block:N'`` (64 x 64 block-averaged to N x N). Signal size 4096
of the compressed curve is the raw 64 x 64 signal (no compression), as in the paper.

The feature jobs (every cell of one feature key) run through the sweep engine
(:func:`tactile_experiments.sweep.run_sweep`): serially, on ``Config.workers`` threads of this
process, on a LocalCluster of that many processes (``Config.processes``) or on the cluster at
``Config.scheduler``, with the same numbers; the timing and the executor are measured beside them
(:func:`computed_results` leaves them out).
"""

from __future__ import annotations

import math
import platform
import time
from dataclasses import asdict, dataclass

import numpy as np

from tactile_classify.core.dagsvm import default_C_grid, fit_with_validation
from tactile_classify.core.features import FeatureSpec, make_features
from tactile_classify.core.splits import observation_masks, perturbation_splits
from tactile_common.core.exact import exact_gram
from tactile_experiments import baselines

# ovr / rbf run on standardised features, absolute C (the LIBSVM guide's range)
BASELINE_C_LOG2_RANGE = (-5, 15)
# training size (% of perturbations) -> (dev fraction, val fraction), the paper's settings
TRAIN_SETTINGS = {60: (0.40, 0.20), 30: (0.20, 0.10), 15: (0.10, 0.05), 9: (0.06, 0.03),
                  3: (0.02, 0.01), 1: (0.0067, 0.0033)}


@dataclass
class Config:
    """What to run. Defaults are the full reproduction; :func:`quick_config` is the test subset."""
    n_splits: int = 10
    seed: int = 0
    phi_seed: int = 0
    block_size: int = 32
    C_step_log2: int = 2             # C = 2^k / mean ||x||^2, k = -15, -13, ..., 15
    C_log2_range: tuple = (-15, 15)  # (dagsvm.C_LOG2_RANGE)
    patience: int | None = 2         # stop the ascending C search after 2 worse validation scores
    max_iter: int = -1               # libsvm iterations per pair (-1: no cap)
    standardize: bool = False        # the paper's protocol; the 'std' method is the ablation
    signal_sizes: tuple = (4096, 1024, 256, 64, 16, 4, 1)
    signal_train: tuple = (60, 3)
    training_sizes: tuple = (60, 30, 15, 9, 3, 1)
    training_features: tuple = ('raw:64', 'sbhe:1024', 'sbhe:16', 'raw:32', 'raw:4')
    confusion: tuple = ('sbhe:64', 3)
    # comparisons: (feature keys, training sizes, methods)
    extra_features: tuple = ('sbhe_stratified:64', 'sbhe_stratified:16', 'gaussian:64',
                             'gaussian:16', 'bernoulli:64', 'bernoulli:16', 'block:32', 'block:8',
                             'block:4')
    extra_train: tuple = (60, 3)
    method_features: tuple = ('sbhe:64', 'sbhe:16', 'raw:8')
    baseline_C_step_log2: int = 4    # ovr / rbf grid (standardised features): 2^-5, 2^-1, ..., 2^15
    methods: tuple = ('ovo', 'ovr', 'rbf')
    # off by default: the ovr / rbf classifiers and the 'std' cells are not the paper's protocol and
    # cost ~40 % of the run; 'ovo' (voting on the DAG's own pairwise SVMs) is free and always runs
    comparisons: bool = False
    # standardisation ablation ('std' = DAGSVM on per-feature standardised features): (key, train %)
    std_cells: tuple = tuple((k, t) for k in ('raw:64', 'raw:32', 'sbhe:1024', 'raw:8', 'sbhe:64',
                                              'sbhe:16', 'raw:4') for t in (3, 1)) + \
        tuple((k, 60) for k in ('raw:8', 'sbhe:64', 'sbhe:16', 'raw:4'))
    # the executor, not a setting of the experiment (left out of results['settings']): 0 = serial
    # in this process, N = N workers (see ``processes``); ``scheduler`` ('tcp://host:port') runs
    # on an existing cluster instead
    workers: int = 0
    scheduler: str | None = None
    # False: the N workers are threads of this process, which share the dataset; True: an
    # embedded Dask LocalCluster of N processes, each with a copy of its hundreds of MB (slower
    # on a small machine: docs/classification.md)
    processes: bool = False
    quick: bool = False
    # a tactile_cs ChainSpec as a dict (ChainSpec.to_dict): the compressed features are measured
    # through that skin measurement chain, chain seed + split for split s; None: y = Phi x
    chain: dict | None = None


def quick_config(**overrides) -> Config:
    """Two splits, a coarse C grid and a subset of settings (seconds on a small dataset)."""
    base = dict(n_splits=2, C_step_log2=5, patience=1, signal_sizes=(4096, 16),
                signal_train=(60, 9), training_sizes=(60, 9),
                training_features=('raw:64', 'sbhe:16'),
                confusion=('sbhe:16', 9), extra_features=('gaussian:16',), extra_train=(60,),
                method_features=('sbhe:16',), methods=('ovo', 'ovr', 'rbf'),
                std_cells=(('raw:4', 9), ('sbhe:16', 9)), comparisons=True, quick=True)
    base.update(overrides)
    return Config(**base)


def signal_size_key(size: int, compressed: bool) -> str:
    """Feature key for a point of the signal-size figure (4096 is raw 64 x 64 for both curves)."""
    side = math.isqrt(size)
    if compressed and size != 4096:
        return f'sbhe:{size}'
    if side * side != size:
        raise ValueError(f'raw signal size {size} is not a square number of taxels')
    return f'raw:{side}'


def feature_spec(key: str, split: int, cfg: Config) -> FeatureSpec:
    kind, _, arg = key.partition(':')
    n = int(arg)
    if kind == 'raw':
        return FeatureSpec('raw', n)
    if kind == 'block':
        return FeatureSpec('block_average', n)
    from tactile_cs.core.sbhe import make_operator
    return FeatureSpec.compressed(make_operator(kind, 4096, n, cfg.block_size,
                                                cfg.phi_seed + split).spec)


def signal_size_of(key: str) -> int:
    kind, _, arg = key.partition(':')
    return int(arg) ** 2 if kind in ('raw', 'block') else int(arg)


def comparison_methods(cfg: Config) -> tuple:
    """The methods run beside 'dagsvm' on ``method_features``: 'ovo' always (it reuses the DAG's
    pairwise SVMs), 'ovr' / 'rbf' only with ``comparisons``."""
    return tuple(m for m in cfg.methods if cfg.comparisons or m == 'ovo')


def plan(cfg: Config) -> dict:
    """{feature key: {train %: set of methods}} -- every cell to compute."""
    cells: dict = {}

    def add(key, train, method='dagsvm'):
        cells.setdefault(key, {}).setdefault(train, set()).add(method)

    for size in cfg.signal_sizes:
        for compressed in (True, False):
            for t in cfg.signal_train:
                add(signal_size_key(size, compressed), t)
    for key in cfg.training_features:
        for t in cfg.training_sizes:
            add(key, t)
    add(cfg.confusion[0], cfg.confusion[1])
    for key in cfg.extra_features:
        for t in cfg.extra_train:
            add(key, t)
    for key in cfg.method_features:
        for t in cfg.extra_train:
            for m in ('dagsvm',) + comparison_methods(cfg):
                add(key, t, m)
    for key, t in (cfg.std_cells if cfg.comparisons else ()):
        add(key, t)
        add(key, t, 'std')
    for trains in cells.values():
        for t in trains:
            if t not in TRAIN_SETTINGS:
                raise ValueError(f'training size {t}% is not one of {sorted(TRAIN_SETTINGS)}')
    return cells


def _confusion(y_true, y_pred, M) -> np.ndarray:
    cm = np.zeros((M, M), dtype=np.int64)
    np.add.at(cm, (y_true, y_pred), 1)
    return cm


def _is_split_free(spec: FeatureSpec) -> bool:
    """Raw and block-averaged features do not depend on the split (no Phi draw)."""
    return spec.kind != 'compressed'


class _Timer:
    """Adds the seconds of ``with timer('stage'):`` blocks to ``totals[stage]``."""

    def __init__(self, totals: dict):
        self.totals = totals

    def __call__(self, stage):
        import contextlib

        @contextlib.contextmanager
        def block():
            t0 = time.perf_counter()
            try:
                yield
            finally:
                self.totals[stage] = self.totals.get(stage, 0.0) + time.perf_counter() - t0
        return block()


def _train_sets(dataset, trains, n_splits_seed, split_index, perts):
    """{train %: (dev mask, val mask, test mask)} of one split."""
    out = {}
    n_splits, seed = n_splits_seed
    for train in trains:
        dev_f, val_f = TRAIN_SETTINGS[train]
        split = perturbation_splits(len(perts), dev_f, val_f, n_splits, seed)[split_index]
        out[train] = observation_masks(dataset.perturbation, split, perts)
    return out


def _run_job(dataset, key, trains, cfg, C_grid, perts):
    """Every cell of one feature key, over all splits. Returns (records, stage seconds).

    The Gram matrix X X^T (``exact_gram``: the same bits on any BLAS) is computed once per feature
    (raw: once for all splits, over every
    observation; compressed: once per split, over the largest training set, which contains the
    smaller nested ones) and sliced for each training set and C.
    """
    base_grid = default_C_grid(cfg.baseline_C_step_log2, BASELINE_C_LOG2_RANGE)
    y = np.asarray(dataset.labels)
    M = len(dataset.class_names)
    totals: dict = {}
    timer = _Timer(totals)
    out = []
    shared = None                      # (X, Gram over all observations) for split-free features
    for split_index in range(cfg.n_splits):
        with timer('features'):
            spec = feature_spec(key, split_index, cfg)
            extra = {}
            if _is_split_free(spec) and shared is not None:
                X = shared[0]
            else:
                operator = None
                if spec.kind == 'compressed':
                    operator = spec.measurement.build()
                    extra['taxels_used'] = int(operator.taxels_used().size)
                    extra['fingerprint'] = spec.measurement.fingerprint
                if spec.kind == 'compressed' and cfg.chain is not None:
                    X, extra['chain_clipped'] = _chain_features(dataset, spec, operator, cfg,
                                                                split_index)
                else:
                    X = make_features(dataset, spec, operator=operator)
        sets = _train_sets(dataset, trains, (cfg.n_splits, cfg.seed), split_index, perts)
        needs_gram = any(m in ('dagsvm',) for ms in trains.values() for m in ms) and \
            not cfg.standardize
        with timer('gram'):
            if not needs_gram:
                rows, K = None, None
            elif _is_split_free(spec):
                if shared is None:
                    shared = (X, exact_gram(X))
                rows, K = np.arange(len(y)), shared[1]
            else:
                largest = max(trains)
                rows = np.flatnonzero(sets[largest][0] | sets[largest][1])
                Xr = X[rows]
                K = exact_gram(Xr)
        pos = np.full(len(y), -1, dtype=np.int64)
        if rows is not None:
            pos[rows] = np.arange(len(rows))
        for train in sorted(trains, reverse=True):
            dev, val, test = sets[train]
            dag_fit = None
            for method in sorted(trains[train]):
                t0 = time.perf_counter()
                if method in ('dagsvm', 'std'):
                    standardize = cfg.standardize or method == 'std'
                    gram = None
                    if not standardize:
                        idx = np.concatenate([np.flatnonzero(dev), np.flatnonzero(val)])
                        if np.any(pos[idx] < 0):
                            raise RuntimeError(f'{key}: training set of {train}% is not nested in '
                                               'the Gram rows')
                        with timer('gram'):
                            gram = K[np.ix_(pos[idx], pos[idx])]
                    info = {}
                    model, best_C, val_scores = fit_with_validation(
                        X[dev], y[dev], X[val], y[val], C_grid, standardize=standardize,
                        max_iter=cfg.max_iter, patience=cfg.patience, gram=gram, timings=totals,
                        info=info)
                    edge = {'edge': info['best_on_edge'], 'saturated': bool(info['saturated']),
                            'best_C_rel_log2': float(np.log2(best_C / info['C_unit']))}
                    with timer('test'):
                        pred = model.predict(X[test], exact=True)
                    conv = float(np.mean(model.converged_))
                    if method == 'dagsvm':
                        dag_fit = (model, best_C, val_scores, edge)
                elif method == 'ovo':
                    # voting on the very pairwise SVMs of this cell's DAGSVM (planned with 'dagsvm')
                    model, best_C, val_scores, edge = dag_fit
                    with timer('test'):
                        pred = model.predict_ovo_votes(X[test], exact=True)
                    conv = float(np.mean(model.converged_))
                elif method in ('ovr', 'rbf'):
                    fit = (baselines.fit_predict_ovr if method == 'ovr'
                           else baselines.fit_predict_rbf)
                    with timer('baselines'):
                        pred, best_C, val_scores = fit(X[dev], y[dev], X[val], y[val], X[test],
                                                       base_grid)
                    conv = None
                    edge = {'edge': 'low' if best_C == base_grid.min() else
                            'high' if best_C == base_grid.max() else None, 'saturated': False,
                            'best_C_rel_log2': None}
                else:
                    raise ValueError(f'unknown method {method!r}')
                r = {'feature': key, 'feature_name': spec.name, 'signal_size': spec.dim,
                     'train_pct': train, 'method': method, 'split': split_index,
                     'n_dev': int(dev.sum()), 'n_val': int(val.sum()), 'n_test': int(test.sum()),
                     'accuracy': float(np.mean(pred == y[test])), 'best_C': best_C,
                     'best_C_on_edge': edge['edge'] is not None, **edge,
                     'val_scores': [None if np.isnan(v) else float(v) for v in val_scores],
                     'converged_frac': conv, 'seconds': time.perf_counter() - t0, **extra}
                if method == 'dagsvm' and (key, train) == tuple(cfg.confusion):
                    r['confusion'] = _confusion(y[test], pred, M).tolist()
                out.append(r)
        if not _is_split_free(spec):
            K = None
    return out, totals


def _chain_features(dataset, spec, operator, cfg: Config, split_index: int):
    """(X, saturated fraction) of the compressed features of split ``split_index`` measured
    through ``cfg.chain`` with its seed + split."""
    from tactile_classify.core.training import chain_features
    from tactile_cs.core.chain import ChainSpec

    chain = ChainSpec.from_dict(cfg.chain)
    return chain_features(dataset, spec, chain.replace(seed=chain.seed + split_index), operator)


# the Config fields a feature job reads: a task carries them, so its parameters are everything its
# records depend on (the executor fields and the plan's lists stay out)
JOB_FIELDS = ('n_splits', 'seed', 'phi_seed', 'block_size', 'C_step_log2', 'C_log2_range',
              'patience', 'max_iter', 'standardize', 'baseline_C_step_log2', 'confusion', 'chain')


@dataclass(frozen=True)
class JobData:
    """What the feature jobs read of a dataset, the sweep's context (sent once to each worker).

    Attributes:
        raw: {N: (K, N, N) images} at the resolutions the plan needs.
        labels: (K,) class indices.
        perturbation: (K,) perturbation indices.
        class_names: the classes' names.
    """
    raw: dict
    labels: np.ndarray
    perturbation: np.ndarray
    class_names: tuple


def _source_side(key: str) -> int:
    """The raw resolution a feature key is computed from (compressed and block features: 64)."""
    kind, _, arg = key.partition(':')
    return int(arg) if kind == 'raw' else 64


def job_data(dataset, cells: dict) -> JobData:
    """The :class:`JobData` of ``dataset`` for the planned ``cells``; a resolution the dataset
    lacks is left out, and the job that needs it raises ``make_features``' error."""
    sides = sorted({_source_side(key) for key in cells})
    return JobData(raw={n: dataset.raw[n] for n in sides if n in dataset.raw},
                   labels=np.asarray(dataset.labels),
                   perturbation=np.asarray(dataset.perturbation),
                   class_names=tuple(dataset.class_names))


def _job_cost(key: str, trains: dict) -> int:
    """Relative cost of a feature job: dimension x largest training set x cells."""
    return signal_size_of(key) * max(trains) * sum(len(m) for m in trains.values())


def job_tasks(cfg: Config, cells: dict) -> list[dict]:
    """One JSON-ready sweep task per feature key of ``cells`` (:func:`plan`), most expensive
    first, so parallel workers finish together."""
    params = {k: getattr(cfg, k) for k in JOB_FIELDS}
    jobs = sorted(cells.items(), key=lambda j: -_job_cost(*j))
    return [{'feature': key, 'trains': [[t, sorted(ms)] for t, ms in sorted(trains.items())],
             **params} for key, trains in jobs]


def run_feature_job(task: dict, data: JobData) -> dict:
    """The sweep task function: every cell of one feature key over all splits.

    Returns:
        {'records': per-split records without timing, 'timing': {'record_seconds': seconds of
        each record's cell, 'stage_seconds': {stage: seconds}}} (the engine's contract: timing
        beside the computed numbers).
    """
    cfg = Config(**{k: task[k] for k in JOB_FIELDS})
    trains = {int(t): set(ms) for t, ms in task['trains']}
    C_grid = default_C_grid(cfg.C_step_log2, tuple(cfg.C_log2_range))
    perts = np.unique(data.perturbation)
    records, stages = _run_job(data, task['feature'], trains, cfg, C_grid, perts)
    seconds = [r.pop('seconds') for r in records]
    return {'records': records, 'timing': {'record_seconds': seconds, 'stage_seconds': stages}}


def _summary(values) -> dict:
    a = np.asarray(values, dtype=float)
    return {'mean': float(a.mean()), 'std': float(a.std(ddof=1)) if a.size > 1 else 0.0,
            'min': float(a.min()), 'max': float(a.max()), 'n': int(a.size)}


def _software() -> dict:
    import scipy
    import sklearn
    return {'python': platform.python_version(), 'numpy': np.__version__,
            'scipy': scipy.__version__,
            'scikit-learn': sklearn.__version__,
            'svm_solver': 'libsvm (sklearn.svm.SVC, precomputed)',
            'platform': platform.platform(), 'machine': platform.machine()}


def _gather(job_results: list) -> tuple[list, dict]:
    """(every job's records, each with its cell's 'seconds', in canonical order; the stage
    seconds summed over the jobs) from :func:`run_feature_job` results."""
    records, stages = [], {}
    for job in job_results:
        timing = job['timing']
        records += [{**r, 'seconds': s}
                    for r, s in zip(job['records'], timing['record_seconds'], strict=True)]
        for k, v in timing['stage_seconds'].items():
            stages[k] = stages.get(k, 0.0) + v
    records.sort(key=lambda r: (r['feature'], r['train_pct'], r['method'], r['split']))
    return records, stages


# measured, not computed: they differ between two runs of the same code and between executors
# (the last three are added by ``tactile reproduce``)
MEASURED_KEYS = ('wall_time_s', 'cpu_time_s', 'stage_seconds', 'executor', 'dataset_seconds',
                 'figures_seconds', 'run')


def computed_results(results: dict) -> dict:
    """``results`` without what is measured about the run: the top-level :data:`MEASURED_KEYS`
    and the 'seconds' of every record and cell. The rest is the same bytes for every run of the
    same code on any executor of one machine (compare its ``sweep.canonical_json``)."""
    out = {k: v for k, v in results.items() if k not in MEASURED_KEYS}
    for part in ('records', 'cells'):
        out[part] = [{k: v for k, v in r.items() if k != 'seconds'} for r in results[part]]
    return out


def run(dataset, cfg: Config | None = None, progress: bool = True) -> dict:
    """Run every planned cell and aggregate.

    Args:
        dataset: TactileDataset-like (raw images at the needed resolutions, labels, perturbation).
        cfg: Config (default: the full reproduction).
    Returns:
        results dict (JSON-serialisable): settings, per-split records, per-cell summaries, the
        figures' data, the measured times and the executor ('executor'; the settings leave
        ``workers`` and ``scheduler`` out: the numbers do not depend on them).
    """
    from tactile_experiments.sweep import run_sweep

    cfg = cfg or Config()
    t_start, cpu_start = time.perf_counter(), time.process_time()
    perts = np.unique(np.asarray(dataset.perturbation))
    if perts.size < 3 or np.any(perts < 0):
        raise ValueError('dataset needs at least 3 distinct non-negative perturbation indices to '
                         f'split by perturbation (got {perts.size})')
    C_grid = default_C_grid(cfg.C_step_log2, tuple(cfg.C_log2_range))
    cells = plan(cfg)
    sweep = run_sweep(run_feature_job, job_tasks(cfg, cells), job_data(dataset, cells),
                      workers=cfg.workers, scheduler=cfg.scheduler,
                      processes=cfg.processes, progress=progress,
                      desc='reproduce')
    records, stages = _gather(sweep.results)
    summary = {}
    for r in records:
        summary.setdefault((r['feature'], r['train_pct'], r['method']), []).append(r)
    cells_out = []
    for (key, train, method), rs in sorted(summary.items()):
        c = {'feature': key, 'feature_name': rs[0]['feature_name'].split(' (')[0],
             'signal_size': rs[0]['signal_size'], 'train_pct': train, 'method': method,
             'accuracy': _summary([r['accuracy'] for r in rs]),
             'accuracy_per_split': [r['accuracy'] for r in rs],
             'best_C': [r['best_C'] for r in rs],
             'best_C_on_edge': int(sum(r['best_C_on_edge'] for r in rs)),
             'edge_low': int(sum(r['edge'] == 'low' for r in rs)),
             'edge_high': int(sum(r['edge'] == 'high' for r in rs)),
             'edge_low_saturated': int(sum(r['edge'] == 'low' and r['saturated'] for r in rs)),
             'best_C_rel_log2': [r['best_C_rel_log2'] for r in rs],
             'seconds': float(sum(r['seconds'] for r in rs))}
        conv = [r['converged_frac'] for r in rs if r['converged_frac'] is not None]
        if conv:
            c['converged_frac_min'] = float(min(conv))
        if 'taxels_used' in rs[0]:
            c['taxels_used'] = _summary([r['taxels_used'] for r in rs])
        cells_out.append(c)
    M = len(dataset.class_names)
    conf_rs = [r for r in records if 'confusion' in r]
    counts = np.sum([r['confusion'] for r in conf_rs], axis=0) if conf_rs else np.zeros((M, M))
    # mean over splits of the row-normalised confusion (percent of each true class)
    pct = np.mean([np.asarray(r['confusion']) / np.maximum(np.sum(r['confusion'], 1, keepdims=True),
                                                           1)
                   for r in conf_rs], axis=0) * 100 if conf_rs else np.zeros((M, M))
    wall, cpu = time.perf_counter() - t_start, time.process_time() - cpu_start
    settings = asdict(cfg)
    if settings['chain'] is None:   # the ideal chain: the settings of a run without one
        del settings['chain']
    del settings['workers'], settings['scheduler'], settings['processes']
    settings['C_grid'] = C_grid.tolist()
    settings['baseline_C_grid'] = default_C_grid(cfg.baseline_C_step_log2,
                                                 BASELINE_C_LOG2_RANGE).tolist()
    settings['train_settings'] = {str(k): v for k, v in TRAIN_SETTINGS.items()}
    return {
        'settings': settings,
        'seeds': {'split_seed': cfg.seed, 'phi_seed_of_split': f'{cfg.phi_seed} + split index',
                  'dataset_seed': dataset.meta.get('seed') if hasattr(dataset, 'meta') else None},
        'dataset': {'n_observations': int(len(dataset.labels)), 'n_perturbations': int(perts.size),
                    'class_names': list(dataset.class_names),
                    'meta': getattr(dataset, 'meta', {})},
        'software': _software(),
        'cells': cells_out,
        'records': records,
        'confusion': {'feature': cfg.confusion[0], 'train_pct': cfg.confusion[1],
                      'percent': pct.tolist(), 'counts': np.asarray(counts).astype(int).tolist()},
        'wall_time_s': wall,
        'stage_seconds': {k: float(v) for k, v in sorted(stages.items())},
        'stage_note': 'seconds summed over the feature jobs (they overlap in wall time on '
                      'parallel workers): '
                      'features = building X, gram = X X^T and its slices, search = the C grid '
                      'search on validation, final = the refit on dev + val, test = test '
                      'predictions, baselines = ovr / rbf comparison classifiers',
        'cpu_time_s': cpu,
        'executor': {'executor': sweep.executor, 'n_workers': sweep.n_workers},
        'wall_time_note': 'measured experiment time (excluding dataset generation/loading) on a '
                          'shared 2-core machine; noisy',
    }
