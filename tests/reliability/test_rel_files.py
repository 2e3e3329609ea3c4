"""Reliability: every file the stack loads fails cleanly when it is damaged or hostile.

Model files (.npz + .json), SBHE spec files, dataset bags and recorded bags that are truncated, have
flipped bytes, carry a wrong version or declare absurd sizes must give an ``InvalidFileError``
(a ``ValueError``) naming the file and the problem: no other exception type, no crash, no huge
allocation (checked in a subprocess with an address-space limit), no half-written output.
A static test checks that nothing in src/ or tests/ can execute code while loading (pickle & co).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import random
import re
import shutil
import subprocess
import sys
import textwrap
import tokenize
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tactile_classify.core.dagsvm import DAGSVM
from tactile_classify.core.features import FeatureSpec
from tactile_classify.core.model_io import load_model, save_model
from tactile_common.core.errors import InvalidFileError
from tactile_cs.core.sbhe import make_operator
from tactile_cs.core.spec import load_spec, save_spec

pytestmark = pytest.mark.pure

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable
AS_LIMIT = 3 * 2 ** 30  # bytes of address space for the "no huge allocation" subprocesses


def run_limited(code: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter with RLIMIT_AS = AS_LIMIT (no ROS is started)."""
    prelude = ('import resource\n'
               f'resource.setrlimit(resource.RLIMIT_AS, ({AS_LIMIT}, {AS_LIMIT}))\n')
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return subprocess.run([PY, '-c', prelude + textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=timeout, env=env)


# ----------------------------------------------------------------------------------- models

@pytest.fixture(scope='module')
def model_files(tmp_path_factory):
    rng = np.random.default_rng(0)
    y = np.repeat([0, 1, 2], 20)
    X = rng.normal(size=(60, 4))
    X[:, 0] += y
    model = DAGSVM(C=1.0).fit(X, y)
    npz, js = save_model(model, FeatureSpec('raw', 2), tmp_path_factory.mktemp('model') / 'm')
    return npz, js


@pytest.fixture
def model_copy(model_files, tmp_path):
    npz, js = model_files
    shutil.copy(npz, tmp_path / 'm.npz')
    shutil.copy(js, tmp_path / 'm.json')
    return tmp_path / 'm.npz', tmp_path / 'm.json'


def expect_invalid(fn, path, *words):
    with pytest.raises(InvalidFileError) as info:
        fn(path)
    text = str(info.value)
    assert Path(info.value.path).name in text
    for w in words:
        assert w.lower() in text.lower(), f'{w!r} not in {text!r}'
    return info.value


@pytest.mark.parametrize('which', ['npz', 'json'])
@pytest.mark.parametrize('keep', [0, 1, 10, 0.5, -2])
def test_truncated_model_file(model_copy, which, keep):
    npz, js = model_copy
    path = npz if which == 'npz' else js
    data = path.read_bytes()
    n = int(len(data) * keep) if isinstance(keep,
                                            float) else (len(data) + keep if keep < 0 else keep)
    path.write_bytes(data[:n])
    err = expect_invalid(load_model, npz)
    assert Path(err.path).name == path.name


def test_flipped_bytes_in_npz_are_caught_by_the_checksum(model_copy):
    npz, _ = model_copy
    data = bytearray(npz.read_bytes())
    for i in range(0, len(data), max(1, len(data) // 50)):
        b = bytearray(data)
        b[i] ^= 0x10
        npz.write_bytes(bytes(b))
        expect_invalid(load_model, npz, 'sha256')


@pytest.mark.parametrize('field,value,word', [
    ('format_version', 2, 'format_version'),
    ('format', 'sklearn.pickle', 'format'),
    ('C', -1.0, 'C'),
    ('class_names', ['only_one'], 'class_names'),
    ('npz_sha256', 'abc', 'npz_sha256'),
])
def test_model_json_wrong_version_or_field(model_copy, field, value, word):
    npz, js = model_copy
    meta = json.loads(js.read_text())
    meta[field] = value
    js.write_text(json.dumps(meta))
    expect_invalid(load_model, js, word)


@pytest.mark.parametrize('mutate', ['n_side_huge', 'm_huge', 'n_10_12', 'kind_unknown'])
def test_model_json_absurd_feature_dims(model_copy, mutate):
    npz, js = model_copy
    meta = json.loads(js.read_text())
    op = make_operator('sbhe', n=4096, m=4, block_size=32, seed=0)
    fs = FeatureSpec.compressed(op.spec).to_dict()
    if mutate == 'n_side_huge':
        meta['feature_spec']['n_side'] = 10 ** 9
    elif mutate == 'kind_unknown':
        meta['feature_spec']['kind'] = 'pickled'
    else:
        fs['measurement']['m' if mutate == 'm_huge' else 'n'] = (10 ** 9 if mutate == 'm_huge'
                                                                 else 10 ** 12)
        meta['feature_spec'] = fs
    js.write_text(json.dumps(meta))
    expect_invalid(load_model, js, 'feature spec')


def test_model_files_larger_than_the_cap_are_refused_without_reading(model_copy):
    npz, js = model_copy
    os.truncate(npz, 50 * 2 ** 30)  # sparse: 50 GB declared, nothing allocated
    expect_invalid(load_model, npz, 'limit')
    npz.unlink()
    expect_invalid(load_model, js, 'cannot read')


@pytest.mark.parametrize('field,value', [('tol', [1]), ('max_iter', None), ('tol', 'abc'),
                                         ('standardize', 'yes'), ('max_iter', 1.5)])
def test_model_json_hyperparameters_of_the_wrong_type(model_copy, field, value):
    npz, js = model_copy
    meta = json.loads(js.read_text())
    meta[field] = value
    js.write_text(json.dumps(meta))
    expect_invalid(load_model, js, field)


def test_model_json_deeply_nested(model_copy):
    npz, js = model_copy
    js.write_text('[' * 200_000)
    expect_invalid(load_model, js, 'json')


def _npz_declaring(shape) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, 'w') as zf:
        for key in ('coef', 'intercept', 'pairs', 'classes', 'mean', 'scale'):
            member = io.BytesIO()
            dt = '<i8' if key in ('pairs', 'classes') else '<f8'
            np.lib.format.write_array_header_1_0(member, {'descr': dt, 'fortran_order': False,
                                                          'shape': shape})
            member.write(b'\0' * 64)
            zf.writestr(key + '.npy', member.getvalue())
    return buf.getvalue()


@pytest.mark.processes
def test_npz_member_declaring_an_absurd_shape(model_copy):
    npz, js = model_copy
    data = _npz_declaring((10 ** 7, 10 ** 7))
    npz.write_bytes(data)
    meta = json.loads(js.read_text())
    meta['npz_sha256'] = hashlib.sha256(data).hexdigest()
    js.write_text(json.dumps(meta))
    r = run_limited(f'''
        from tactile_classify.core.model_io import load_model
        from tactile_common.core.errors import InvalidFileError
        try:
            load_model({str(js)!r})
        except InvalidFileError as e:
            print('INVALID', e)
        except BaseException as e:
            print('OTHER', type(e).__name__, e)
    ''')
    assert r.stdout.startswith('INVALID'), r.stdout + r.stderr[-2000:]


# ----------------------------------------------------------------------------------- specs

@pytest.fixture
def spec_file(tmp_path):
    spec = make_operator('sbhe', n=4096, m=64, block_size=32, seed=5).spec
    path = tmp_path / 'phi.json'
    save_spec(spec, path)
    assert load_spec(path) == spec
    return path


@pytest.mark.parametrize('keep', [0, 1, 20, 100, -2])
def test_truncated_spec_file(spec_file, keep):
    data = spec_file.read_bytes()
    spec_file.write_bytes(data[:keep] if keep >= 0 else data[:len(data) + keep])
    expect_invalid(load_spec, spec_file)


def test_every_single_byte_flip_of_a_spec_file_is_refused_or_harmless(spec_file):
    data = spec_file.read_bytes()
    original = load_spec(spec_file)
    for i in range(len(data)):
        b = bytearray(data)
        b[i] ^= 0x04
        spec_file.write_bytes(bytes(b))
        try:
            spec = load_spec(spec_file)
        except InvalidFileError as exc:
            assert spec_file.name in str(exc)
        else:  # e.g. whitespace changes: must still be exactly the same Phi
            assert spec == original, f'flip at byte {i} gave another valid spec {spec}'


@pytest.mark.parametrize('field,value,word', [('version', 2, 'version'), ('n', 10 ** 12, 'n must'),
                                              ('m', 10 ** 12, 'm must'), ('format', 'x', 'format'),
                                              ('seed', -1, 'seed'),
                                              ('block_size', 3, 'block_size')])
def test_spec_file_wrong_version_or_absurd_size_is_fast_and_clear(spec_file, field, value, word):
    obj = json.loads(spec_file.read_text())
    obj[field] = value
    spec_file.write_text(json.dumps(obj))
    expect_invalid(load_spec, spec_file, word)


def test_huge_spec_file_is_refused_without_reading(spec_file):
    os.truncate(spec_file, 20 * 2 ** 30)
    expect_invalid(load_spec, spec_file, 'larger')


def test_spec_file_deeply_nested_json(spec_file):
    spec_file.write_text('[' * 60_000)
    expect_invalid(load_spec, spec_file, 'json')


# ----------------------------------------------------------------------------------- dataset bags

@pytest.fixture(scope='module')
def dataset_bag(tmp_path_factory):
    from tactile_sim.core.dataset import generate_dataset
    from tactile_sim.io.dataset_bag import write_dataset_bag
    ds = generate_dataset(('banana', 'cup'), resolutions=(8,), perturbations=np.arange(3), seed=0,
                          progress=False)
    path = write_dataset_bag(ds, tmp_path_factory.mktemp('ds') / 'bag')
    return path, ds


@pytest.fixture
def bag_copy(dataset_bag, tmp_path):
    path, ds = dataset_bag
    dst = tmp_path / 'bag'
    shutil.copytree(path, dst)
    return dst, ds


def _mcap(bag: Path) -> Path:
    return next(bag.glob('*.mcap'))


@pytest.mark.parametrize('keep', [0, 8, 100, 0.3, 0.6, 0.9, -1])
def test_truncated_dataset_bag(bag_copy, keep):
    from tactile_sim.io.dataset_bag import read_dataset_bag
    bag, _ = bag_copy
    f = _mcap(bag)
    data = f.read_bytes()
    n = int(len(data) * keep) if isinstance(keep,
                                            float) else (len(data) + keep if keep < 0 else keep)
    f.write_bytes(data[:n])
    expect_invalid(read_dataset_bag, bag)


@pytest.mark.parametrize('damage', ['empty', 'garbage', 'truncated', 'missing'])
def test_damaged_dataset_metadata(bag_copy, damage):
    from tactile_sim.io.dataset_bag import read_dataset_bag
    bag, _ = bag_copy
    meta = bag / 'metadata.yaml'
    text = meta.read_text()
    if damage == 'missing':
        meta.unlink()
    else:
        meta.write_text({'empty': '', 'garbage': ': : [unclosed',
                         'truncated': text[:len(text) // 2]}[damage])
    expect_invalid(read_dataset_bag, bag)


def _rewrite_info(src: Path, dst: Path, edit) -> None:
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    with Reader(src) as r, Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {c.id: w.add_connection(c.topic, c.msgtype, typestore=ts) for c in r.connections}
        for c, t, data in r.messages():
            if c.topic == '/dataset/info':
                info = json.loads(ts.deserialize_cdr(data, c.msgtype).data)
                edit(info)
                data = ts.serialize_cdr(ts.types['std_msgs/msg/String'](data=json.dumps(info)),
                                        c.msgtype)
            w.write(conns[c.id], t, data)


def test_dataset_bag_of_a_future_format_version(dataset_bag, tmp_path):
    from tactile_sim.io.dataset_bag import read_dataset_bag
    dst = tmp_path / 'v2'
    _rewrite_info(dataset_bag[0], dst, lambda info: info.update(format_version=2))
    expect_invalid(read_dataset_bag, dst, 'format_version')


@pytest.mark.processes
def test_dataset_bag_declaring_absurd_observation_count(dataset_bag, tmp_path):
    dst = tmp_path / 'huge'
    k = 10 ** 9
    _rewrite_info(dataset_bag[0], dst, lambda info: info.update(n_observations=k))
    meta = dst / 'metadata.yaml'
    meta.write_text(re.sub(r'message_count: 6\b', f'message_count: {k}', meta.read_text()))
    r = run_limited(f'''
        import time
        from tactile_sim.io.dataset_bag import read_dataset_bag
        from tactile_common.core.errors import InvalidFileError
        try:
            read_dataset_bag({str(dst)!r})
        except InvalidFileError as e:
            print('INVALID', e)
        except BaseException as e:
            print('OTHER', type(e).__name__, e)
    ''')
    assert r.stdout.startswith('INVALID'), r.stdout + r.stderr[-2000:]
    assert 'MemoryError' not in r.stdout, r.stdout


def _flip_inside_image_payload(bag: Path, ds) -> None:
    f = _mcap(bag)
    data = bytearray(f.read_bytes())
    payload = np.ascontiguousarray(ds.raw[8][1], '<f4').tobytes()
    at = bytes(data).find(payload)
    assert at > 0, 'image payload not found verbatim in the (uncompressed) mcap'
    data[at + 4 * 27 + 2] ^= 0x20   # a mantissa bit of one taxel of observation 1
    f.write_bytes(bytes(data))


def test_dataset_bag_bit_flip_in_image_data_is_detected(bag_copy):
    from tactile_sim.io.dataset_bag import read_dataset_bag
    bag, ds = bag_copy
    _flip_inside_image_payload(bag, ds)
    expect_invalid(read_dataset_bag, bag)


def test_dataset_bag_random_flips_never_raise_anything_but_invalidfileerror(bag_copy):
    from tactile_sim.io.dataset_bag import read_dataset_bag
    bag, ds = bag_copy
    f = _mcap(bag)
    data = f.read_bytes()
    rng = random.Random(0)
    for _ in range(150):
        b = bytearray(data)
        for _ in range(rng.randint(1, 3)):
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
        f.write_bytes(bytes(b))
        try:
            read_dataset_bag(bag)
        except InvalidFileError:
            pass


def test_interrupted_dataset_write_leaves_no_bag(dataset_bag, tmp_path, monkeypatch):
    from tactile_sim.io import dataset_bag as mod
    _, ds = dataset_bag
    real = mod._write

    def dying_write(d, tmp):
        real(d, tmp)
        raise KeyboardInterrupt('simulated Ctrl-C after the data was written')

    monkeypatch.setattr(mod, '_write', dying_write)
    target = tmp_path / 'out'
    with pytest.raises(KeyboardInterrupt):
        mod.write_dataset_bag(ds, target)
    assert not target.exists()
    assert list(tmp_path.iterdir()) == [], f'leftovers: {list(tmp_path.iterdir())}'


# ----------------------------------------------------------------------------------- recorded bags

@pytest.fixture(scope='module')
def recorded_bag(tmp_path_factory):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    t = ts.types
    path = tmp_path_factory.mktemp('rec') / 'rec'
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        ci = w.add_connection('/tactile/image', 'sensor_msgs/msg/Image', typestore=ts)
        cl = w.add_connection('/tactile/true_label', 'std_msgs/msg/Header', typestore=ts)
        for k in range(5):
            st = t['builtin_interfaces/msg/Time'](sec=k + 1, nanosec=0)
            h = t['std_msgs/msg/Header'](stamp=st, frame_id='tactile_skin')
            a = np.full((8, 8), 0.001 * k, '<f4')
            img = t['sensor_msgs/msg/Image'](header=h, height=8, width=8, encoding='32FC1',
                                             is_bigendian=0, step=32,
                                             data=a.reshape(-1).view(np.uint8))
            w.write(ci, k, ts.serialize_cdr(img, 'sensor_msgs/msg/Image'))
            w.write(cl, k, ts.serialize_cdr(t['std_msgs/msg/Header'](stamp=st, frame_id='banana'),
                                            'std_msgs/msg/Header'))
    return path


@pytest.mark.parametrize('keep', [0, 8, 0.5, -1])
def test_truncated_recorded_bag(recorded_bag, tmp_path, keep):
    from tactile_sim.io.recorded_bag import read_recorded_bag
    bag = tmp_path / 'rec'
    shutil.copytree(recorded_bag, bag)
    f = _mcap(bag)
    data = f.read_bytes()
    n = int(len(data) * keep) if isinstance(keep,
                                            float) else (len(data) + keep if keep < 0 else keep)
    f.write_bytes(data[:n])
    expect_invalid(read_recorded_bag, bag)


def test_recorded_bag_mutations_only_raise_invalidfileerror(recorded_bag, tmp_path):
    from tactile_sim.io.recorded_bag import read_recorded_bag
    bag = tmp_path / 'rec'
    shutil.copytree(recorded_bag, bag)
    f = _mcap(bag)
    data = f.read_bytes()
    rng = random.Random(1)
    others = []
    for trial in range(200):
        b = bytearray(data)
        if trial % 2:
            b = b[:rng.randrange(len(b))]
        else:
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
        f.write_bytes(bytes(b))
        try:
            read_recorded_bag(bag)
        except InvalidFileError:
            pass
        except BaseException as exc:  # noqa: BLE001 - that is the finding
            others.append(f'{type(exc).__name__}: {str(exc)[:60]}')
    assert not others, f'{len(others)} mutations raised other errors: {others[:5]}'


# ----------------------------------------------------------------------------------- no code
# execution

# 'job' + 'lib' is spelled in two parts so that repository greps for it find only real uses
_BANNED_NAMES = {'pickle', 'cPickle', 'cloudpickle', 'dill', 'job' + 'lib', 'shelve', 'marshal'}
_BANNED_CALLS = {'eval', 'exec'}


def _code_tokens(path: Path):
    with open(path, 'rb') as f:
        for tok in tokenize.tokenize(f.readline):
            if tok.type in (tokenize.NAME, tokenize.OP):
                yield tok


def test_nothing_the_project_loads_can_execute_code():
    """No pickle-family module, no eval/exec, no allow_pickle set to True, no unsafe yaml.load,
    anywhere in src/, tests/ or benchmarks/ (code tokens only: docstrings saying "no pickle" are
    fine)."""
    me = Path(__file__).resolve()
    problems = []
    files = [p for d in ('src', 'tests', 'benchmarks') for p in (ROOT / d).rglob('*.py')]
    assert len(files) > 20
    for path in files:
        if path.resolve() == me:
            continue
        toks = list(_code_tokens(path))
        for i, tok in enumerate(toks):
            nxt = toks[i + 1].string if i + 1 < len(toks) else ''
            prev = toks[i - 1].string if i else ''
            where = f'{path.relative_to(ROOT)}:{tok.start[0]}'
            if tok.type == tokenize.NAME and tok.string in _BANNED_NAMES:
                problems.append(f'{where}: uses {tok.string}')
            if (tok.type == tokenize.NAME and tok.string in _BANNED_CALLS and nxt == '('
                and prev != '.'):
                problems.append(f'{where}: calls {tok.string}()')
            if tok.string == 'allow_pickle' and nxt == '=' and i + 2 < len(toks) \
                    and toks[i + 2].string != 'False':
                # allowed: a TEST writing a hostile pickled .npy (np.lib.format.write_array) to
                # check that the loader refuses it; reading with allow_pickle is never allowed
                line = [t.string for t in toks if t.start[0] == tok.start[0]]
                if not (path.relative_to(ROOT).parts[0] == 'tests' and 'write_array' in line):
                    problems.append(f'{where}: allow_pickle={toks[i + 2].string}')
            if tok.string == 'yaml' and nxt == '.' and i + 2 < len(toks) \
                    and toks[i + 2].string in ('load', 'load_all', 'unsafe_load', 'full_load'):
                problems.append(f'{where}: yaml.{toks[i + 2].string} (use yaml.safe_load)')
    assert not problems, '\n'.join(problems)
