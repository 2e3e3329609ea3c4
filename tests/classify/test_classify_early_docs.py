"""docs/classification.md's early-decision numbers are the committed run's (docs/early/)."""

import json
from pathlib import Path

import pytest

from tactile_experiments.early import DOCS_BEGIN, DOCS_END, markdown

pytestmark = pytest.mark.pure

ROOT = Path(__file__).resolve().parents[2]


def test_results_block_is_the_committed_run():
    results = json.loads((ROOT / 'docs/early/early.json').read_text(encoding='utf-8'))
    text = (ROOT / 'docs/classification.md').read_text(encoding='utf-8')
    assert DOCS_BEGIN in text and DOCS_END in text
    assert markdown(results) in text


def test_committed_run_is_the_issue_operating_point():
    r = json.loads((ROOT / 'docs/early/early.json').read_text(encoding='utf-8'))
    s = r['settings']
    assert s['rate_hz'] == 1000.0 and s['press_ms'][0] == 100.0 and 64 in s['m_values']
    assert s['objects'] is None and s['perturbations'] is None and s['noise_sigma'] == 0.001
    assert 'ycb' in r['run']['mesh_dir'] and not r['run']['commit'].endswith('-dirty')
    assert r['split']['test_presses'] == 2304
