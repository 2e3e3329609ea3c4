"""Design a compressed-sensing skin: which measurements, bits, noise and read-out rate a catalogue
of objects needs.

The sweep trains and tests the paper's classifier (the protocol of
:mod:`tactile_experiments.chain_study`: splits by perturbation, 60 % training, C on validation,
linear DAGSVM) for every (Phi kind, m, ADC bits, measurement noise sigma_y) on ``n_splits``
splits. The read-out hardware (channels C, measurement rate R per channel) does not change a
measurement's value, only when it is taken, so it is combined analytically:

- frame time ``T = ceil(m / C) / R`` s, frame rate ``1 / T``;
- payload per frame ``ceil(m * bits / 8)`` bytes (the ADC codes bit-packed, no framing);
- wire rate ``bytes per frame * target frame rate`` (the skin sending ``target_frame_hz``
  frames per second), and at the hardware's full frame rate.

Pareto fronts, per noise level: accuracy vs wire bytes/s at the target frame rate (over the
settings some hardware can run at that rate) and accuracy vs frame time (over every setting and
hardware). The question answered (:func:`answer`): the fewest ``m * bits`` per frame that keep
``target_accuracy`` (mean over splits) at ``target_frame_hz`` frames, and for which noise.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from tactile_experiments.chain_study import evaluate_task, make_task


@dataclass(frozen=True)
class DesignConfig:
    """The design sweep. Defaults: the committed run for the paper's 16 classes."""
    kinds: tuple = ('sbhe', 'sbhe_stratified')
    m_values: tuple = (16, 32, 64, 128)
    bits: tuple = (2, 4, 6, 8)
    sigma_y: tuple = (0.0, 0.002, 0.005)
    full_scale: object = 'fit'          # 'worst', 'fit' or a number (N of the analog sum)
    channels: tuple = (1, 2, 4)
    rates_hz: tuple = (1e5, 1e6)
    n_splits: int = 3
    target_accuracy: float = 0.95
    target_frame_hz: float = 1000.0
    train_pct: int = 60
    split_seed: int = 0
    phi_seed: int = 0
    chain_seed: int = 0
    block_size: int = 32
    C_step_log2: int = 2
    patience: int = 2

    def __post_init__(self):
        for name in ('kinds', 'm_values', 'bits', 'sigma_y', 'channels', 'rates_hz'):
            v = tuple(getattr(self, name))
            if not v:
                raise ValueError(f'design: {name} is empty')
            object.__setattr__(self, name, v)
        from tactile_cs.core.chain import ChainSpec
        for c in self.channels:
            for r in self.rates_hz:
                ChainSpec(channels=c, rate_hz=r)            # validates channels and rates
        if not 0 < self.target_accuracy <= 1:
            raise ValueError(f'design: target_accuracy must be in (0, 1], got '
                             f'{self.target_accuracy}')
        if not (self.target_frame_hz > 0 and math.isfinite(self.target_frame_hz)):
            raise ValueError(f'design: target_frame_hz must be > 0, got {self.target_frame_hz}')
        if self.n_splits < 1:
            raise ValueError(f'design: n_splits must be >= 1, got {self.n_splits}')


def quick_design_config(**overrides) -> DesignConfig:
    """A handful of tasks on a coarse C grid (for tests)."""
    base = dict(kinds=('sbhe',), m_values=(16, 32), bits=(2, 8), sigma_y=(0.0,), n_splits=1,
                channels=(1, 2), rates_hz=(2e4, 1e5), C_step_log2=5, patience=1)
    base.update(overrides)
    return DesignConfig(**base)


def design_tasks(cfg: DesignConfig) -> list[dict]:
    """Every accuracy task, in canonical order (kind, m, sigma_y, bits, split)."""
    common = dict(full_scale=cfg.full_scale, train_pct=cfg.train_pct, split_seed=cfg.split_seed,
                  phi_seed=cfg.phi_seed, chain_seed=cfg.chain_seed, block_size=cfg.block_size,
                  C_step_log2=cfg.C_step_log2, patience=cfg.patience)
    return [make_task(kind=k, m=m, split=s, bits=b, sigma_y=sy, **common)
            for k in cfg.kinds for m in cfg.m_values for sy in cfg.sigma_y for b in cfg.bits
            for s in range(cfg.n_splits)]


def hardware_rows(m: int, bits: int, cfg: DesignConfig) -> list[dict]:
    """Frame time, frame rate and wire rates of one (m, bits) on every (channels, rate)."""
    out = []
    per_frame = -(-m * bits // 8)
    for c in cfg.channels:
        for r in cfg.rates_hz:
            t = -(-m // c) / r
            out.append({'channels': c, 'rate_hz': float(r), 'frame_time_s': t,
                        'frame_rate_hz': 1.0 / t, 'bytes_per_frame': per_frame,
                        'bytes_per_s_max': per_frame / t,
                        'meets_target_rate': 1.0 / t >= cfg.target_frame_hz})
    return out


def configurations(cfg: DesignConfig, records: list[dict]) -> list[dict]:
    """One row per (kind, m, sigma_y, bits): accuracy over splits and its hardware options."""
    groups: dict = {}
    for r in records:
        groups.setdefault((r['kind'], r['m'], r['sigma_y'], r['bits']), []).append(r)
    rows = []
    for (kind, m, sy, b), rs in groups.items():
        acc = np.asarray([r['accuracy'] for r in rs])
        hw = hardware_rows(m, b, cfg)
        fastest = min(hw, key=lambda h: (h['frame_time_s'], h['channels'] * h['rate_hz']))
        feasible = [h for h in hw if h['meets_target_rate']]
        cheapest = min(feasible, key=lambda h: (h['channels'] * h['rate_hz'], h['channels'])) \
            if feasible else None
        rows.append({'kind': kind, 'm': m, 'sigma_y': sy, 'bits': b,
                     'accuracy': {'mean': float(acc.mean()),
                                  'std': float(acc.std(ddof=1)) if acc.size > 1 else 0.0,
                                  'n': int(acc.size)},
                     'accuracy_per_split': acc.tolist(),
                     'clipped_test': float(np.mean([r['clipped_test'] for r in rs])),
                     'full_scale_N': float(np.mean([r['full_scale_N'] for r in rs])),
                     'bits_per_frame': m * b, 'bytes_per_frame': -(-m * b // 8),
                     'bytes_per_s_at_target': -(-m * b // 8) * cfg.target_frame_hz,
                     'fastest': fastest, 'cheapest_at_target': cheapest,
                     'meets_target_rate': cheapest is not None,
                     'meets_target_accuracy': bool(acc.mean() >= cfg.target_accuracy),
                     'hardware': hw})
    return rows


def pareto(points: list[tuple]) -> list[int]:
    """Indices of the non-dominated points of ``(cost, accuracy)`` pairs (lower cost, higher
    accuracy), sorted by cost; among equal points the first is kept."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], -points[i][1], i))
    front, best = [], -math.inf
    for i in order:
        if points[i][1] > best:
            front.append(i)
            best = points[i][1]
    return front


def fronts(cfg: DesignConfig, rows: list[dict]) -> dict:
    """Per sigma_y: the Pareto fronts of accuracy vs wire bytes/s at the target frame rate and of
    accuracy vs frame time (every hardware option)."""
    out = {}
    for sy in cfg.sigma_y:
        mine = [r for r in rows if r['sigma_y'] == sy]
        ok = [r for r in mine if r['meets_target_rate']]
        idx = pareto([(r['bytes_per_s_at_target'], r['accuracy']['mean']) for r in ok])
        by_bytes = [{'kind': ok[i]['kind'], 'm': ok[i]['m'], 'bits': ok[i]['bits'],
                     'bytes_per_s': ok[i]['bytes_per_s_at_target'],
                     'accuracy': ok[i]['accuracy']['mean']} for i in idx]
        pts = [(r, h) for r in mine for h in r['hardware']]
        idx = pareto([(h['frame_time_s'], r['accuracy']['mean']) for r, h in pts])
        by_time = [{'kind': pts[i][0]['kind'], 'm': pts[i][0]['m'], 'bits': pts[i][0]['bits'],
                    'channels': pts[i][1]['channels'], 'rate_hz': pts[i][1]['rate_hz'],
                    'frame_time_s': pts[i][1]['frame_time_s'],
                    'accuracy': pts[i][0]['accuracy']['mean']} for i in idx]
        out[repr(float(sy))] = {'sigma_y': float(sy), 'accuracy_vs_bytes_per_s': by_bytes,
                                'accuracy_vs_frame_time': by_time}
    return out


def _order(r) -> tuple:
    return (r['bits_per_frame'], r['m'], r['bits'], r['kind'])


def answer(cfg: DesignConfig, rows: list[dict]) -> dict:
    """The fewest ``m * bits`` per frame with mean accuracy >= target at >= the target frame
    rate, per noise level, and the noise the overall fewest tolerates."""
    per_noise = []
    for sy in cfg.sigma_y:
        ok = sorted((r for r in rows if r['sigma_y'] == sy and r['meets_target_rate']
                     and r['meets_target_accuracy']), key=_order)
        best = ok[0] if ok else None
        per_noise.append({'sigma_y': float(sy), 'best': None if best is None else _brief(best)})
    found = [p for p in per_noise if p['best'] is not None]
    head = None
    if found:
        b = min(found, key=lambda p: (p['best']['bits_per_frame'], p['sigma_y']))['best']
        same = [r for r in rows if (r['kind'], r['m'], r['bits']) == (b['kind'], b['m'], b['bits'])]
        tolerated = [r['sigma_y'] for r in sorted(same, key=lambda r: r['sigma_y'])]
        holds = []
        for r in sorted(same, key=lambda r: r['sigma_y']):
            if not r['meets_target_accuracy']:
                break
            holds.append(r['sigma_y'])
        head = {**b, 'holds_up_to_sigma_y': max(holds) if holds else None,
                'meets_at_sigma_y': [r['sigma_y'] for r in same if r['meets_target_accuracy']],
                'sigma_y_swept': tolerated,
                'accuracy_per_sigma_y': {repr(r['sigma_y']): r['accuracy']['mean']
                                         for r in sorted(same, key=lambda r: r['sigma_y'])}}
    return {'target_accuracy': cfg.target_accuracy, 'target_frame_hz': cfg.target_frame_hz,
            'fewest': head, 'per_sigma_y': per_noise}


def _brief(r) -> dict:
    return {'kind': r['kind'], 'm': r['m'], 'bits': r['bits'],
            'bits_per_frame': r['bits_per_frame'],
            'accuracy': r['accuracy'], 'sigma_y': r['sigma_y'],
            'bytes_per_s_at_target': r['bytes_per_s_at_target'],
            'cheapest_at_target': r['cheapest_at_target'], 'fastest': r['fastest']}


def answer_text(results: dict) -> str:
    """The answer in one paragraph, with numbers."""
    a = results['answer']
    names = ', '.join(results['dataset']['class_names'][:3]) + ', ...'
    n = len(results['dataset']['class_names'])
    pct = 100 * a['target_accuracy']
    if a['fewest'] is None:
        return (f'No swept setting keeps >= {pct:g} % accuracy at >= {a["target_frame_hz"]:g} '
                f'frames/s on these {n} classes ({names}); sweep larger m or more bits.')
    b = a['fewest']
    cheap = b['cheapest_at_target']
    fast = b['fastest']
    lines = [f"The fewest measurements x bits that keep >= {pct:g} % accuracy at >= "
             f"{a['target_frame_hz']:g} frames/s on these {n} classes: m = {b['m']} x "
             f"{b['bits']} bits = {b['bits_per_frame']} bits per frame ({b['kind']}), "
             f"{100 * b['accuracy']['mean']:.1f} ± {100 * b['accuracy']['std']:.1f} % at "
             f"sigma_y = {b['sigma_y']:g} N; it holds >= {pct:g} % " + (
                 f"up to sigma_y = {b['holds_up_to_sigma_y']:g} N" if b['holds_up_to_sigma_y']
                 is not None else 'at sigma_y = '
                 + ', '.join(f'{v:g}' for v in b['meets_at_sigma_y']) + ' N') + " of the swept "
             f"{', '.join(f'{v:g}' for v in b['sigma_y_swept'])} N "
             f"(accuracy {', '.join(f'{100 * v:.1f}' for v in b['accuracy_per_sigma_y'].values())}"
             f" %). It needs {b['bytes_per_s_at_target']:.0f} bytes/s at "
             f"{a['target_frame_hz']:g} frames/s; the slowest swept read-out that makes the rate "
             f"is {cheap['channels']} channel(s) at {cheap['rate_hz']:g} measurements/s "
             f"({cheap['frame_rate_hz']:.0f} frames/s), the fastest reaches "
             f"{fast['frame_rate_hz']:.0f} frames/s ({fast['channels']} x {fast['rate_hz']:g}/s)."]
    for p in a['per_sigma_y']:
        q = p['best']
        lines.append(f"  sigma_y = {p['sigma_y']:g} N: " + (
            'no swept setting reaches it' if q is None else
            f"m = {q['m']} x {q['bits']} bits = {q['bits_per_frame']} bits/frame ({q['kind']}), "
            f"{100 * q['accuracy']['mean']:.1f} ± {100 * q['accuracy']['std']:.1f} %"))
    return '\n'.join(lines)


def run_design(data, cfg: DesignConfig | None = None, *, workers: int = 0,
               scheduler: str | None = None, progress: bool = True) -> tuple[dict, object]:
    """Run the design sweep on the sweep engine -> (results with no timing, SweepRun)."""
    from tactile_experiments.sweep import run_sweep

    cfg = cfg or DesignConfig()
    run = run_sweep(evaluate_task, design_tasks(cfg), data, workers=workers, scheduler=scheduler,
                    progress=progress, desc='design')
    return assemble(cfg, data, run.results), run


def assemble(cfg: DesignConfig, data, records: list[dict]) -> dict:
    rows = configurations(cfg, records)
    return {'format': 'tactile_experiments.design', 'version': 1, 'settings': asdict(cfg),
            'dataset': {'n_observations': int(len(data.labels)),
                        'class_names': list(data.class_names)},
            'wire_note': 'bytes = ADC codes bit-packed, ceil(m * bits / 8) per frame, no framing',
            'configurations': rows, 'pareto': fronts(cfg, rows), 'answer': answer(cfg, rows),
            'records': list(records)}


def plot_design(results: dict, out) -> list:
    """design.png: accuracy vs wire bytes/s at the target rate, and vs frame time, with the
    Pareto fronts per noise level."""
    from pathlib import Path

    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    out = Path(out)
    s = results['settings']
    rows = results['configurations']
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11.5, 4.6))
    colours = plt.rcParams['axes.prop_cycle'].by_key()['color']
    for k, (key, f) in enumerate(results['pareto'].items()):
        col = colours[k % len(colours)]
        sy = f['sigma_y']
        mine = [r for r in rows if repr(float(r['sigma_y'])) == key and r['meets_target_rate']]
        ax1.scatter([r['bytes_per_s_at_target'] for r in mine],
                    [100 * r['accuracy']['mean'] for r in mine], s=10, color=col, alpha=0.3)
        fb = f['accuracy_vs_bytes_per_s']
        ax1.step([p['bytes_per_s'] for p in fb], [100 * p['accuracy'] for p in fb], where='post',
                 color=col, marker='o', ms=4, label=f'sigma_y = {sy:g} N')
        ft = f['accuracy_vs_frame_time']
        ax2.step([1e3 * p['frame_time_s'] for p in ft], [100 * p['accuracy'] for p in ft],
                 where='post', color=col, marker='o', ms=4, label=f'sigma_y = {sy:g} N')
    for ax in (ax1, ax2):
        ax.axhline(100 * s['target_accuracy'], color='k', linestyle=':', lw=1,
                   label=f"target {100 * s['target_accuracy']:g} %")
        ax.set_xscale('log')
        ax.set_ylabel('test accuracy (%)')
        ax.grid(alpha=0.3)
    ax2.axvline(1e3 / s['target_frame_hz'], color='grey', linestyle='--', lw=1,
                label=f"1 / {s['target_frame_hz']:g} Hz")
    ax1.set_xlabel(f"wire payload at {s['target_frame_hz']:g} frames/s (bytes/s)")
    ax2.set_xlabel('frame time m / (C R) (ms)')
    ax1.set_title('Pareto front: accuracy vs bytes/s', fontsize=10)
    ax2.set_title('Pareto front: accuracy vs frame time', fontsize=10)
    lo = min(100 * r['accuracy']['mean'] for r in rows)
    for ax in (ax1, ax2):
        ax.set_ylim(max(0, lo - 5), 100.5)
        ax.legend(fontsize=7, loc='lower right')
    fig.suptitle(f"Skin design sweep: {', '.join(s['kinds'])}; m {list(s['m_values'])}; bits "
                 f"{list(s['bits'])}; {s['n_splits']} splits", fontsize=10)
    fig.tight_layout()
    path = out / 'design.png'
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return [path]


def design_markdown(results: dict, run_meta: dict | None = None) -> str:
    s = results['settings']
    lines = ['# Skin design sweep', '',
             f"Classes: {', '.join(results['dataset']['class_names'])} "
             f"({results['dataset']['n_observations']} observations). Protocol: "
             f"{s['n_splits']} splits by perturbation, {s['train_pct']} % training, linear "
             f"DAGSVM; accuracy = mean ± std over splits. Full scale: {s['full_scale']}. "
             f"Read-out: channels {list(s['channels'])} x "
             f"{', '.join(f'{r:g}' for r in s['rates_hz'])} measurements/s per channel. "
             f"{results['wire_note']}.", '']
    if run_meta:
        lines += [f"Run: `{run_meta.get('command', '?')}`, commit {run_meta.get('commit', '?')}, "
                  f"{run_meta.get('date', '?')}, {run_meta.get('executor', '?')}, "
                  f"{run_meta.get('tasks', '?')} tasks in {run_meta.get('wall_s', 0):.0f} s, "
                  f"load average {run_meta.get('loadavg', '?')}.", '']
    lines += ['## Answer', '', answer_text(results).replace('\n  ', '\n- '), '',
              f"## Pareto front: accuracy vs wire bytes/s at {s['target_frame_hz']:g} frames/s",
              '', '| sigma_y (N) | kind | m | bits | bytes/s | accuracy (%) |',
              '|---|---|---|---|---|---|']
    for f in results['pareto'].values():
        for p in f['accuracy_vs_bytes_per_s']:
            lines.append(f"| {f['sigma_y']:g} | {p['kind']} | {p['m']} | {p['bits']} | "
                         f"{p['bytes_per_s']:.0f} | {100 * p['accuracy']:.1f} |")
    lines += ['', '## Pareto front: accuracy vs frame time', '',
              '| sigma_y (N) | kind | m | bits | channels | rate (/s) | frame time (µs) | '
              'accuracy (%) |', '|---|---|---|---|---|---|---|---|']
    for f in results['pareto'].values():
        for p in f['accuracy_vs_frame_time']:
            lines.append(f"| {f['sigma_y']:g} | {p['kind']} | {p['m']} | {p['bits']} | "
                         f"{p['channels']} | {p['rate_hz']:g} | {1e6 * p['frame_time_s']:.1f} | "
                         f"{100 * p['accuracy']:.1f} |")
    lines += ['', '## Every setting', '',
              '| kind | m | bits | sigma_y (N) | accuracy (%) | bits/frame | bytes/s at target | '
              'fastest frame rate (Hz) | saturated (test) |', '|---' * 9 + '|']
    for r in sorted(results['configurations'],
                    key=lambda r: (r['kind'], r['m'], r['bits'], r['sigma_y'])):
        bps = f"{r['bytes_per_s_at_target']:.0f}" if r['meets_target_rate'] else 'rate not met'
        lines.append(f"| {r['kind']} | {r['m']} | {r['bits']} | {r['sigma_y']:g} | "
                     f"{100 * r['accuracy']['mean']:.1f} ± {100 * r['accuracy']['std']:.1f} | "
                     f"{r['bits_per_frame']} | {bps} | {r['fastest']['frame_rate_hz']:.0f} | "
                     f"{100 * r['clipped_test']:.2f} % |")
    return '\n'.join(lines) + '\n'
