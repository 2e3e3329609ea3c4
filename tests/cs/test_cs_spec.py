"""MeasurementSpec: JSON round trip, checksum definition, validation, spec files."""

import hashlib
import json

import numpy as np
import pytest

from tactile_common.core.errors import InvalidFileError
from tactile_cs.core.sbhe import KINDS, make_operator
from tactile_cs.core.spec import MeasurementSpec, load_spec, save_spec

pytestmark = pytest.mark.pure


def spec_dict(**changes):
    d = json.loads(make_operator('sbhe', m=64, seed=3).spec.to_json())
    d.update(changes)
    return d


@pytest.mark.parametrize('kind', KINDS)
def test_round_trip_and_rebuild(kind):
    op = make_operator(kind, m=256, seed=9)
    text = op.spec.to_json()
    spec = MeasurementSpec.from_json(text)
    assert spec == op.spec and spec.to_json() == text
    assert spec.build().to_dense().tobytes() == op.to_dense().tobytes()
    assert spec.fingerprint == f'{kind}-{spec.checksum[:16]}'


def test_json_fields_and_fingerprint_format():
    spec = make_operator('sbhe', m=64, seed=3).spec
    d = json.loads(spec.to_json())
    assert list(d) == ['format', 'version', 'kind', 'n', 'm', 'block_size', 'seed', 'checksum']
    assert d['format'] == 'tactile_cs.measurement_spec' and d['version'] == 1
    assert (d['kind'], d['n'], d['m'], d['block_size'], d['seed']) == ('sbhe', 4096, 64, 32, 3)
    assert len(spec.fingerprint) == len('sbhe-') + 16


def test_checksum_is_sha256_of_documented_bytes():
    op = make_operator('sbhe', m=64, seed=3)
    rng = np.random.default_rng(np.random.SeedSequence(3))
    perm = rng.permutation(4096)
    rows = rng.permutation(4096)[:64]
    data = (b'tactile_cs.measurement_spec v1 kind=sbhe n=4096 m=64 block_size=32\n'
            + perm.astype('<i8').tobytes() + rows.astype('<i8').tobytes())
    assert op.spec.checksum == hashlib.sha256(data).hexdigest()
    g = make_operator('gaussian', m=8, seed=3)
    data = (b'tactile_cs.measurement_spec v1 kind=gaussian n=4096 m=8 block_size=4096\n'
            + g.to_dense().astype('<f8').tobytes())
    assert g.spec.checksum == hashlib.sha256(data).hexdigest()


def test_block_size_is_part_of_the_checksum():
    # Same seed -> same permutation and rows, but a different B is a different matrix.
    a = make_operator('sbhe', m=64, block_size=32, seed=0)
    b = make_operator('sbhe', m=64, block_size=16, seed=0)
    assert a.spec.checksum != b.spec.checksum


@pytest.mark.parametrize('changes', [
    dict(checksum='0' * 64), dict(seed=4), dict(m=65), dict(kind='sbhe_stratified'),
    dict(block_size=16),
])
def test_tampered_spec_rejected(changes):
    with pytest.raises(ValueError, match='checksum mismatch: spec does not describe the matrix '
                                         'its seed builds'):
        MeasurementSpec.from_json(json.dumps(spec_dict(**changes)))


def test_build_verifies_checksum():
    good = make_operator('sbhe', m=16, seed=1).spec
    bad = MeasurementSpec(good.kind, good.n, good.m, good.block_size, 2, good.version,
                          good.checksum)
    with pytest.raises(ValueError, match='checksum mismatch'):
        bad.build()


@pytest.mark.parametrize('text,match', [
    ('{"format": "tactile_cs.measurement_spec", "version"', 'not valid JSON'),
    ('[1, 2]', 'must be a JSON object'),
    (json.dumps(spec_dict(version=2)), 'unsupported measurement spec version 2'),
    (json.dumps(spec_dict(format='other')), 'not a measurement spec'),
    (json.dumps(spec_dict(extra=1)), r"unknown field\(s\) \['extra'\]"),
    (json.dumps({k: v for k, v in spec_dict().items() if k != 'seed'}), 'lacks field'),
    (json.dumps(spec_dict(n='4096')), 'n must be an integer'),
    (json.dumps(spec_dict(m=64.0)), 'm must be an integer'),
    (json.dumps(spec_dict(seed=True)), 'seed must be an integer'),
    (json.dumps(spec_dict(version='1')), 'version must be an integer'),
    (json.dumps(spec_dict(kind='dct')), 'unknown measurement kind'),
    (json.dumps(spec_dict(checksum='ABC')), 'checksum must be 64 lowercase hex'),
    (json.dumps(spec_dict(n=10 ** 12)), r'n must be in \[1, 1048576\], got 1000000000000'),
    (json.dumps(spec_dict(n=2 ** 20, m=2 ** 20, kind='gaussian', block_size=2 ** 20)),
     'exceeds'),
    (json.dumps(spec_dict(block_size=24)), 'power of two'),
    (json.dumps(spec_dict(m=0)), 'm must be in'),
])
def test_from_json_validation(text, match):
    with pytest.raises(ValueError, match=match):
        MeasurementSpec.from_json(text)


def test_save_load(tmp_path):
    spec = make_operator('sbhe', m=1024, seed=5).spec
    path = tmp_path / 'phi.json'
    save_spec(spec, path)
    assert load_spec(path) == spec


@pytest.mark.parametrize('content,match', [
    (b'{"format": "tactile_cs.measurement_spec", "ver', 'not valid JSON'),
    (b'\xff\xfe\x00garbage', 'not UTF-8'),
    (b' ' * 70000, 'larger than'),
    (b'', 'not valid JSON'),
])
def test_load_spec_errors_name_the_file(tmp_path, content, match):
    path = tmp_path / 'broken_spec.json'
    path.write_bytes(content)
    with pytest.raises(InvalidFileError, match=match) as info:
        load_spec(path)
    assert 'broken_spec.json' in str(info.value)


def test_load_spec_tampered_and_missing(tmp_path):
    path = tmp_path / 'tampered.json'
    path.write_text(json.dumps(spec_dict(seed=99)))
    with pytest.raises(InvalidFileError, match='tampered.json: checksum mismatch'):
        load_spec(path)
    with pytest.raises(InvalidFileError, match='nope.json: cannot read'):
        load_spec(tmp_path / 'nope.json')


# ---- the measurement chain the spec names ----------------------------------------------------

def test_a_spec_names_its_chain_after_the_checksum_and_round_trips():
    from tactile_cs.core.chain import ChainSpec
    op = make_operator('sbhe', m=64, seed=3)
    chain = ChainSpec(bits=10, full_scale=0.32, sigma_y=1e-3, gain_sigma=0.05, seed=4)
    spec = op.spec.with_chain(chain)
    d = json.loads(spec.to_json())
    assert list(d) == ['format', 'version', 'kind', 'n', 'm', 'block_size', 'seed', 'checksum',
                       'chain']
    assert d['chain'] == chain.to_dict()
    back = MeasurementSpec.from_json(spec.to_json())
    assert back == spec and back.chain == chain and back.chain_spec == chain
    # the chain does not change Phi: same checksum and fingerprint as the spec without it
    assert back.checksum == op.spec.checksum and back.fingerprint == op.spec.fingerprint
    assert back != op.spec


def test_an_ideal_chain_leaves_the_spec_text_as_it_was():
    from tactile_cs.core.chain import ChainSpec
    op = make_operator('sbhe', m=64, seed=3)
    for ideal in (None, ChainSpec(), ChainSpec(seed=9)):
        spec = op.spec.with_chain(ideal)
        assert spec.chain is None and spec == op.spec and spec.to_json() == op.spec.to_json()
        assert spec.chain_spec == ChainSpec()
    # timing alone is named (it is the skin's), but it measures nothing differently
    timed = op.spec.with_chain(ChainSpec(channels=4, rate_hz=1e6))
    assert json.loads(timed.to_json())['chain']['rate_hz'] == 1e6


@pytest.mark.parametrize('chain, match', [
    ({'bits': 8}, 'measurement spec chain: chain: bits needs a full_scale'),
    ({'bits': 99, 'full_scale': 1.0}, "chain field 'bits'"),
    ({'colour': 1}, 'unknown chain field'),
    ({'format': 'other'}, 'not a chain spec'),
])
def test_a_spec_with_a_bad_chain_is_refused_naming_the_field(chain, match):
    with pytest.raises(ValueError, match=match):
        MeasurementSpec.from_json(json.dumps(spec_dict(chain=chain)))


def test_chain_mismatch_names_both_chains_and_their_differences():
    from tactile_cs.core.chain import ChainSpec, chain_differences, chain_mismatch
    a = ChainSpec(bits=8, full_scale=0.64, sigma_y=1e-3)
    assert chain_mismatch(None, None) is None and chain_mismatch(a, a) is None
    # the noise seed and the timing do not change what is measured
    assert chain_mismatch(a, a.replace(seed=7, channels=4, rate_hz=1e5)) is None
    text = chain_mismatch(None, a)
    assert "'ideal'" in text and repr(a.describe()) in text
    assert ChainSpec().fingerprint in text and a.fingerprint in text
    assert chain_differences(None, a) == ['bits none vs 8', 'full_scale none vs 0.64',
                                          'sigma_y 0 vs 0.001']
    # with gain mismatch the seed draws the skin's gains: another seed is another skin
    g = a.replace(gain_sigma=0.1)
    assert chain_differences(g, g.replace(seed=1)) == ['seed 0 vs 1']
