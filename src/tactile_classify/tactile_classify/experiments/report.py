"""Figures (PNG), the paper-vs-ours Markdown table and the claims check for a reproduce run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from tactile_classify.experiments.reproduce import signal_size_key

CHANCE = 1.0 / 16


def _cell(results, feature, train, method='dagsvm'):
    for c in results['cells']:
        if (c['feature'], c['train_pct'], c['method']) == (feature, train, method):
            return c
    return None


def _acc(results, feature, train, method='dagsvm'):
    """Mean test accuracy in percent, or None if the cell was not run."""
    c = _cell(results, feature, train, method)
    return None if c is None else 100.0 * c['accuracy']['mean']


def _fmt(results, feature, train, method='dagsvm'):
    c = _cell(results, feature, train, method)
    if c is None:
        return 'not run'
    a = c['accuracy']
    return f"{100 * a['mean']:.1f} ± {100 * a['std']:.1f}"


def _label(key: str) -> str:
    kind, _, arg = key.partition(':')
    if kind == 'raw':
        return f'raw {arg}x{arg} ({int(arg) ** 2})'
    if kind == 'block':
        return f'block-avg {arg}x{arg} ({int(arg) ** 2})'
    return f'{kind} m={arg}'


def plot_figures(results: dict, out: Path) -> list[Path]:
    """Write signal_size.png, training_size.png and confusion.png into ``out``."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    s = results['settings']
    paths = []
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    sizes = list(s['signal_sizes'])
    for compressed, marker in ((True, 'o'), (False, 's')):
        for train, style in zip(s['signal_train'], ('-', '--')):
            pts = [(size, _cell(results, signal_size_key(size, compressed), train)) for size in sizes]
            pts = [(size, c) for size, c in pts if c is not None]
            x = [p[0] for p in pts]
            y = [100 * p[1]['accuracy']['mean'] for p in pts]
            e = [100 * p[1]['accuracy']['std'] for p in pts]
            ax.errorbar(x, y, yerr=e, marker=marker, linestyle=style, capsize=3,
                        label=f"{'compressed (SBHE)' if compressed else 'raw (coarser array)'}, "
                              f'{train}% training')
    ax.axhline(100 * CHANCE, color='k', linestyle=':', label='chance (1/16)')
    ax.set_xscale('log', base=2)
    ax.set_xticks(sizes, [str(v) for v in sizes])
    ax.invert_xaxis()
    ax.set_xlabel('signal size (measurements m, or taxels N x N)')
    ax.set_ylabel('test accuracy (%)')
    ax.set_ylim(0, 102)
    ax.set_title(f"Accuracy vs signal size (mean ± std, {s['n_splits']} splits)")
    ax.legend(fontsize=8, loc='lower left')
    fig.tight_layout()
    paths.append(out / 'signal_size.png')
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    trains = sorted(s['training_sizes'], reverse=True)
    for key in s['training_features']:
        pts = [(t, _cell(results, key, t)) for t in trains]
        pts = [(t, c) for t, c in pts if c is not None]
        ax.errorbar([p[0] for p in pts], [100 * p[1]['accuracy']['mean'] for p in pts],
                    yerr=[100 * p[1]['accuracy']['std'] for p in pts], marker='o', capsize=3,
                    label=_label(key))
    ax.axhline(100 * CHANCE, color='k', linestyle=':', label='chance (1/16)')
    ax.set_xscale('log')
    ax.set_xticks(trains, [str(t) for t in trains])
    ax.invert_xaxis()
    ax.set_xlabel('training set size (% of perturbations, dev + val)')
    ax.set_ylabel('test accuracy (%)')
    ax.set_ylim(0, 102)
    ax.set_title('Accuracy vs training size')
    ax.legend(fontsize=8, loc='lower left')
    fig.tight_layout()
    paths.append(out / 'training_size.png')
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    conf = results['confusion']
    pct = np.asarray(conf['percent'])
    names = results['dataset']['class_names']
    fig, ax = plt.subplots(figsize=(8, 7))
    im = ax.imshow(pct, cmap='viridis', vmin=0, vmax=100)
    for i in range(pct.shape[0]):
        for j in range(pct.shape[1]):
            if pct[i, j] >= 1.0:
                ax.text(j, i, f'{pct[i, j]:.0f}', ha='center', va='center', fontsize=7,
                        color='k' if pct[i, j] > 60 else 'w')
    ax.set_xticks(range(len(names)), names, rotation=90, fontsize=8)
    ax.set_yticks(range(len(names)), names, fontsize=8)
    ax.set_xlabel('predicted class')
    ax.set_ylabel('actual class')
    ax.set_title(f"Mean confusion (% of actual class), {_label(conf['feature'])}, "
                 f"{conf['train_pct']}% training")
    fig.colorbar(im, ax=ax, fraction=0.046)
    fig.tight_layout()
    paths.append(out / 'confusion.png')
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    return paths


def _top_confusions(results, k=6):
    pct = np.asarray(results['confusion']['percent'])
    names = results['dataset']['class_names']
    off = pct.copy()
    np.fill_diagonal(off, 0)
    order = np.argsort(off, axis=None)[::-1][:k]
    return [(names[i], names[j], float(off[i, j])) for i, j in zip(*np.unravel_index(order, off.shape))
            if off[i, j] > 0]


def paper_rows(results) -> list[dict]:
    """Each paper statement beside our number. ``holds`` is None when the cell was not run."""
    rows = []

    def add(setting, paper, ours, holds):
        rows.append({'setting': setting, 'paper': paper, 'ours': ours, 'holds': holds})

    for key, paper in (('raw:8', {60: 93.3, 3: 87.8}), ('sbhe:16', {60: 93.2, 3: 86.7})):
        for t, p in paper.items():
            a = _acc(results, key, t)
            add(f'{_label(key)}, {t}% training', f'{p:.1f}', _fmt(results, key, t),
                None if a is None else abs(a - p) <= 5.0)
    trains = sorted(results['settings']['training_sizes'], reverse=True)
    for key in ('raw:64', 'sbhe:1024', 'raw:32'):
        for t in trains:
            a = _acc(results, key, t)
            paper, ok = ('> 90', None if a is None else a > 90) if t == 1 else \
                ('≈ 100', None if a is None else a >= 97)
            add(f'{_label(key)}, {t}% training', paper, _fmt(results, key, t), ok)
    for t in trains:
        a = _acc(results, 'raw:4', t)
        add(f'{_label("raw:4")}, {t}% training', '< 60', _fmt(results, 'raw:4', t),
            None if a is None else a < 60)
    for t, paper, test in ((3, '> 80', lambda a: a > 80), (1, '≈ 70', lambda a: abs(a - 70) <= 7)):
        a = _acc(results, 'sbhe:16', t)
        add(f'{_label("sbhe:16")}, {t}% training', paper, _fmt(results, 'sbhe:16', t),
            None if a is None else test(a))
    names = results['dataset']['class_names']
    if 'volleyball' in names and 'basketball' in names:
        pct = np.asarray(results['confusion']['percent'])
        v, b = names.index('volleyball'), names.index('basketball')
        conf = results['confusion']
        add(f"volleyball ↔ basketball confusion, {_label(conf['feature'])}, {conf['train_pct']}%",
            '≈ 25', f'{pct[v, b]:.1f} (v→b), {pct[b, v]:.1f} (b→v)',
            bool(max(pct[v, b], pct[b, v]) >= 10))
    return rows


def claims(results) -> list[dict]:
    """The paper's qualitative claims, checked on our numbers."""
    out = []
    s = results['settings']
    for t in s['signal_train']:
        diffs = []
        for size in s['signal_sizes']:
            if size == 4096:
                continue
            c, r = _acc(results, signal_size_key(size, True), t), _acc(results, signal_size_key(size, False), t)
            if c is not None and r is not None:
                diffs.append((size, c - r))
        if diffs:
            out.append({'claim': f'compressed beats raw of the same size at every m < 4096 ({t}% training)',
                        'holds': all(d > 0 for _, d in diffs),
                        'evidence': ', '.join(f'm={m}: {d:+.1f}' for m, d in diffs)})
    for t in s['signal_train']:
        c, r = _acc(results, 'sbhe:16', t), _acc(results, 'raw:8', t)
        if c is not None and r is not None:
            out.append({'claim': f'compressed m=16 about as good as raw 8x8 (64 taxels), {t}% training '
                                 '(within 3 points)',
                        'holds': abs(c - r) <= 3.0, 'evidence': f'{c:.1f} vs {r:.1f}'})
    gaps = [(t, _acc(results, 'raw:64', t), _acc(results, 'sbhe:16', t)) for t in s['training_sizes']]
    gaps = [(t, a - b) for t, a, b in gaps if a is not None and b is not None]
    if len(gaps) >= 2:
        gaps.sort(reverse=True)
        out.append({'claim': 'gap raw 64x64 − compressed m=16 grows as training shrinks (paper: ≈7 → ≈15 points)',
                    'holds': gaps[-1][1] > gaps[0][1],
                    'evidence': ', '.join(f'{t}%: {g:.1f}' for t, g in gaps)})
    top = _top_confusions(results)
    if top:
        out.append({'claim': 'main confusions', 'holds': None,
                    'evidence': '; '.join(f'{a} → {b} {p:.1f}%' for a, b, p in top)})
    return out


def markdown(results: dict) -> str:
    s = results['settings']
    yes = {True: 'yes', False: '**no**', None: '–'}
    lines = ['# Reproduction of Hollis, Patterson & Trinkle (ICRA 2017)', '',
             f"{s['n_splits']} perturbation splits (seed {s['seed']}), SBHE seed = {s['phi_seed']} + "
             f"split, C grid 2^-5..2^15 step 2^{s['C_step_log2']} (early stop after "
             f"{s['patience']} worse), linear DAGSVM. Accuracy = test accuracy in %, mean ± std over "
             f"splits. Dataset: {results['dataset']['n_observations']} observations, "
             f"{results['dataset']['n_perturbations']} perturbations. Wall time "
             f"{results['wall_time_s']:.0f} s ({results['wall_time_note']}).", '',
             '## Paper vs ours', '',
             '"holds": a number within 5 points of the paper\'s; "≈ 100" means ≥ 97; "≈ 70" within 7; '
             'the confusion row holds if either direction is ≥ 10%.', '',
             '| setting | paper (%) | ours (%) | holds |', '|---|---|---|---|']
    for r in paper_rows(results):
        lines.append(f"| {r['setting']} | {r['paper']} | {r['ours']} | {yes[r['holds']]} |")
    lines += ['', '## Claims', '', '| claim | holds | evidence |', '|---|---|---|']
    for c in claims(results):
        lines.append(f"| {c['claim']} | {yes[c['holds']]} | {c['evidence']} |")
    lines += ['', '## Signal size (figure data)', '',
              '| signal size | ' + ' | '.join(f'compressed {t}% | raw {t}%' for t in s['signal_train']) + ' |',
              '|---' * (1 + 2 * len(s['signal_train'])) + '|']
    for size in s['signal_sizes']:
        cells = []
        for t in s['signal_train']:
            cells += [_fmt(results, signal_size_key(size, True), t), _fmt(results, signal_size_key(size, False), t)]
        lines.append(f'| {size} | ' + ' | '.join(cells) + ' |')
    trains = sorted(s['training_sizes'], reverse=True)
    lines += ['', '## Training size (figure data)', '',
              '| features | ' + ' | '.join(f'{t}%' for t in trains) + ' |', '|---' * (1 + len(trains)) + '|']
    for key in s['training_features']:
        lines.append(f'| {_label(key)} | ' + ' | '.join(_fmt(results, key, t) for t in trains) + ' |')
    lines += ['', '## Comparisons on the same splits', '',
              '| features | method | ' + ' | '.join(f'{t}%' for t in s['extra_train']) + ' |',
              '|---|---' + '|---' * len(s['extra_train']) + '|']
    for key in s['method_features']:
        for m in ('dagsvm',) + tuple(s['methods']):
            lines.append(f'| {_label(key)} | {m} | ' + ' | '.join(_fmt(results, key, t, m) for t in s['extra_train']) + ' |')
    for key in s['extra_features']:
        lines.append(f'| {_label(key)} | dagsvm | ' + ' | '.join(_fmt(results, key, t) for t in s['extra_train']) + ' |')
    if s['nostd_features']:
        lines += ['', '| features | ' + ' | '.join(f'dagsvm {t}% | nostd {t}%' for t in s['nostd_train']) + ' |',
                  '|---' + '|---|---' * len(s['nostd_train']) + '|']
        for key in s['nostd_features']:
            lines.append(f'| {_label(key)} | ' + ' | '.join(f'{_fmt(results, key, t)} | {_fmt(results, key, t, "nostd")}'
                                                       for t in s['nostd_train']) + ' |')
    lines += ['', 'Methods: dagsvm = linear DAGSVM (the paper); ovo = max-wins voting on the same pairwise '
              'SVMs; ovr = one-vs-rest LinearSVC (squared hinge, liblinear); rbf = RBF-kernel SVC '
              '(gamma = 1/d); nostd = DAGSVM without feature standardisation. Compressed kinds other '
              'than sbhe and block-averaging are not in the paper.', '']
    taxels = [(c['feature'], c['taxels_used']['mean']) for c in results['cells']
              if 'taxels_used' in c and c['method'] == 'dagsvm' and c['feature'].startswith('sbhe:')]
    if taxels:
        seen = {}
        for k, v in taxels:
            seen[k] = v
        lines += ['Taxels entering any measurement (mean over the splits\' Phi draws): ' +
                  ', '.join(f'{k}: {v:.0f}/4096' for k, v in sorted(seen.items(), key=lambda kv: -int(kv[0].split(':')[1]))), '']
    return '\n'.join(lines)


def write_outputs(results: dict, out) -> dict:
    """results.json, results.md and the three PNGs into ``out``. Returns {name: path}."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = dict(results)
    results['paper_comparison'] = paper_rows(results)
    results['claims'] = claims(results)
    paths = {p.stem: p for p in plot_figures(results, out)}
    paths['json'] = out / 'results.json'
    paths['json'].write_text(json.dumps(results, indent=1, sort_keys=True) + '\n', encoding='utf-8')
    paths['md'] = out / 'results.md'
    paths['md'].write_text(markdown(results), encoding='utf-8')
    return paths
