"""docs/compressed_sensing.md quotes the committed chain-study and design runs: its generated
blocks are what chain_docs makes of docs/reproduction/{chain_study,design}/*.json. After a new run:
``python -m tactile_experiments.chain_docs docs/compressed_sensing.md
docs/reproduction/chain_study docs/reproduction/design``."""
from pathlib import Path

import pytest

from tactile_experiments import chain_docs

pytestmark = pytest.mark.pure

ROOT = Path(__file__).resolve().parents[2]
RUNS = ROOT / 'docs' / 'reproduction'


def test_the_chain_pages_blocks_are_the_committed_runs():
    text = (ROOT / 'docs' / 'compressed_sensing.md').read_text(encoding='utf-8')
    for (begin, end), block in chain_docs.blocks(RUNS / 'chain_study', RUNS / 'design').items():
        assert begin in text and end in text
        assert block in text


def test_the_committed_runs_are_the_papers_classes_and_protocol():
    import json
    study = json.loads((RUNS / 'chain_study' / 'chain_study.json').read_text())
    design = json.loads((RUNS / 'design' / 'design.json').read_text())
    for res in (study, design):
        assert len(res['dataset']['class_names']) == 16
        assert res['dataset']['n_observations'] == 5760
        assert res['settings']['train_pct'] == 60
    assert sorted(study['settings']['m_values']) == [16, 64, 256]
    assert {r['split'] for r in study['records']} == set(range(study['settings']['n_splits']))
