"""The sweep engine on Dask: a LocalCluster of 2 worker processes and an existing cluster give the
byte-identical results JSON of a serial run, with the scheduler and workers listening on
127.0.0.1 only."""
import json

import pytest

from tactile_experiments import chain_study as cs
from tactile_experiments.sweep import local_cluster

# worker processes start slowly on a loaded machine: more than the default 120 s per test
pytestmark = [pytest.mark.processes, pytest.mark.slow, pytest.mark.timeout(600)]


def _bytes(results) -> bytes:
    return json.dumps(results, indent=1, allow_nan=False).encode()


@pytest.fixture(scope='module')
def small(synth_small):
    data = cs.study_data(synth_small)
    cfg = cs.quick_study_config(bits=(3,), sigma_y=(0.01,), full_scales=('fit',))
    serial, run = cs.run_study(data, cfg, progress=False)
    assert run.executor == 'serial'
    return data, cfg, _bytes(serial)


def test_a_local_cluster_of_two_workers_gives_the_serial_bytes(small):
    data, cfg, want = small
    results, run = cs.run_study(data, cfg, workers=2, progress=False)
    assert run.executor == 'LocalCluster(2)' and run.n_workers == 2
    assert run.info['scheduler_address'].startswith('tcp://127.0.0.1:')
    assert run.info['http_link'] is None or run.info['http_link'].startswith('http://127.0.0.1:')
    assert _bytes(results) == want


def _listening() -> list:
    import psutil
    return sorted({c.laddr.ip for c in psutil.Process().net_connections('tcp')
                   if c.status == psutil.CONN_LISTEN})


def test_an_existing_cluster_gives_the_serial_bytes(small):
    from distributed import Client

    data, cfg, want = small
    with local_cluster(2) as cluster:
        # the scheduler (this process) and the workers listen on the loopback interface only
        assert _listening() == ['127.0.0.1']
        with Client(cluster) as client:
            assert set(map(tuple, client.run(_listening).values())) == {('127.0.0.1',)}
        results, run = cs.run_study(data, cfg, scheduler=cluster.scheduler_address,
                                    progress=False)
    assert run.executor == cluster.scheduler_address and run.n_workers == 2
    assert _bytes(results) == want
