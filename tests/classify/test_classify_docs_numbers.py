"""The README's and docs/classification.md's result numbers are one run's: the generated blocks in
them must equal what report.py makes of the committed fixtures (trimmed results.json of the run
named inside them). After a new run: regenerate the fixtures and the blocks (docs/classification.md
says how)."""
import json
from pathlib import Path

import pytest

from tactile_experiments.report import (
    ABLATION_BEGIN,
    ABLATION_END,
    README_BEGIN,
    README_END,
    SIMULATION_ABLATIONS,
    ablation_markdown,
    summary_markdown,
)

pytestmark = pytest.mark.pure

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(__file__).resolve().parent / 'fixtures'


def _fixture(name):
    return json.loads((DATA / name).read_text(encoding='utf-8'))


@pytest.mark.parametrize('doc', ['README.md', 'docs/classification.md'])
def test_results_block_is_the_fixture_run(doc):
    text = (ROOT / doc).read_text(encoding='utf-8')
    assert README_BEGIN in text and README_END in text
    assert summary_markdown(_fixture('results_fixture.json')) in text


def test_ablation_block_is_the_fixture_runs():
    text = (ROOT / 'docs/classification.md').read_text(encoding='utf-8')
    assert ABLATION_BEGIN in text and ABLATION_END in text
    variants = {name: _fixture(f'results_fixture_{slug}.json')
                for name, slug in SIMULATION_ABLATIONS}
    assert ablation_markdown(_fixture('results_fixture.json'), variants) in text


def test_fixture_is_the_papers_protocol():
    res = _fixture('results_fixture.json')
    assert res['settings']['standardize'] is False and res['settings']['n_splits'] == 10
    assert res['dataset']['n_observations'] == 5760
