"""Reliability: Hypothesis fuzzing of every parser on the message and file boundary.

Property for each: either a valid result or ``ValueError`` (``InvalidFileError``, ``MessageError``
are subclasses) -- never another exception type, never a hang.

Profiles (own names, applied per test, so other test modules' Hypothesis settings are untouched):
``HYPOTHESIS_PROFILE=ci`` (default: few examples, derandomized so CI is reproducible) or ``dev``
(many examples, random): ``HYPOTHESIS_PROFILE=dev .venv/bin/python -m pytest
tests/reliability/test_rel_fuzz.py``.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sensor_msgs.msg import Image

from tactile_classify.core.dagsvm import DAGSVM
from tactile_classify.core.features import FeatureSpec
from tactile_classify.core.model_io import load_model, save_model
from tactile_common.core.errors import InvalidFileError
from tactile_common.ros.conversions import MessageError, image_to_array
from tactile_cs.core.sbhe import make_operator
from tactile_cs.core.spec import MeasurementSpec

pytestmark = pytest.mark.pure

settings.register_profile('rel-ci', max_examples=200, deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.register_profile('rel-dev', max_examples=5000, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
_PROFILE = 'rel-' + os.environ.get('HYPOTHESIS_PROFILE', 'ci')
if _PROFILE not in ('rel-ci', 'rel-dev'):
    _PROFILE = 'rel-ci'
BASE = settings.get_profile(_PROFILE)


def fuzz(max_examples_ci: int):
    """Per-test settings: the profile, with a smaller example count in CI for expensive targets."""
    n = max_examples_ci if _PROFILE == 'rel-ci' else BASE.max_examples
    return settings(BASE, max_examples=n)


# ----------------------------------------------------------------------------------- image_to_array

UINT32 = st.integers(0, 2 ** 32 - 1)
ENCODINGS = st.one_of(st.sampled_from(['32FC1', '32fc1', 'mono8', '64FC1', '16UC1', '', '32FC1 ']),
                      st.text(max_size=20))


@st.composite
def images(draw):
    msg = Image()
    msg.encoding = draw(ENCODINGS.filter(lambda s: s.isascii()) if draw(st.booleans())
                        else st.just('32FC1'))
    msg.is_bigendian = draw(st.sampled_from([0, 0, 0, 1, 255]))
    if draw(st.booleans()):  # a consistent 32FC1 layout with arbitrary float bit patterns
        h, w = draw(st.integers(0, 12)), draw(st.integers(0, 12))
        msg.height, msg.width, msg.step = h, w, 4 * w
        data = draw(st.binary(min_size=4 * h * w, max_size=4 * h * w))
    else:
        msg.height, msg.width, msg.step = draw(UINT32), draw(UINT32), draw(UINT32)
        data = draw(st.binary(max_size=600))
    if draw(st.integers(0, 4)) == 0:
        data = data + draw(st.binary(min_size=1, max_size=8))
    msg.data = (list(data) if len(data) < 64 and draw(st.booleans())
                else __import__('array').array('B', data))
    return msg


@fuzz(200)
@given(msg=images(), shape=st.one_of(st.none(), st.tuples(st.integers(0, 12), st.integers(0, 12))),
       finite=st.booleans())
def test_image_to_array_returns_a_valid_view_or_messageerror(msg, shape, finite):
    try:
        a = image_to_array(msg, shape, finite=finite)
    except MessageError as exc:
        assert exc.reason and str(exc)
        return
    assert a.dtype == np.float32 and a.shape == (msg.height, msg.width)
    assert shape is None or a.shape == tuple(shape)
    assert msg.encoding == '32FC1' and msg.step >= 4 * msg.width
    assert len(msg.data) == msg.step * msg.height
    if finite:
        assert np.isfinite(a).all()


# ----------------------------------------------------------------------------------- JSON specs

JSON_SCALARS = st.one_of(st.none(), st.booleans(), st.integers(), st.integers(-2 ** 70, 2 ** 70),
                         st.floats(allow_nan=True), st.text(max_size=30))
JSON_VALUES = st.recursive(JSON_SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=10), inner, max_size=4)),
                           max_leaves=12)
VALID = make_operator('sbhe', n=4096, m=64, block_size=32, seed=0).spec
VALID_OBJ = json.loads(VALID.to_json())
SMALL_INTS = st.one_of(st.integers(-3, 70), st.sampled_from([1024, 2048, 4095, 4096, 4097, 2 ** 20,
                                                             2 ** 20 + 1, 10 ** 12, 2 ** 64]))


@st.composite
def mutated_spec_obj(draw, base=VALID_OBJ):
    obj = dict(base)
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(['replace', 'int', 'delete', 'add', 'kind']))
        key = draw(st.sampled_from(sorted(obj) or ['x']))
        if op == 'replace':
            obj[key] = draw(JSON_VALUES)
        elif op == 'int':
            obj[key] = draw(SMALL_INTS)
        elif op == 'delete':
            obj.pop(key, None)
        elif op == 'kind':
            obj['kind'] = draw(st.sampled_from(['sbhe', 'sbhe_stratified', 'gaussian', 'bernoulli',
                                                'SBHE']))
        else:
            obj[draw(st.text(max_size=8))] = draw(JSON_VALUES)
    return obj


def _check_spec_result(text):
    try:
        spec = MeasurementSpec.from_json(text)
    except ValueError:
        return
    # a spec that parses must be self-consistent: round-trip and rebuild to the same checksum
    assert MeasurementSpec.from_json(spec.to_json()) == spec
    assert spec.build().spec.checksum == spec.checksum


@fuzz(200)
@given(value=JSON_VALUES)
def test_spec_from_arbitrary_json(value):
    _check_spec_result(json.dumps(value))


@fuzz(200)
@given(text=st.one_of(st.text(max_size=200),
                      st.binary(max_size=200).map(lambda b: b.decode('latin-1'))))
def test_spec_from_arbitrary_text(text):
    _check_spec_result(text)


@fuzz(200)
@given(obj=mutated_spec_obj())
def test_spec_from_mutations_of_a_valid_spec(obj):
    _check_spec_result(json.dumps(obj))


@fuzz(200)
@given(data=st.data())
def test_spec_from_byte_mutations_of_valid_json(data):
    text = bytearray(VALID.to_json().encode())
    for _ in range(data.draw(st.integers(1, 3))):
        i = data.draw(st.integers(0, len(text) - 1))
        text[i] = data.draw(st.integers(0, 255))
    _check_spec_result(text.decode('latin-1'))


FEATURE_VALID = [FeatureSpec.compressed(VALID).to_dict(), FeatureSpec('raw', 8).to_dict(),
                 FeatureSpec('block_average', 16).to_dict()]


@st.composite
def mutated_feature_obj(draw):
    obj = json.loads(json.dumps(draw(st.sampled_from(FEATURE_VALID))))
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(['replace', 'int', 'delete', 'measurement', 'kind']))
        key = draw(st.sampled_from(sorted(obj)))
        if op == 'replace':
            obj[key] = draw(JSON_VALUES)
        elif op == 'int':
            obj[key] = draw(SMALL_INTS)
        elif op == 'delete':
            obj.pop(key, None)
        elif op == 'kind':
            obj['kind'] = draw(st.sampled_from(['compressed', 'raw', 'block_average', 'x']))
        else:
            obj['measurement'] = draw(st.one_of(st.none(), mutated_spec_obj(), st.just(VALID_OBJ)))
    return obj


@fuzz(200)
@given(obj=st.one_of(JSON_VALUES, mutated_feature_obj()))
def test_feature_spec_from_json(obj):
    try:
        spec = FeatureSpec.from_json(json.dumps(obj))
    except ValueError:
        return
    assert FeatureSpec.from_json(spec.to_json()) == spec
    assert spec.dim >= 1


# ----------------------------------------------------------------------------------- model files

@pytest.fixture(scope='module')
def saved_model(tmp_path_factory):
    rng = np.random.default_rng(0)
    y = np.repeat([0, 1, 2], 20)
    X = rng.normal(size=(60, 4))
    X[:, 0] += y
    npz, js = save_model(DAGSVM(C=1.0).fit(X, y), FeatureSpec('raw', 2),
                         tmp_path_factory.mktemp('fz') / 'm')
    return npz.read_bytes(), js.read_bytes()


@st.composite
def byte_mutation(draw, data: bytes):
    kind = draw(st.sampled_from(['flip', 'truncate', 'set', 'insert']))
    b = bytearray(data)
    if kind == 'truncate':
        return bytes(b[:draw(st.integers(0, max(0, len(b) - 1)))])
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(b) - 1))
        if kind == 'flip':
            b[i] ^= 1 << draw(st.integers(0, 7))
        elif kind == 'set':
            b[i] = draw(st.integers(0, 255))
        else:
            b[i:i] = draw(st.binary(min_size=1, max_size=4))
    return bytes(b)


@fuzz(150)
@given(data=st.data())
def test_load_model_on_mutated_files(saved_model, data):
    npz_bytes, json_bytes = saved_model
    target = data.draw(st.sampled_from(['npz', 'json', 'both']))
    if target in ('npz', 'both'):
        npz_bytes = data.draw(byte_mutation(npz_bytes))
    if target in ('json', 'both'):
        json_bytes = data.draw(byte_mutation(json_bytes))
    with tempfile.TemporaryDirectory() as d:
        Path(d, 'm.npz').write_bytes(npz_bytes)
        Path(d, 'm.json').write_bytes(json_bytes)
        try:
            model, spec = load_model(Path(d, 'm.json'))
        except InvalidFileError as exc:
            assert d in str(exc)
            return
        # accepted: npz bytes are checksummed, so the arrays are the original ones
        assert model.coef_.shape == (3, spec.dim)
        model.predict(np.zeros((1, spec.dim)))


# ----------------------------------------------------------------------------------- dataset bags

@pytest.fixture(scope='module')
def small_bag(tmp_path_factory):
    from tactile_sim.core.dataset import generate_dataset
    from tactile_sim.io.dataset_bag import write_dataset_bag
    ds = generate_dataset(('banana', 'cup'), resolutions=(4,), perturbations=np.arange(2), seed=0,
                          progress=False)
    return write_dataset_bag(ds, tmp_path_factory.mktemp('fzbag') / 'bag')


@fuzz(100)
@given(data=st.data())
def test_read_dataset_bag_on_mutated_mcap_or_metadata(small_bag, data):
    from tactile_sim.io.dataset_bag import read_dataset_bag
    with tempfile.TemporaryDirectory() as d:
        bag = Path(d) / 'bag'
        shutil.copytree(small_bag, bag)
        target = data.draw(st.sampled_from(['mcap', 'mcap', 'metadata']))
        f = next(bag.glob('*.mcap')) if target == 'mcap' else bag / 'metadata.yaml'
        f.write_bytes(data.draw(byte_mutation(f.read_bytes())))
        try:
            ds = read_dataset_bag(bag)
        except InvalidFileError as exc:
            assert str(bag) in str(exc)
            return
        assert len(ds) == 4 and ds.raw[4].shape == (4, 4, 4)
