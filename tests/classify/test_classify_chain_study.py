"""The chain study and the design sweep on a small synthetic dataset: the ideal chain reproduces
reproduce's compressed cells, the sweep answers the design question, the Pareto front is the
non-dominated set, and the sweep engine's serial path is deterministic."""
import json

import numpy as np
import pytest

from tactile_experiments import chain_study as cs
from tactile_experiments import design
from tactile_experiments.reproduce import quick_config, run
from tactile_experiments.sweep import canonical_json, run_sweep

pytestmark = pytest.mark.pure


@pytest.fixture(scope='module')
def data(synth_small):
    return cs.study_data(synth_small)


@pytest.mark.slow
def test_the_ideal_chain_gives_reproduces_compressed_cells(synth_small, data):
    cfg = quick_config(signal_sizes=(4096, 16), signal_train=(60, 9), training_features=(),
                       confusion=('sbhe:16', 60), extra_features=(), method_features=(),
                       comparisons=False, workers=1)
    ref = {(r['split'], r['train_pct']): r for r in run(synth_small, cfg, progress=False)['records']
           if r['feature'] == 'sbhe:16' and r['method'] == 'dagsvm'}
    for split in range(cfg.n_splits):
        task = cs.make_task(m=16, split=split, C_step_log2=cfg.C_step_log2,
                            patience=cfg.patience)
        rec = cs.evaluate_task(task, data)
        want = ref[(split, 60)]
        assert (rec['accuracy'], rec['best_C']) == (want['accuracy'], want['best_C'])
        assert rec['phi'] == want['fingerprint'] and rec['clipped_test'] == 0.0


def test_coarse_adc_bits_cost_accuracy_and_saturation_is_counted(data):
    kw = dict(m=16, split=0, C_step_log2=5, patience=1)
    ideal = cs.evaluate_task(cs.make_task(**kw), data)
    fine = cs.evaluate_task(cs.make_task(bits=12, full_scale='worst', **kw), data)
    sign = cs.evaluate_task(cs.make_task(bits=1, full_scale='worst', **kw), data)
    assert abs(fine['accuracy'] - ideal['accuracy']) <= 0.02
    assert sign['accuracy'] < ideal['accuracy'] - 0.1
    assert fine['lsb_N'] == pytest.approx(2 * fine['full_scale_N'] / 2 ** 12)
    # a full scale below the largest sums saturates some measurements, and says so
    tight = cs.evaluate_task(cs.make_task(bits=8, full_scale=0.01, **kw), data)
    assert tight['clipped_test'] > 0.01 and tight['clipped_train'] > 0.01
    fitted = cs.evaluate_task(cs.make_task(bits=8, full_scale='fit', **kw), data)
    assert fitted['clipped_train'] == 0.0 and fitted['full_scale_N'] < fine['full_scale_N']


@pytest.mark.slow
def test_study_results_and_findings(data, tmp_path):
    cfg = cs.quick_study_config(bits=(12,), sigma_y=(1e-4,))
    results, sweep = cs.run_study(data, cfg, progress=False)
    assert len(results['records']) == len(cs.study_tasks(cfg)) == 1 * (1 + 1 + 1) * 2
    assert sweep.executor == 'serial' and len(sweep.task_seconds) == len(results['records'])
    f = results['findings'][0]
    assert f['m'] == 16 and f['bits_reached']['worst']['bits'] in (12, None)
    assert f['sigma_y_reached'] in (None, 1e-4)
    paths = cs.plot_study(results, tmp_path)
    assert all(p.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' for p in paths)
    md = cs.study_markdown(results)
    assert '| bits | m=16 worst |' in md and 'float (ideal)' in md
    again = cs.assemble(cfg, results['dataset'], results['records'])
    assert canonical_json(again) == canonical_json(results)


def test_the_pareto_front_is_the_non_dominated_set():
    pts = [(4, 0.6), (8, 0.8), (8, 0.7), (16, 0.79), (32, 0.95), (2, 0.5), (64, 0.95)]
    front = design.pareto(pts)
    assert [pts[i] for i in front] == [(2, 0.5), (4, 0.6), (8, 0.8), (32, 0.95)]
    for i, (c, a) in enumerate(pts):
        dominated = any(c2 <= c and a2 >= a and (c2, a2) != (c, a) for c2, a2 in pts)
        assert (i in front) == (not dominated) or (c, a) == (64, 0.95)


def test_read_out_frame_time_and_wire_rate():
    cfg = design.DesignConfig(channels=(1, 4), rates_hz=(1e5,), target_frame_hz=1000.0)
    rows = design.hardware_rows(64, 6, cfg)
    one, four = rows
    assert one['frame_time_s'] == pytest.approx(64 / 1e5)
    assert four['frame_time_s'] == pytest.approx(16 / 1e5)
    assert one['bytes_per_frame'] == 48 and one['bytes_per_s_max'] == pytest.approx(48 * 1e5 / 64)
    assert one['meets_target_rate'] and four['meets_target_rate']
    slow = design.hardware_rows(256, 8, design.DesignConfig(channels=(1,), rates_hz=(1e5,)))[0]
    assert not slow['meets_target_rate']                 # 256 / 1e5 s = 2.56 ms per frame


@pytest.mark.slow
def test_a_small_design_sweep_answers_the_design_question(data, tmp_path):
    cfg = design.quick_design_config(target_accuracy=0.5)
    results, _ = design.run_design(data, cfg, progress=False)
    rows = results['configurations']
    assert len(rows) == 1 * 2 * 2 * 1 and len(results['records']) == 4
    a = results['answer']['fewest']
    ok = [r for r in rows if r['meets_target_accuracy'] and r['meets_target_rate']]
    assert a is not None and a['bits_per_frame'] == min(r['bits_per_frame'] for r in ok)
    # m = 32 at 2e4 /s on one channel is 1.6 ms per frame: not a 1 kHz frame
    r32 = next(r for r in rows if r['m'] == 32)
    assert {(h['channels'], h['rate_hz']): h['meets_target_rate'] for h in r32['hardware']} == \
        {(1, 2e4): False, (1, 1e5): True, (2, 2e4): True, (2, 1e5): True}
    assert r32['cheapest_at_target'] == next(h for h in r32['hardware']
                                             if (h['channels'], h['rate_hz']) == (2, 2e4))
    text = design.answer_text(results)
    assert f"m = {a['m']} x {a['bits']} bits" in text and 'frames/s' in text
    md = design.design_markdown(results)
    assert '## Pareto front: accuracy vs wire bytes/s' in md and '## Every setting' in md
    assert design.plot_design(results, tmp_path)[0].read_bytes()[:4] == b'\x89PNG'
    json.dumps(results, allow_nan=False)


def _square(task, context):
    return {'value': task['x'] ** 2 + context['offset'], 'seeded': float(
        np.random.default_rng(task['x']).standard_normal())}


def test_the_serial_engine_keeps_task_order_and_refuses_duplicates():
    tasks = [{'x': x} for x in (3, 1, 2)]
    out = run_sweep(_square, tasks, {'offset': 10}, progress=False)
    assert [r['value'] for r in out.results] == [19, 11, 14]
    assert out.results == run_sweep(_square, tasks[::-1], {'offset': 10},
                                    progress=False).results[::-1]
    with pytest.raises(ValueError, match='same parameters'):
        run_sweep(_square, [{'x': 1}, {'x': 1}], {'offset': 0}, progress=False)
    with pytest.raises(ValueError, match='workers must be'):
        run_sweep(_square, tasks, {'offset': 0}, workers=-1, progress=False)
    with pytest.raises(ValueError, match='scheduler must be'):
        run_sweep(_square, tasks, {'offset': 0}, scheduler='localhost', progress=False)


def _shared_or_fail(task, context):
    if task['x'] in context['fail']:
        raise RuntimeError(f"task {task['x']} failed")
    return {'value': task['x'], 'same_context': context['ids'] == id(context)}


def test_threads_keep_task_order_share_the_context_and_raise_the_first_error_in_task_order():
    tasks = [{'x': x} for x in (5, 1, 4, 2, 3)]
    context = {'fail': ()}
    context['ids'] = id(context)
    out = run_sweep(_shared_or_fail, tasks, context, workers=2, processes=False, progress=False)
    assert out.executor == 'threads(2)' and out.n_workers == 2
    assert [r['value'] for r in out.results] == [5, 1, 4, 2, 3]
    assert all(r['same_context'] for r in out.results)     # shared, not a copy per worker
    assert out.results == run_sweep(_shared_or_fail, tasks, context, progress=False).results
    context['fail'] = (2, 4)
    with pytest.raises(RuntimeError, match='task 4 failed'):
        run_sweep(_shared_or_fail, tasks, context, workers=2, processes=False, progress=False)
