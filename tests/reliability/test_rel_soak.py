"""Reliability: a short soak through the in-process graph (benchmarks/soak.py).

1,000 frames at a rate every CI machine sustains (100 Hz) through simulator -> compressor ->
classifier on one executor: every frame gets exactly one label, none is duplicated or orphaned,
and resident memory grows by less than 25 KiB per frame (lenient: the long run in
benchmarks/soak.py checks < 10 %).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

SOAK = Path(__file__).resolve().parents[2] / 'benchmarks' / 'soak.py'
OBJECTS = ['banana', 'cracker_box', 'tuna_can']


def _load_soak():
    sys.path.insert(0, str(SOAK.parent))       # the benchmarks import their benchlib
    spec = importlib.util.spec_from_file_location('tactile_soak', SOAK)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.timeout(300)
@pytest.mark.slow
def test_short_soak_has_no_drops_and_bounded_memory(tmp_path):
    soak = _load_soak()
    model = soak.train_model(tmp_path / 'model', OBJECTS, 64, 0, 11)
    frames = 1000
    r = soak.run_soak(frames, 100.0, model_path=model, objects=OBJECTS, poses_per_object=5,
                      report_every=250, log=lambda text: None, timeout_s=120.0)
    assert r['frames_published'] == frames
    assert r['frames'] == frames, f"{frames - r['frames']} frames' truths never arrived: {r}"
    assert r['dropped'] == 0 and r['duplicates'] == 0 and r['orphans'] == 0, r
    assert r['compressor']['dropped'] == 0 and r['classifier']['dropped'] == 0, r
    assert r['accuracy'] > 1.0 / len(OBJECTS), r
    assert r['rss_growth_mb'] < frames * 25 / 1024, \
        f"VmRSS grew {r['rss_growth_mb']:.1f} MiB: {r['rss_samples']}"
    assert len(r['rss_samples']) >= 4   # start, every 250 frames, end


@pytest.mark.pure
def test_soak_tally_counts_drops_duplicates_and_orphans():
    """The benchmark's own bookkeeping, on hand-made records (so a broken tally cannot hide
    drops)."""
    soak = _load_soak()
    from tactile_classify.nodes.label_monitor import LabelRecord

    class FakeMonitor:
        records = {1: LabelRecord('a', [('a', 0)]), 2: LabelRecord('b', []),
                   3: LabelRecord('c', [('x', 0), ('c', 1)]), 4: LabelRecord(None, [('a', 0)]),
                   int(5e9): LabelRecord('a', [('a', 0)])}

    tally = soak.Tally(FakeMonitor, horizon_ns=int(1e9))
    tally.prune()
    assert sorted(FakeMonitor.records) == [int(5e9)]   # only settled frames are folded
    tally.prune(final=True)
    d = tally.as_dict()
    assert (d['frames'], d['labelled'], d['dropped'], d['duplicates'], d['orphans'],
            d['correct']) == \
        (4, 3, 1, 1, 1, 2)
