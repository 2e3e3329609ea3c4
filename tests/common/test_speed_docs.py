"""The README's speed table is generated from the committed benchmark results, and stays so."""
import importlib.util
import json
from pathlib import Path

import pytest

pytestmark = pytest.mark.pure

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope='module')
def speed_docs():
    spec = importlib.util.spec_from_file_location('update_speed_docs',
                                                  ROOT / 'scripts' / 'update_speed_docs.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_readme_speed_table_matches_the_committed_results(speed_docs):
    text = (ROOT / 'README.md').read_text()
    assert speed_docs.updated(text) == text, 'run: .venv/bin/python scripts/update_speed_docs.py'


def test_each_committed_results_file_keeps_one_or_two_runs_with_commit_date_and_load():
    for path in (ROOT / 'benchmarks' / 'results').glob('*.json'):
        runs = json.loads(path.read_text())['runs']
        assert 1 <= len(runs) <= 2, path
        for r in runs:
            assert r['commit'] and r['date'] and len(r['loadavg_before']) == 3, path


def _run(results, **extra):
    return dict({'commit': 'abc123', 'date': '2026-12-25T06:00:00+00:00',
                 'loadavg_before': [0.3, 0.2, 0.1], 'loadavg_after': [0.6, 0.3, 0.1],
                 'results': results}, **extra)


def test_a_row_quotes_both_runs_with_their_commit_and_load(speed_docs, tmp_path):
    runs = [_run({'by_m': {'64': {'predict_us': 4.2, 'gemv_floor_us': 1.1}}}),
            _run({'by_m': {'64': {'predict_us': 5.3, 'gemv_floor_us': 1.4}}},
                 loadavg_before=[0.9, 0.5, 0.2])]
    (tmp_path / 'bench_classifier.json').write_text(json.dumps({'runs': runs}))
    table = speed_docs.render(tmp_path)
    row = next(line for line in table.splitlines() if 'DAGSVM.predict' in line)
    assert '**4.20 / 5.30 µs**' in row and '1.10 / 1.40 µs' in row
    assert 'abc123, 2026-12-25, load 0.3 → 0.6 / 0.9 → 0.6' in row


def test_a_missing_results_file_names_the_command_that_makes_it(speed_docs, tmp_path):
    table = speed_docs.render(tmp_path)
    assert ('| node_cost | | not measured on this commit | | `benchmarks/bench_node_cost.py '
            '--seconds 20 --out benchmarks/results/node_cost.json` |') in table


def test_node_cost_and_skins_rows(speed_docs, tmp_path):
    summary = {'compressor': {'current': {'median_us': 88.4, 'science_us': 21.0}},
               'simulator': {'current': {'median_us': 70.1, 'science_us': None}}}
    (tmp_path / 'node_cost.json').write_text(json.dumps({'runs': [_run({'summary': summary})]}))
    skins = {'skins_meeting_goal': {'processes': 2}, 'runs': [
        {'k': 1, 'mode': 'processes', 'target_rate_hz': 1000.0, 'rate_per_skin_hz': [999.6],
         'unlabelled': 0, 'missing_truth': 0, 'simulator_overrun_slots': None,
         'latency_p99_ms': 3.21},
        {'k': 4, 'mode': 'processes', 'target_rate_hz': 1000.0,
         'rate_per_skin_hz': [700.0, 640.0, 655.0, 690.0],
         'unlabelled': 812, 'missing_truth': 30, 'simulator_overrun_slots': 9000,
         'latency_p99_ms': 950.0}]}
    (tmp_path / 'bench_skins.json').write_text(json.dumps({'runs': [_run(skins)]}))
    table = speed_docs.render(tmp_path)
    assert 'own process: compressor | ≤ 100 µs | **88 µs** (science of the frame 21.0 µs)' in table
    assert 'own process: simulator | ≤ 100 µs | **70 µs** (no science' in table
    row = next(line for line in table.splitlines() if 'one process per node' in line)
    assert ('k = 1: 1000 Hz, 0 unlabelled, 0 truths missing, p99 3.2 ms; '
            'k = 4: 640 Hz, 812 unlabelled, 30 truths missing, 9000 slots skipped') in row
    assert 'skins meeting the goal: **2**' in row


def test_text_without_the_markers_is_refused(speed_docs):
    with pytest.raises(ValueError, match='speed markers are missing'):
        speed_docs.updated('# a README without the block\n')
