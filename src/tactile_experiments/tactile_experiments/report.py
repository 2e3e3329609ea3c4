"""Figures (PNG), the paper-vs-ours Markdown table and the claims check for a reproduce run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from tactile_experiments.reproduce import signal_size_key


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
    n_classes = len(results['dataset']['class_names'])  # chance = 1/M (16 for the paper)
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    s = results['settings']
    paths = []
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    sizes = list(s['signal_sizes'])
    for compressed, marker in ((True, 'o'), (False, 's')):
        for train, style in zip(s['signal_train'], ('-', '--'), strict=False):
            pts = [(size,
                    _cell(results, signal_size_key(size, compressed), train)) for size in sizes]
            pts = [(size, c) for size, c in pts if c is not None]
            x = [p[0] for p in pts]
            y = [100 * p[1]['accuracy']['mean'] for p in pts]
            e = [100 * p[1]['accuracy']['std'] for p in pts]
            ax.errorbar(x, y, yerr=e, marker=marker, linestyle=style, capsize=3,
                        label=f"{'compressed (SBHE)' if compressed else 'raw (coarser array)'}, "
                              f'{train}% training')
    ax.axhline(100 / n_classes, color='k', linestyle=':', label=f'chance (1/{n_classes})')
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
    ax.axhline(100 / n_classes, color='k', linestyle=':', label=f'chance (1/{n_classes})')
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
    return [(names[i], names[j], float(off[i, j]))
            for i, j in zip(*np.unravel_index(order, off.shape), strict=True)
            if off[i, j] > 0]


# Criteria: how each of the paper's statements is read as a test on our mean accuracy (percent).
# (text printed beside the verdict, test)
NEAR_100 = ('≈ 100 %: ≥ 99 %', lambda a: a >= 99.0)
OVER_90 = ('> 90 %', lambda a: a > 90.0)
UNDER_60 = ('< 60 %', lambda a: a < 60.0)
OVER_80 = ('> 80 %', lambda a: a > 80.0)
NEAR_70 = ('≈ 70 %: within 65–75 %', lambda a: 65.0 <= a <= 75.0)
OVER_85 = ('> 85 %', lambda a: a > 85.0)
POINTS = 5.0                      # a number the paper prints exactly: ours within ±5 points


def _within(p):
    return (f'{p:.1f} ± {POINTS:.0f}', lambda a: abs(a - p) <= POINTS)


# The paper's named confusions (Fig. confusion: compressed m = 64, 3 % training), direction
# (actual, predicted); 'both' = each direction separately. Criterion on the mean percent.
NAMED_CONFUSIONS = (
    ('volleyball', 'basketball', 'both', '≈ 25 %: each direction within 15–35 %',
     lambda a, b: 15.0 <= a <= 35.0 and 15.0 <= b <= 35.0),
    ('gravy_can', 'volleyball', 'both', '"a bit": ≥ 2 % in at least one direction',
     lambda a, b: max(a, b) >= 2.0),
    ('mustard_up', 'racquetball', 'both', '"a little": ≥ 1 % in at least one direction',
     lambda a, b: max(a, b) >= 1.0),
    ('cereal_box', 'cracker_box', 'one', '"of note": ≥ 1 %', lambda a, b: a >= 1.0),
    ('cereal_box', 'mustard_side', 'one', '"of note": ≥ 1 %', lambda a, b: a >= 1.0),
    ('jello_box', 'basketball', 'one', '"of note": ≥ 1 %', lambda a, b: a >= 1.0),
)
UNNAMED_CONFUSION = 3.0           # a confusion of ours the paper does not name, if ≥ this
MAX_UNNAMED = 8                   # listed one per row; the rest in one row


def paper_rows(results) -> list[dict]:
    """Each paper statement beside our number and the criterion it is judged by.
    ``holds`` is None when the cell was not run."""
    rows = []

    def add(setting, paper, criterion, ours, holds):
        rows.append({'setting': setting, 'paper': paper, 'criterion': criterion, 'ours': ours,
                     'holds': holds})

    def check(key, t, paper, crit):
        a = _acc(results, key, t)
        add(f'{_label(key)}, {t}% training', paper, crit[0], _fmt(results, key, t),
            None if a is None else bool(crit[1](a)))

    for key, paper in (('raw:8', {60: 93.3, 3: 87.8}), ('sbhe:16', {60: 93.2, 3: 86.7})):
        for t, p in paper.items():
            check(key, t, f'{p:.1f}', _within(p))
    trains = sorted(results['settings']['training_sizes'], reverse=True)
    for key in ('raw:64', 'sbhe:1024', 'raw:32'):
        for t in trains:
            check(key, t, '> 90' if t == 1 else '≈ 100', OVER_90 if t == 1 else NEAR_100)
    for t in trains:
        check('raw:4', t, '< 60', UNDER_60)
    check('sbhe:16', 3, '> 80', OVER_80)
    check('sbhe:16', 1, '≈ 70', NEAR_70)
    rows.extend(confusion_rows(results))
    return rows


def confusion_rows(results) -> list[dict]:
    """The paper's named confusions pair by pair, then ours that it does not name."""
    conf = results['confusion']
    pct = np.asarray(conf['percent'])
    names = list(results['dataset']['class_names'])
    where = f"{_label(conf['feature'])}, {conf['train_pct']}%"
    rows = []
    named = set()
    for a, b, kind, crit, test in NAMED_CONFUSIONS:
        if a not in names or b not in names:
            continue
        i, j = names.index(a), names.index(b)
        named |= {(i, j), (j, i)} if kind == 'both' else {(i, j)}
        ab, ba = float(pct[i, j]), float(pct[j, i])
        arrow = '↔' if kind == 'both' else '→'
        ours = f'{ab:.1f} ({a}→{b}), {ba:.1f} ({b}→{a})' if kind == 'both' else f'{ab:.1f}'
        rows.append({'setting': f'confusion {a} {arrow} {b}, {where}', 'paper': 'named',
                     'criterion': crit, 'ours': ours, 'holds': bool(test(ab, ba))})
    off = pct.copy()
    np.fill_diagonal(off, 0)
    if {'volleyball', 'basketball'} <= set(names):
        v, b = names.index('volleyball'), names.index('basketball')
        i, j = np.unravel_index(np.argmax(off), off.shape)
        rows.append({'setting': f'the greatest confusion is volleyball ↔ basketball, {where}',
                     'paper': 'greatest', 'criterion': 'the largest off-diagonal entry is one of '
                     'its two directions',
                     'ours': f'largest: {names[i]}→{names[j]} {off[i, j]:.1f}',
                     'holds': bool({int(i), int(j)} == {v, b})})
    unnamed = sorted(((float(off[i, j]), int(i), int(j))
                      for i, j in zip(*np.nonzero(off >= UNNAMED_CONFUSION), strict=True)
                      if (int(i), int(j)) not in named), reverse=True)
    for p, i, j in unnamed[:MAX_UNNAMED]:
        rows.append({'setting': f'confusion {names[i]} → {names[j]}, {where}',
                     'paper': '≈ 0 (not named)',
                     'criterion': f'unnamed cells ≈ 0: < {UNNAMED_CONFUSION:.0f} %',
                     'ours': f'{p:.1f}', 'holds': False})
    if len(unnamed) > MAX_UNNAMED:
        rows.append({'setting': f'{len(unnamed) - MAX_UNNAMED} more unnamed confusions ≥ '
                     f'{UNNAMED_CONFUSION:.0f} %, {where}', 'paper': '≈ 0 (not named)',
                     'criterion': f'unnamed cells ≈ 0: < {UNNAMED_CONFUSION:.0f} %',
                     'ours': ', '.join(f'{names[i]}→{names[j]} {p:.1f}' for p, i,
                                       j in unnamed[MAX_UNNAMED:]),
                     'holds': False})
    return rows


def claims(results) -> list[dict]:
    """The paper's qualitative claims, checked on our numbers; each carries its criterion."""
    out = []
    s = results['settings']
    for t in s['signal_train']:
        diffs = []
        for size in s['signal_sizes']:
            if size == 4096:
                continue
            c, r = _acc(results, signal_size_key(size, True),
                        t), _acc(results, signal_size_key(size, False), t)
            if c is not None and r is not None:
                diffs.append((size, c - r))
        if diffs:
            out.append({'claim': f'compressed beats raw of the same size at every m < 4096 ({t}% '
                                 'training)',
                        'criterion': 'compressed − raw > 0 at every m',
                        'holds': all(d > 0 for _, d in diffs),
                        'evidence': ', '.join(f'm={m}: {d:+.2f}' if abs(d) < 0.05
                                              else f'm={m}: {d:+.1f}'
                                              for m, d in diffs)})
    for t in s['signal_train']:
        r64, c16 = _acc(results, 'raw:8', t), _acc(results, 'sbhe:16', t)
        if r64 is not None and c16 is not None:
            out.append({'claim': f'raw 8x8 (64) and compressed m=16 both over 85 % ({t}% training)',
                        'criterion': '> 85 % each', 'holds': bool(r64 > 85 and c16 > 85),
                        'evidence': f'raw 8x8 {r64:.1f}, m=16 {c16:.1f}'})
            out.append({'claim': f'compressed m=16 reaches the level of raw 8x8 ({t}% training)',
                        'criterion': 'm=16 ≥ raw 8x8 − 3 points', 'holds': bool(c16 >= r64 - 3.0),
                        'evidence': f'{c16:.1f} vs {r64:.1f} ({c16 - r64:+.1f})'})
    gaps = [(t, _acc(results, 'raw:64', t),
             _acc(results, 'sbhe:16', t)) for t in s['training_sizes']]
    gaps = sorted(((t, a - b) for t, a, b in gaps if a is not None and b is not None), reverse=True)
    if len(gaps) >= 2 and gaps[0][0] == 60 and gaps[-1][0] == 1:
        g60, g1 = gaps[0][1], gaps[-1][1]
        out.append({'claim': 'gap raw 64x64 − compressed m=16 goes from ≈ 7 (60%) to ≈ 15 points '
                             '(1%)',
                    'criterion': '60%: 4–10 points; 1%: 12–18 points',
                    'holds': bool(4 <= g60 <= 10 and 12 <= g1 <= 18),
                    'evidence': ', '.join(f'{t}%: {g:.1f}' for t, g in gaps)})
    elif len(gaps) >= 2:
        out.append({'claim': 'gap raw 64x64 − compressed m=16 grows as training shrinks',
                    'criterion': 'gap at the smallest size > gap at the largest',
                    'holds': bool(gaps[-1][1] > gaps[0][1]),
                    'evidence': ', '.join(f'{t}%: {g:.1f}' for t, g in gaps)})
    top = _top_confusions(results)
    if top:
        out.append({'claim': 'main confusions (for reference)', 'criterion': '–', 'holds': None,
                    'evidence': '; '.join(f'{a} → {b} {p:.1f}%' for a, b, p in top)})
    return out


def grid_edge_rows(results) -> list[dict]:
    """Cells where a chosen C is the smallest or largest C of its grid, in some splits."""
    rows = []
    for c in results['cells']:
        if c.get('best_C_on_edge'):
            rows.append({'feature': c['feature'], 'train_pct': c['train_pct'],
                         'method': c['method'],
                         'low': int(c.get('edge_low', 0)), 'high': int(c.get('edge_high', 0)),
                         'low_saturated': int(c.get('edge_low_saturated', 0)),
                         'n': c['accuracy']['n'], 'best_C': c['best_C']})
    return rows


def markdown(results: dict) -> str:
    s = results['settings']
    yes = {True: 'holds', False: '**differs**', None: '–'}
    grid = s['C_grid']
    lines = ['# Reproduction of Hollis, Patterson & Trinkle (ICRA 2017)', '',
             f"{s['n_splits']} perturbation splits (seed {s['seed']}), SBHE seed = {s['phi_seed']} "
             f"+ split, linear DAGSVM (pairwise soft-margin SVMs solved by libsvm), features "
             + ('standardised (ablation run)' if s['standardize']
                else 'as measured, not standardised (the paper)') + '; '
             f"C grid 2^{int(np.log2(grid[0]))}..2^{int(np.log2(grid[-1]))} step "
             f"2^{s['C_step_log2']} (ascending; early stop after {s['patience']} consecutive worse "
             "validation scores; ties to the smaller C). Accuracy = test accuracy in %, mean ± "
             f"std over splits. Dataset: {results['dataset']['n_observations']} observations, "
             f"{results['dataset']['n_perturbations']} perturbations. Experiments: "
             f"{results['wall_time_s']:.0f} s wall ({results['wall_time_note']}).", '']
    if s.get('chain'):
        from tactile_cs.core.chain import ChainSpec
        chain = ChainSpec.from_dict(s['chain'])
        lines += [f'Compressed features measured through the skin measurement chain '
                  f'{chain.describe()} ({chain.fingerprint}; chain seed = {chain.seed} + split); '
                  'raw and block-averaged features read the taxels directly.', '']
    lines += ['## Paper vs ours', '',
             'Each verdict is judged by the criterion beside it (a number the paper prints '
             f'exactly: ours within ±{POINTS:.0f} points).', '',
             '| setting | paper (%) | criterion | ours (%) | verdict |', '|---|---|---|---|---|']
    for r in paper_rows(results):
        lines.append(f"| {r['setting']} | {r['paper']} | {r['criterion']} | {r['ours']} | "
                     f"{yes[r['holds']]} |")
    lines += ['', '## Claims', '', '| claim | criterion | verdict | evidence |',
              '|---|---|---|---|']
    for c in claims(results):
        lines.append(f"| {c['claim']} | {c['criterion']} | {yes[c['holds']]} | {c['evidence']} |")
    lines += ['', '## Signal size (figure data)', '',
              '| signal size | ' + ' | '.join(f'compressed {t}% | raw {t}%'
                                              for t in s['signal_train']) + ' |',
              '|---' * (1 + 2 * len(s['signal_train'])) + '|']
    for size in s['signal_sizes']:
        cells = []
        for t in s['signal_train']:
            cells += [_fmt(results, signal_size_key(size, True), t),
                      _fmt(results, signal_size_key(size, False), t)]
        lines.append(f'| {size} | ' + ' | '.join(cells) + ' |')
    trains = sorted(s['training_sizes'], reverse=True)
    lines += ['', '## Training size (figure data)', '',
              '| features | ' + ' | '.join(f'{t}%' for t in trains) + ' |',
              '|---' * (1 + len(trains)) + '|']
    for key in s['training_features']:
        lines.append(f'| {_label(key)} | ' + ' | '.join(_fmt(results, key,
                                                             t) for t in trains) + ' |')
    lines += ['', '## Comparisons on the same splits', '',
              '| features | method | ' + ' | '.join(f'{t}%' for t in s['extra_train']) + ' |',
              '|---|---' + '|---' * len(s['extra_train']) + '|']
    compared = s.get('comparisons', True)      # results.json files before the option ran them all
    methods = tuple(m for m in s['methods'] if compared or m == 'ovo')
    for key in s['method_features']:
        for m in ('dagsvm',) + methods:
            lines.append(f'| {_label(key)} | {m} | '
                         + ' | '.join(_fmt(results, key, t, m) for t in s['extra_train']) + ' |')
    for key in s['extra_features']:
        lines.append(f'| {_label(key)} | dagsvm | '
                     + ' | '.join(_fmt(results, key, t) for t in s['extra_train']) + ' |')
    if not compared:
        lines += ['', 'The one-vs-rest and RBF-kernel classifiers and the standardisation ablation '
                  'are not in this run (`tactile reproduce --comparisons` adds them).']
    if s.get('std_cells') and compared:
        lines += ['', '## Ablation: per-feature standardisation', '',
                  'dagsvm = the paper\'s protocol (features as measured); std = the same DAGSVM on '
                  'features standardised with training-set mean and std (the project\'s old '
                  'default).', '',
                  '| features | training | dagsvm | std | std − dagsvm |', '|---|---|---|---|---|']
        for key, t in s['std_cells']:
            a, b = _acc(results, key, t), _acc(results, key, t, 'std')
            diff = '–' if a is None or b is None else f'{b - a:+.1f}'
            lines.append(f'| {_label(key)} | {t}% | {_fmt(results, key, t)} | '
                         f'{_fmt(results, key, t, "std")} | {diff} |')
    edges = grid_edge_rows(results)
    lines += ['', '## C on the edge of the grid', '']
    if edges:
        lines += ['Cells where the chosen C is the smallest or the largest of its grid, in some '
                  'splits. "saturated": the smallest C lies below the saturation point of every '
                  'pair (all dual variables at the bound C, `dagsvm.saturation_C`), where the DAG '
                  'decision is the same for every smaller C, so a wider grid could not choose '
                  'differently. Unsaturated low or any high edge would mean the grid is too '
                  'narrow.', '',
                  '| features | training | method | low edge (saturated) | high edge | splits |',
                  '|---|---|---|---|---|---|']
        for e in edges:
            lines.append(f"| {_label(e['feature'])} | {e['train_pct']}% | {e['method']} | "
                         f"{e['low']} ({e['low_saturated']}) | {e['high']} | {e['n']} |")
    else:
        lines.append('None: no chosen C is the smallest or largest of its grid.')
    lines += ['', 'Methods: dagsvm = linear DAGSVM (the paper); ovo = max-wins voting on the same '
                  'pairwise '
              'SVMs; ovr = one-vs-rest LinearSVC (squared hinge, liblinear, standardised '
              'features); rbf = RBF-kernel SVC (gamma = 1/d, standardised features); std = DAGSVM '
              'on standardised features. Compressed kinds other than sbhe and block-averaging are '
              'not in the paper.', '']
    taxels = [(c['feature'], c['taxels_used']['mean']) for c in results['cells']
              if 'taxels_used' in c and c['method'] == 'dagsvm'
              and c['feature'].startswith('sbhe:')]
    if taxels:
        seen = {}
        for k, v in taxels:
            seen[k] = v
        lines += ['Taxels entering any measurement (mean over the splits\' Phi draws): ' +
                  ', '.join(f'{k}: {v:.0f}/4096'
                            for k, v in sorted(seen.items(),
                                               key=lambda kv: -int(kv[0].split(':')[1]))), '']
    st = results.get('stage_seconds')
    if st:
        lines += ['## Time per stage', '', '| stage | seconds |', '|---|---|']
        if 'dataset_seconds' in results:
            lines.append(f"| simulation / dataset load | {results['dataset_seconds']:.1f} |")
        for k, v in st.items():
            lines.append(f'| {k} | {v:.1f} |')
        if 'figures_seconds' in results:
            lines.append(f"| figures + tables | {results['figures_seconds']:.1f} |")
        lines += [f"| experiments, wall | {results['wall_time_s']:.1f} |", '',
                  results.get('stage_note', ''), '']
    return '\n'.join(lines)


def write_json(results: dict, out) -> Path:
    path = Path(out) / 'results.json'
    path.write_text(json.dumps(results, indent=1, sort_keys=True) + '\n', encoding='utf-8')
    return path


def write_outputs(results: dict, out) -> dict:
    """results.json, results.md and the three PNGs into ``out``. Returns {name: path}."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    # in place: the caller's dict carries the verdicts too (reproduce resaves it with timings)
    results['paper_comparison'] = paper_rows(results)
    results['claims'] = claims(results)
    results['grid_edges'] = grid_edge_rows(results)
    paths = {p.stem: p for p in plot_figures(results, out)}
    paths['json'] = write_json(results, out)
    paths['md'] = out / 'results.md'
    paths['md'].write_text(markdown(results), encoding='utf-8')
    return paths


# ------------------------------------------------------------------ README / docs summary
README_BEGIN = '<!-- results:begin (generated by tactile_experiments.report.summary_markdown) -->'
README_END = '<!-- results:end -->'


def summary_markdown(results: dict) -> str:
    """The README's results block: every paper statement with criterion, ours and verdict, the
    claims, and where the run came from. Generated, so README numbers are one run's numbers."""
    yes = {True: 'holds', False: '**differs**', None: '–'}
    meta = results.get('run', {})
    lines = [README_BEGIN, '',
             f"One run of `{meta.get('command', 'reproduce')}` ({results['settings']['n_splits']} "
             f"splits; commit {meta.get('commit', '?')}; {results['wall_time_s']:.0f} s of "
             f"experiments, load average {meta.get('loadavg', '?')}); mean ± std % over splits. "
             'Verdicts use the criterion beside them.', '',
             '| paper says | criterion | ours | verdict |', '|---|---|---|---|']
    for r in paper_rows(results):
        if r['paper'].startswith('≈ 0'):
            continue                      # our unnamed confusions: listed below
        lines.append(f"| {r['setting']}: {r['paper']} | {r['criterion']} | {r['ours']} | "
                     f"{yes[r['holds']]} |")
    for c in claims(results):
        if c['holds'] is None:
            continue
        lines.append(f"| {c['claim']} | {c['criterion']} | {c['evidence']} | {yes[c['holds']]} |")
    unnamed = [r for r in paper_rows(results) if r['paper'].startswith('≈ 0')]
    if unnamed:
        lines += ['', 'Confusions of ours the paper does not name (it says unlabelled cells are '
                  '≈ 0): ' + '; '.join(f"{r['setting'].split(',')[0].removeprefix('confusion ')} "
                                       f"{r['ours']}" for r in unnamed) + '.']
    lines += ['', README_END]
    return '\n'.join(lines)


def trim_results(results: dict) -> dict:
    """The part of results.json the summaries read (a small fixture for tests)."""
    keep = ('settings', 'dataset', 'confusion', 'wall_time_s', 'wall_time_note', 'stage_seconds',
            'dataset_seconds', 'figures_seconds', 'run', 'stage_note')
    out = {k: results[k] for k in keep if k in results}
    out['dataset'] = {k: v for k, v in results['dataset'].items() if k != 'meta'}
    out['confusion'] = {k: v for k, v in results['confusion'].items() if k != 'counts'}
    out['cells'] = [{k: c[k] for k in ('feature', 'train_pct', 'method', 'accuracy', 'best_C',
                                       'best_C_on_edge', 'edge_low', 'edge_high',
                                       'edge_low_saturated', 'signal_size', 'feature_name')
                     if k in c} for c in results['cells']]
    return out


# The simulation ablations of the open question (docs/classification.md), as (column name, slug):
# docs/reproduction/results_<slug>.md and tests/classify/fixtures/results_fixture_<slug>.json
SIMULATION_ABLATIONS = (
    ('taxel R = 2 mm', 'taxel2mm'),          # reproduce --taxel-radius-mm 2
    ('solid cans', 'solid_cans'),            # reproduce --catalogue .../icra17_solid_cans.yaml
    ('other can sizes', 'other_can_sizes'),  # reproduce --catalogue .../icra17_other_can_sizes.yaml
    ('press depth ∝ pitch', 'depth_scaled'),  # reproduce --press-depth-scaled
)

ABLATION_BEGIN = ('<!-- ablation:begin (generated by tactile_experiments.report.ablation_markdown) '
                  '-->')
ABLATION_END = '<!-- ablation:end -->'


def ablation_markdown(base: dict, variants: dict) -> str:
    """The paper's statements under the default reading (``base``) and each simulation ablation
    (``variants``: {name: results}); a verdict changes where the reading matters."""
    yes = {True: 'holds', False: '**differs**', None: '–'}
    def keyed(res):
        items = [r for r in paper_rows(res) if not r['paper'].startswith('≈ 0')] + [
            {'setting': c['claim'], 'ours': c['evidence'], 'holds': c['holds'],
             'criterion': c['criterion']} for c in claims(res) if c['holds'] is not None]
        return {(r['setting'], r['criterion']): r for r in items}

    rows = {name: keyed(res) for name, res in (('default', base), *variants.items())}
    order = list(rows['default'])
    names = list(rows)
    lines = [ABLATION_BEGIN, '',
             '| statement | criterion | ' + ' | '.join(names) + ' |',
             '|---|---|' + '---|' * len(names)]
    for key in order:
        cells = []
        for name in names:
            r = rows[name].get(key)
            cells.append('not run' if r is None else f"{r['ours']} ({yes[r['holds']]})")
        lines.append(f'| {key[0]} | {key[1]} | ' + ' | '.join(cells) + ' |')
    counts = {name: sum(1 for s in order if rows[name].get(s, {}).get('holds') is True)
              for name in names}
    lines += ['', 'Statements that '
                  'hold: ' + ', '.join(f'{n} {counts[n]} of {len(order)}' for n in names)
              + '.', '', ABLATION_END]
    return '\n'.join(lines)


def replace_block(text: str, block: str, begin: str, end: str) -> str:
    """Replace the generated block between the ``begin`` and ``end`` marker lines of ``text``."""
    i, j = text.find(begin.split(' (')[0]), text.find(end)
    if i < 0 or j < 0:
        raise ValueError(f'markers {begin!r} / {end!r} not found')
    return text[:i] + block + text[j + len(end):]
