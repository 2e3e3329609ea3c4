"""The early-decision experiment end to end on a tiny configuration (built-in stand-in meshes)."""

import json

import pytest

from tactile_experiments.early import quick_config, run, summary_lines, write_outputs

pytestmark = [pytest.mark.pure, pytest.mark.slow]


def test_same_seeds_give_the_same_bytes_and_every_configuration_is_reported(tmp_path):
    cfg = quick_config()
    a = run(cfg, progress=False)
    b = run(quick_config(), progress=False)
    assert a['results_sha256'] == b['results_sha256']
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    assert a['operator']['prefix_rows_are_smaller_sbhe'] is True
    assert len(a['configs']) == len(cfg.press_ms) * len(cfg.modes) * len(cfg.m_values)
    for c in a['configs']:
        op = c['operating']
        assert 0 <= op['correct'] <= op['decided'] <= 1
        assert op['presses'] == a['split']['test_presses']
        assert 0 <= c['frames']['ece'] <= 1
        assert len(c['threshold_curve']) == len(cfg.thresholds)
    assert a['anytime']['levels'] == sorted(cfg.prefix_levels)
    assert len(summary_lines(a)) == len(a['configs'])
    paths = write_outputs(a, tmp_path)
    assert {'json', 'accuracy_vs_time', 'decision_times', 'tradeoff', 'reliability',
            'anytime'} <= set(paths)
    assert json.loads(paths['json'].read_text())['results_sha256'] == a['results_sha256']

