"""--chain on train and reproduce, and the sweep verbs' options: clear errors for bad values, the
chain recorded where the results are, and the default (ideal) path unchanged."""
import json

import pytest

from tactile_classify.cli import train as train_cli
from tactile_experiments.cli import chain_study as study_cli
from tactile_experiments.cli import design as design_cli
from tactile_experiments.cli import reproduce as reproduce_cli
from tactile_experiments.reproduce import quick_config, run

pytestmark = pytest.mark.pure


@pytest.fixture(scope='module')
def dataset_bag(synth_small, tmp_path_factory):
    from tactile_sim.io.dataset_bag import write_dataset_bag
    path = tmp_path_factory.mktemp('bags') / 'synth'
    write_dataset_bag(synth_small, path)
    return path


@pytest.mark.parametrize('main', [train_cli.main, reproduce_cli.main], ids=['train', 'reproduce'])
@pytest.mark.parametrize('chain,message', [
    ('bits=8', 'bits needs a full_scale'),
    ('bits=8,full_scale=0.64,noise=1', "unknown chain field 'noise'"),
    ('sigma_y=-0.1', "'sigma_y' = -0.1 is out of range"),
    ('sigma_y', 'is neither key=value fields'),
    ('bits=8,,full_scale=1', "chain item '' is not key=value"),
    ('missing_chain.yaml', 'cannot read chain file'),
])
def test_a_bad_chain_is_a_usage_error_naming_the_problem(main, chain, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(['--dataset', str(tmp_path / 'unused'), '--out', str(tmp_path / 'x'),
              '--chain', chain])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert 'argument --chain' in err and message in err


def test_train_refuses_a_chain_on_raw_features(tmp_path, capsys):
    with pytest.raises(SystemExit):
        train_cli.main(['--dataset', str(tmp_path), '--out', str(tmp_path / 'x'), '--features',
                        'raw', '--chain', 'sigma_y=0.001'])
    assert '--chain applies to compressed features' in capsys.readouterr().err


def test_train_through_a_chain_records_it_and_the_ideal_chain_changes_nothing(dataset_bag,
                                                                              tmp_path, capsys):
    from tactile_classify.core.model_io import load_model

    args = ['--dataset', str(dataset_bag), '--m', '16', '--c-step', '5']
    assert train_cli.main(args + ['--out', str(tmp_path / 'plain')]) == 0
    assert train_cli.main(args + ['--out', str(tmp_path / 'ideal'), '--chain', 'ideal']) == 0
    for suffix in ('.npz', '.json'):   # the same bytes as without --chain
        assert (tmp_path / f'plain{suffix}').read_bytes() == \
            (tmp_path / f'ideal{suffix}').read_bytes()
    chain_file = tmp_path / 'skin.yaml'
    chain_file.write_text('bits: 6\nfull_scale: 0.32\nsigma_y: 0.002\nseed: 4\n')
    assert train_cli.main(args + ['--out', str(tmp_path / 'adc'), '--chain', str(chain_file)]) == 0
    assert 'measured through the chain 6 bit +-0.32 N' in capsys.readouterr().out
    model, features = load_model(tmp_path / 'adc')
    # the model's measurement spec names the chain (a classifier refuses another one)
    from tactile_cs.core.chain import ChainSpec
    assert features.measurement.chain == ChainSpec(bits=6, full_scale=0.32, sigma_y=0.002, seed=4)
    assert model.training_['chain']['bits'] == 6
    assert model.training_['chain_fingerprint'].startswith('chain-')
    assert 0.0 <= model.training_['chain_clipped_fraction'] < 0.01
    plain, plain_features = load_model(tmp_path / 'plain')
    assert 'chain' not in plain.training_ and plain_features.measurement.chain is None
    assert plain_features.measurement.checksum == features.measurement.checksum


def test_reproduce_through_a_chain_and_the_default_without_one(synth_small):
    small = dict(signal_sizes=(4096, 16), signal_train=(60,), training_features=(),
                 training_sizes=(60,), confusion=('sbhe:16', 60), extra_features=(),
                 method_features=(), comparisons=False, n_splits=1)
    plain = run(synth_small, quick_config(**small), progress=False)
    assert 'chain' not in plain['settings']
    assert all('chain_clipped' not in r for r in plain['records'])
    chain = {'bits': 2, 'full_scale': 0.32}
    coarse = run(synth_small, quick_config(**small, chain=chain), progress=False)
    assert coarse['settings']['chain'] == chain
    acc = {r['feature']: r['accuracy'] for r in coarse['records']}
    base = {r['feature']: r['accuracy'] for r in plain['records']}
    assert acc['raw:64'] == base['raw:64']              # the taxels are read directly
    assert acc['sbhe:16'] < base['sbhe:16']             # two bits per measurement cost accuracy
    assert [r['chain_clipped'] for r in coarse['records'] if r['feature'] == 'sbhe:16'] == [0.0]
    from tactile_experiments.report import markdown
    assert 'measured through the skin measurement chain 2 bit +-0.32 N' in markdown(
        dict(coarse, paper_comparison=[], claims=[]))


@pytest.mark.parametrize('main,args,message', [
    (design_cli.main, ['--workers', '-1'], '--workers must be >= 0'),
    (design_cli.main, ['--scheduler', 'localhost:8786'], '--scheduler must be an address'),
    (design_cli.main, ['--kinds', 'sbhe,hadamard'], "unknown measurement kind(s) ['hadamard']"),
    (design_cli.main, ['--full-scale', 'max'], '--full-scale must be worst, fit or a number'),
    (design_cli.main, ['--bits', '4,x'], 'not a list of integers'),
    (study_cli.main, ['--sigma-y', '0.1,-1'], 'values must be finite and >= 0'),
    (study_cli.main, ['--full-scale', '0'], '--full-scale: 0 must be > 0 N'),
])
def test_sweep_verbs_refuse_bad_options(main, args, message, capsys):
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2 and message in capsys.readouterr().err


def test_sweep_verbs_refuse_bad_settings_before_simulating(tmp_path, capsys):
    assert design_cli.main(['--bits', '40', '--out', str(tmp_path), '--workers', '0']) == 2
    assert "'bits' = 40 is out of range" in capsys.readouterr().err
    assert design_cli.main(['--target-accuracy', '1.5', '--workers', '0']) == 2
    assert 'target_accuracy must be in (0, 1]' in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_the_design_verb_end_to_end(dataset_bag, tmp_path, capsys):
    out = tmp_path / 'design'
    assert design_cli.main(['--dataset', str(dataset_bag), '--quick', '--splits', '1',
                            '--workers', '0', '--target-accuracy', '0.5', '--quiet',
                            '--out', str(out)]) == 0
    printed = capsys.readouterr().out
    assert 'The fewest measurements x bits that keep >= 50 % accuracy at >= 1000 frames/s' \
        in printed
    res = json.loads((out / 'design.json').read_text())
    meta = json.loads((out / 'design_run.json').read_text())
    assert res['answer']['fewest'] is not None and meta['tasks'] == len(res['records'])
    assert 'wall_s' not in res and {'commit', 'date', 'loadavg', 'executor'} <= set(meta)
    assert (out / 'design.png').read_bytes()[:4] == b'\x89PNG'
    assert '## Answer' in (out / 'design.md').read_text()
