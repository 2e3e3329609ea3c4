"""``reproduce --quick`` end to end, determinism, and the ``train`` CLI on dataset bags."""
import json

import numpy as np
import pytest

from tactile_experiments.report import write_outputs
from tactile_experiments.reproduce import TRAIN_SETTINGS, plan, quick_config, run

pytestmark = pytest.mark.pure

PNG = b'\x89PNG\r\n\x1a\n'


@pytest.fixture(scope='module')
def quick_results(synth_small):
    return run(synth_small, quick_config(), progress=False)


def _numbers(results):
    return [(r['feature'], r['train_pct'], r['method'], r['split'], r['accuracy'], r['best_C'],
             r.get('confusion')) for r in results['records']]


def test_outputs(quick_results, tmp_path):
    paths = write_outputs(quick_results, tmp_path)
    for name in ('signal_size', 'training_size', 'confusion'):
        data = (tmp_path / f'{name}.png').read_bytes()
        assert data[:8] == PNG and len(data) > 5000
    res = json.loads((tmp_path / 'results.json').read_text())
    for key in ('settings', 'seeds', 'dataset', 'software', 'cells', 'records', 'confusion',
                'wall_time_s', 'paper_comparison', 'claims'):
        assert key in res
    assert res['wall_time_s'] > 0
    planned = {(k, t, m) for k, trains in plan(quick_config()).items()
               for t, ms in trains.items() for m in ms}
    assert {(c['feature'], c['train_pct'], c['method']) for c in res['cells']} == planned
    for c in res['cells']:
        assert 0.0 <= c['accuracy']['mean'] <= 1.0 and c['accuracy']['n'] == 2
        assert 0.0 <= c['accuracy']['std'] <= 1.0
    pct = np.asarray(res['confusion']['percent'])
    assert pct.shape == (16, 16)
    np.testing.assert_allclose(pct.sum(1), 100.0)
    md = (tmp_path / 'results.md').read_text()
    assert '| setting | paper (%) | criterion | ours (%) | verdict |' in md
    assert '93.3' in md and '86.7' in md and 'volleyball' in md
    assert '## Ablation: per-feature standardisation' in md and '## Time per stage' in md
    assert set(res['stage_seconds']) >= {'features', 'gram', 'search', 'final', 'test'}
    assert res['settings']['standardize'] is False and 'grid_edges' in res
    assert set(paths) >= {'json', 'md'}


def test_split_sizes_in_records(quick_results):
    n_perts = 40
    for r in quick_results['records']:
        dev_f, val_f = TRAIN_SETTINGS[r['train_pct']]
        assert r['n_dev'] == 16 * max(1, int(np.floor(dev_f * n_perts + 0.5)))
        assert r['n_dev'] + r['n_val'] + r['n_test'] == 640


def test_sanity_of_numbers(quick_results):
    cells = {(c['feature'], c['train_pct'],
              c['method']): c['accuracy']['mean'] for c in quick_results['cells']}
    assert cells[('raw:64', 60, 'dagsvm')] > 0.5  # well above chance (1/16) on synthetic shapes
    assert cells[('raw:4', 60, 'dagsvm')] < cells[('raw:64', 60, 'dagsvm')]


def test_deterministic(synth_small, quick_results):
    again = run(synth_small, quick_config(), progress=False)
    assert _numbers(again) == _numbers(quick_results)


def test_rejects_dataset_without_perturbations(synth_small):
    class Bad:
        labels = synth_small.labels
        perturbation = -np.ones(len(synth_small.labels), dtype=np.int64)
        class_names = synth_small.class_names
    with pytest.raises(ValueError, match='perturbation'):
        run(Bad(), quick_config(), progress=False)


@pytest.fixture(scope='module')
def dataset_bag(synth_small, tmp_path_factory):
    from tactile_sim.io.dataset_bag import write_dataset_bag
    path = tmp_path_factory.mktemp('bags') / 'synth'
    write_dataset_bag(synth_small, path)
    return path


def test_train_cli_and_reproduce_cli(dataset_bag, synth_small, tmp_path, capsys):
    from tactile_classify.cli import train as train_cli
    from tactile_classify.core.features import make_features
    from tactile_classify.core.model_io import load_model
    from tactile_experiments.cli import reproduce as reproduce_cli

    stem = tmp_path / 'model'
    assert train_cli.main(['--dataset', str(dataset_bag), '--out', str(stem), '--m', '16',
                           '--c-step', '5']) == 0
    model, spec = load_model(stem)
    assert spec.kind == 'compressed' and spec.dim == 16
    assert model.score(make_features(synth_small, spec), synth_small.labels) > 0.5
    first = stem.with_suffix('.npz').read_bytes()
    assert train_cli.main(['--dataset', str(dataset_bag), '--out', str(tmp_path / 'again'), '--m',
                           '16', '--c-step', '5']) == 0
    assert (tmp_path / 'again.npz').read_bytes() == first     # same seed -> same model bytes
    assert model.training_['split_by'] == 'perturbation'
    out = tmp_path / 'res'
    assert reproduce_cli.main(['--dataset', str(dataset_bag), '--out', str(out), '--quick',
                               '--splits', '1', '--quiet']) == 0
    assert (out / 'results.md').exists() and (out / 'confusion.png').read_bytes()[:8] == PNG
    assert train_cli.main(['--dataset', str(tmp_path / 'nope'), '--out', str(stem)]) == 2
    assert 'error' in capsys.readouterr().err


def test_train_cli_on_recorded_bag(synth_small, tmp_path):
    """A bag recorded from the live graph (/tactile/image + /tactile/true_label, matched by
    stamp)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from tactile_classify.cli import train as train_cli
    from tactile_classify.core.model_io import load_model

    ts = get_typestore(Stores.ROS2_JAZZY)
    t = ts.types
    bag = tmp_path / 'rec'
    pick = np.flatnonzero(synth_small.labels < 4)
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        ci = w.add_connection('/tactile/image', 'sensor_msgs/msg/Image', typestore=ts)
        cl = w.add_connection('/tactile/true_label', 'std_msgs/msg/Header', typestore=ts)
        for n, k in enumerate(pick):
            st = t['builtin_interfaces/msg/Time'](sec=n + 1, nanosec=0)
            img = synth_small.raw[64][k].astype('<f4')
            msg = t['sensor_msgs/msg/Image'](
                header=t['std_msgs/msg/Header'](stamp=st, frame_id='tactile_skin'), height=64,
                width=64,
                encoding='32FC1', is_bigendian=0, step=256, data=img.reshape(-1).view(np.uint8))
            w.write(ci, n, ts.serialize_cdr(msg, 'sensor_msgs/msg/Image'))
            label = t['std_msgs/msg/Header'](stamp=st,
                                             frame_id=synth_small.class_names[synth_small.labels[k]])
            w.write(cl, n, ts.serialize_cdr(label, 'std_msgs/msg/Header'))
    stem = tmp_path / 'rec_model'
    assert train_cli.main(['--dataset', str(bag), '--out', str(stem), '--m', '16', '--c-step',
                           '5']) == 0
    model, spec = load_model(stem)
    assert model.classes_.tolist() == [0, 1, 2, 3] and spec.dim == 16
    assert (model.training_['bag_kind'] == 'recorded'
            and model.training_['split_by'] == 'observation')
    assert model.class_names_[:4] == synth_small.class_names[:4]


def test_comparisons_are_opt_in_and_leave_the_default_cells_unchanged(synth_small, quick_results,
                                                                     tmp_path):
    """Without ``comparisons`` no ovr / rbf / std cell is planned, and every other cell is the
    same number as in the run with them (each cell depends only on its own split and features)."""
    default = run(synth_small, quick_config(comparisons=False), progress=False)
    methods = {r['method'] for r in default['records']}
    assert methods == {'dagsvm', 'ovo'}
    assert {r['method'] for r in quick_results['records']} == {'dagsvm', 'ovo', 'ovr', 'rbf', 'std'}
    both = [n for n in _numbers(quick_results) if n[2] in methods]
    assert _numbers(default) == both
    write_outputs(default, tmp_path)
    md = (tmp_path / 'results.md').read_text()
    assert '## Ablation: per-feature standardisation' not in md and '| ovr |' not in md
    assert '`tactile reproduce --comparisons` adds them' in md
