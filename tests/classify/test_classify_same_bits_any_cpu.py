"""``generate`` and ``train`` give the same bits for any worker count, BLAS thread count and BLAS
kernel (OPENBLAS_CORETYPE stands in for another CPU: SSE against AVX2/FMA kernels)."""
import json
import os
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.processes, pytest.mark.slow]

SETUPS = ({'workers': '1', 'OPENBLAS_NUM_THREADS': '1', 'OPENBLAS_CORETYPE': 'Prescott'},
          {'workers': '2', 'OPENBLAS_NUM_THREADS': '2', 'OPENBLAS_CORETYPE': 'Haswell'})

_DIGEST = r'''
import hashlib, json, sys
from tactile_classify.core.model_io import load_model
from tactile_sim.io.dataset_bag import read_dataset_bag
ds = read_dataset_bag(sys.argv[1])
model, spec = load_model(sys.argv[2])
data = hashlib.sha256(b''.join(ds.raw[n].tobytes() for n in sorted(ds.raw))).hexdigest()
coef = hashlib.sha256(model.coef_.tobytes() + model.intercept_.tobytes()).hexdigest()
print(json.dumps({'dataset': data, 'model': coef, 'C': float(model.C)}))
'''


def _tactile(*args, env):
    cmd = [sys.executable, '-m', 'tactile_tools.cli.main', *args]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f'{args[0]} failed:\n{done.stderr[-3000:]}'


def test_generate_and_train_give_the_same_bits_on_any_blas_and_worker_count(tmp_path):
    seen = []
    for i, setup in enumerate(SETUPS):
        env = dict(os.environ, **{k: v for k, v in setup.items() if k != 'workers'})
        bag, stem = tmp_path / f'data{i}', tmp_path / f'model{i}'
        _tactile('generate', '--objects', 'banana', 'drill', 'cereal_box', 'basketball',
                 '--resolutions', '64', '--out',
                 str(bag), '--workers', setup['workers'], '--figure', 'none', '--quiet', env=env)
        _tactile('train', '--dataset', str(bag), '--out', str(stem), '--kind', 'gaussian',
                 '--m', '16', '--c-step', '3', env=env)
        out = subprocess.run([sys.executable, '-c', _DIGEST, str(bag), str(stem)], env=env,
                             check=True, capture_output=True, text=True, timeout=120).stdout
        seen.append(json.loads(out.strip().splitlines()[-1]))
    assert seen[0] == seen[1], seen
    # the model files themselves, apart from the dataset path they record
    first = (tmp_path / 'model0.json').read_text().replace(str(tmp_path / 'data0'), 'DATA')
    second = (tmp_path / 'model1.json').read_text().replace(str(tmp_path / 'data1'), 'DATA')
    assert first == second
