"""``tactile reproduce`` on the sweep engine: two threads (the default), a LocalCluster of 2 worker
processes (``--processes``) and an existing cluster (``--scheduler``) write the results.json of a
serial run (``--workers 0``), timing aside."""
import json

import pytest

from tactile_experiments.cli import reproduce as reproduce_cli
from tactile_experiments.reproduce import computed_results
from tactile_experiments.sweep import canonical_json, local_cluster

# worker processes start slowly on a loaded machine: more than the default 120 s per test
pytestmark = [pytest.mark.processes, pytest.mark.slow, pytest.mark.timeout(600)]


def _reproduce(bag, out, *executor) -> dict:
    assert reproduce_cli.main(['--dataset', str(bag), '--out', str(out), '--quick', '--quiet',
                               *executor]) == 0
    return json.loads((out / 'results.json').read_text(encoding='utf-8'))


def _computed_bytes(results) -> bytes:
    # the timing (and the executor, command and load) differ between any two runs; the
    # comparison is of everything else (reproduce.computed_results names exactly what it drops)
    return canonical_json(computed_results(results)).encode()


@pytest.fixture(scope='module')
def serial(synth_small, tmp_path_factory):
    from tactile_sim.io.dataset_bag import write_dataset_bag

    root = tmp_path_factory.mktemp('reproduce_dask')
    bag = root / 'synth'
    write_dataset_bag(synth_small, bag)
    results = _reproduce(bag, root / 'serial', '--workers', '0')
    assert results['executor'] == {'executor': 'serial', 'n_workers': 1}
    return bag, _computed_bytes(results)


def test_two_threads_give_the_serial_results(serial, tmp_path):
    bag, want = serial
    results = _reproduce(bag, tmp_path, '--workers', '2')
    assert results['executor'] == {'executor': 'threads(2)', 'n_workers': 2}
    assert _computed_bytes(results) == want


def test_a_local_cluster_of_two_workers_gives_the_serial_results(serial, tmp_path):
    bag, want = serial
    results = _reproduce(bag, tmp_path, '--workers', '2', '--processes')
    assert results['executor'] == {'executor': 'LocalCluster(2)', 'n_workers': 2}
    assert 'workers' not in results['settings']
    assert _computed_bytes(results) == want


def test_scheduler_runs_on_an_existing_cluster_with_the_serial_results(serial, tmp_path):
    bag, want = serial
    with local_cluster(2) as cluster:
        results = _reproduce(bag, tmp_path, '--scheduler', cluster.scheduler_address)
    assert results['executor'] == {'executor': cluster.scheduler_address, 'n_workers': 2}
    assert _computed_bytes(results) == want
