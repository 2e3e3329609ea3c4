"""report.py's criteria: each verdict strict and printed beside its criterion; the paper's named
confusions pair by pair; C on the grid edge reported."""
import numpy as np
import pytest

from tactile_experiments.report import claims, grid_edge_rows, markdown, paper_rows
from tactile_experiments.reproduce import Config
from tactile_sim.core.objects import CLASS_NAMES

pytestmark = pytest.mark.pure


def fake_results(acc: dict, confusion: dict | None = None, edges=()):
    """A results dict with the given mean accuracies {(feature, train): percent}."""
    from dataclasses import asdict
    settings = asdict(Config())
    settings['C_grid'] = (2.0 ** np.arange(-5, 26, 2)).tolist()
    cells = []
    for (key, train), a in acc.items():
        cells.append({'feature': key, 'train_pct': train, 'method': 'dagsvm',
                      'accuracy': {'mean': a / 100, 'std': 0.0, 'n': 10},
                      'best_C': [2.0 ** -5] * 10,
                      'best_C_on_edge': 10 if (key, train) in edges else 0,
                      'edge_low': 10 if (key, train) in edges else 0, 'edge_high': 0,
                      'edge_low_saturated': 9 if (key, train) in edges else 0})
    M = len(CLASS_NAMES)
    pct = np.eye(M) * 100.0
    for (a, b), v in (confusion or {}).items():
        i, j = CLASS_NAMES.index(a), CLASS_NAMES.index(b)
        pct[i, j] = v
        pct[i, i] -= v
    return {'settings': settings, 'cells': cells,
            'dataset': {'class_names': list(CLASS_NAMES), 'n_observations': 5760,
                        'n_perturbations': 360},
            'confusion': {'feature': 'sbhe:64', 'train_pct': 3, 'percent': pct.tolist()},
            'wall_time_s': 1.0, 'wall_time_note': 'test'}


def _row(rows, setting_start):
    hits = [r for r in rows if r['setting'].startswith(setting_start)]
    assert len(hits) == 1, (setting_start, [r['setting'] for r in rows])
    return hits[0]


def test_near_100_means_at_least_99():
    """"≈ 100" holds only at >= 99 % (98 % fails)."""
    rows = paper_rows(fake_results({('raw:64', 60): 98.0, ('sbhe:1024', 60): 99.0}))
    r = _row(rows, 'raw 64x64 (4096), 60%')
    assert r['holds'] is False and r['criterion'] == '≈ 100 %: ≥ 99 %'
    assert _row(rows, 'sbhe m=1024, 60%')['holds'] is True


def test_volleyball_basketball_needs_each_direction_in_15_to_35():
    """"≈ 25 %" needs both directions in 15-35 % (one at 12 % fails)."""
    rows = paper_rows(fake_results({}, {('volleyball', 'basketball'): 12.0,
                                        ('basketball', 'volleyball'): 30.0}))
    r = _row(rows, 'confusion volleyball ↔ basketball')
    assert r['holds'] is False and '15–35 %' in r['criterion']
    rows = paper_rows(fake_results({}, {('volleyball', 'basketball'): 20.0,
                                        ('basketball', 'volleyball'): 30.0}))
    assert _row(rows, 'confusion volleyball ↔ basketball')['holds'] is True


def test_named_confusions_pair_by_pair():
    conf = {('volleyball', 'basketball'): 25.0, ('basketball', 'volleyball'): 25.0,
            ('gravy_can', 'volleyball'): 2.5, ('cereal_box', 'cracker_box'): 4.0,
            ('jello_box', 'basketball'): 2.0, ('tuna_can', 'volleyball'): 8.0}
    rows = paper_rows(fake_results({}, conf))
    assert _row(rows, 'confusion gravy_can ↔ volleyball')['holds'] is True
    assert _row(rows, 'confusion mustard_up ↔ racquetball')['holds'] is False
    assert _row(rows, 'confusion cereal_box → cracker_box')['holds'] is True
    assert _row(rows, 'confusion cereal_box → mustard_side')['holds'] is False
    assert _row(rows, 'confusion jello_box → basketball')['holds'] is True
    assert _row(rows, 'the greatest confusion')['holds'] is True
    unnamed = _row(rows, 'confusion tuna_can → volleyball')          # ours, not the paper's
    assert unnamed['holds'] is False and unnamed['paper'].startswith('≈ 0')


def test_every_verdict_prints_its_criterion():
    res = fake_results({('raw:64', 60): 99.5, ('raw:64', 1): 95.0, ('sbhe:16', 60): 92.0,
                        ('sbhe:16', 1): 64.9, ('raw:8', 60): 96.0, ('raw:4', 60): 81.0},
                       {('volleyball', 'basketball'): 25.0}, edges={('raw:4', 60)})
    rows = paper_rows(res)
    assert all(r['criterion'] for r in rows)
    assert _row(rows, 'sbhe m=16, 1%')['holds'] is False              # 64.9 is not within 65–75
    assert _row(rows, 'raw 8x8 (64), 60%')['holds'] is True            # 96.0 within 93.3 ± 5
    md = markdown(res)
    assert '| raw 64x64 (4096), 1% training | > 90 | > 90 % | 95.0 ± 0.0 | holds |' in md
    assert all(c['criterion'] for c in claims(res))
    assert grid_edge_rows(res)[0]['feature'] == 'raw:4' and '## C on the edge of the grid' in md
    assert '| raw 4x4 (16) | 60% | dagsvm | 10 (9) | 0 | 10 |' in md


def test_gap_claim_uses_the_papers_numbers():
    ok = fake_results({('raw:64', 60): 100.0, ('sbhe:16', 60): 93.0, ('raw:64', 1): 95.0,
                       ('sbhe:16', 1): 80.0})
    gap = [c for c in claims(ok) if c['claim'].startswith('gap')][0]
    assert gap['holds'] is True and '4–10' in gap['criterion']
    grows_too_little = fake_results({('raw:64', 60): 100.0, ('sbhe:16', 60): 93.0,
                                     ('raw:64', 1): 95.0, ('sbhe:16', 1): 86.0})
    assert [c for c in claims(grows_too_little)
            if c['claim'].startswith('gap')][0]['holds'] is False
