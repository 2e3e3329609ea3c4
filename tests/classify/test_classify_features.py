"""FeatureSpec JSON round trip, dims, make_features, measurement-matrix compatibility."""
import json

import numpy as np
import pytest

from tactile_classify.core.features import FeatureSpec, make_features
from tactile_cs.core.sbhe import make_operator

pytestmark = pytest.mark.pure


@pytest.fixture(scope='module')
def sbhe16():
    return make_operator('sbhe', 4096, 16, 32, 0)


def test_json_round_trip_and_dims(sbhe16):
    specs = [FeatureSpec.compressed(sbhe16.spec), FeatureSpec('raw', 8),
             FeatureSpec('block_average', 4)]
    for spec, dim in zip(specs, (16, 64, 16)):
        assert spec.dim == dim
        assert FeatureSpec.from_json(spec.to_json()) == spec


def test_make_features(synth_small, sbhe16):
    k = len(synth_small)
    raw = make_features(synth_small, FeatureSpec('raw', 8))
    assert raw.shape == (k, 64) and raw.dtype == np.float64
    np.testing.assert_array_equal(raw, synth_small.raw[8].reshape(k, -1))
    block = make_features(synth_small, FeatureSpec('block_average', 4))
    np.testing.assert_allclose(block[0],
                               synth_small.raw[64][0].reshape(4, 16, 4, 16).mean((1, 3)).ravel(),
                               rtol=1e-6)
    comp = make_features(synth_small, FeatureSpec.compressed(sbhe16.spec))
    np.testing.assert_allclose(comp, synth_small.raw[64].reshape(k, -1).astype(float)
                               @ sbhe16.to_dense().T, rtol=1e-4, atol=1e-6)


def test_operator_mismatch_in_make_features(synth_small, sbhe16):
    other = make_operator('sbhe', 4096, 16, 32, 1)
    with pytest.raises(ValueError, match='does not match'):
        make_features(synth_small, FeatureSpec.compressed(sbhe16.spec), operator=other)


def test_require_compatible_names_both_fingerprints(sbhe16):
    spec = FeatureSpec.compressed(sbhe16.spec)
    spec.require_compatible(sbhe16.spec)
    spec.require_compatible(FeatureSpec.from_json(spec.to_json()))
    other = make_operator('sbhe', 4096, 16, 32, 7).spec
    with pytest.raises(ValueError) as e:
        spec.require_compatible(other)
    assert sbhe16.spec.fingerprint in str(e.value) and other.fingerprint in str(e.value)
    with pytest.raises(ValueError, match='feature mismatch'):
        FeatureSpec('raw', 8).require_compatible(FeatureSpec('raw', 4))
    with pytest.raises(ValueError, match='expects raw 8x8'):
        FeatureSpec('raw', 8).require_compatible(other)


@pytest.mark.parametrize('kwargs, match', [
    (dict(kind='pixels', n_side=8), 'unknown feature kind'),
    (dict(kind='raw', n_side=0), 'n_side'),
    (dict(kind='compressed', n_side=64), 'MeasurementSpec'),
    (dict(kind='block_average', n_side=5), 'divide'),
])
def test_invalid_specs(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FeatureSpec(**kwargs)


def test_from_json_rejects_tampering(sbhe16):
    obj = json.loads(FeatureSpec.compressed(sbhe16.spec).to_json())
    obj['measurement']['checksum'] = '0' * 64
    with pytest.raises(ValueError, match='checksum'):
        FeatureSpec.from_json(json.dumps(obj))
    with pytest.raises(ValueError, match='not valid JSON'):
        FeatureSpec.from_json('{"kind": ')
    with pytest.raises(ValueError, match='unknown field'):
        FeatureSpec.from_json(json.dumps({**obj, 'extra': 1}))


def test_missing_resolution(synth_small):
    with pytest.raises(ValueError, match='need the 32x32 raw images'):
        make_features(type('D', (), {'raw': {64: synth_small.raw[64]}})(), FeatureSpec('raw', 32))


def test_require_compatible_refuses_another_measurement_chain_naming_both(sbhe16):
    from tactile_cs.core.chain import ChainSpec
    adc = ChainSpec(bits=8, full_scale=0.64, sigma_y=1e-3)
    ideal = FeatureSpec.compressed(sbhe16.spec)
    chained = FeatureSpec.compressed(sbhe16.spec.with_chain(adc))
    assert FeatureSpec.from_json(chained.to_json()) == chained
    chained.require_compatible(sbhe16.spec.with_chain(adc.replace(seed=3)))  # noise seed only
    for model, measured, want, got in ((ideal, sbhe16.spec.with_chain(adc), ChainSpec(), adc),
                                       (chained, sbhe16.spec, adc, ChainSpec())):
        with pytest.raises(ValueError, match='measurement chain mismatch') as e:
            model.require_compatible(measured)
        text = str(e.value)
        assert repr(want.describe()) in text and repr(got.describe()) in text
        assert want.fingerprint in text and got.fingerprint in text
    with pytest.raises(ValueError, match='bits 8 vs 12'):
        chained.require_compatible(FeatureSpec.compressed(sbhe16.spec.with_chain(
            adc.replace(bits=12))))
