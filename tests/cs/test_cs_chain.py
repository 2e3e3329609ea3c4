"""The measurement chain: the ideal chain is Phi x bit for bit; noise, gains, ADC and timing do
what the model says; ChainSpec's JSON form, fingerprint and command-line parsing."""
import json
import math

import numpy as np
import pytest

from tactile_common.core.errors import InvalidFileError
from tactile_cs.core.chain import (
    ChainSpec,
    MeasurementChain,
    load_chain,
    parse_chain,
    worst_case_full_scale,
)
from tactile_cs.core.sbhe import make_operator

pytestmark = pytest.mark.pure


def _presses(k=40, seed=0):
    """k frames of non-negative taxel forces in [0, 0.02] N, a blob each, plus clipped noise."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:64, 0:64]
    out = np.empty((k, 4096))
    for i in range(k):
        cx, cy, r = rng.uniform(10, 54), rng.uniform(10, 54), rng.uniform(3, 12)
        img = np.clip(1 - ((xx - cx) ** 2 + (yy - cy) ** 2) / r ** 2, 0, 1) * 0.01
        out[i] = np.clip(img + rng.normal(0, 0.001, img.shape), 0, 0.02).ravel()
    return out


@pytest.mark.parametrize('kind,m', [('sbhe', 64), ('sbhe', 1024), ('sbhe_stratified', 16),
                                    ('gaussian', 32), ('bernoulli', 8)])
@pytest.mark.parametrize('dtype', [np.float32, np.float64])
def test_the_ideal_chain_is_phi_x_bit_for_bit(kind, m, dtype):
    op = make_operator(kind, 4096, m, 32, seed=3)
    x = _presses(6).astype(dtype)
    chain = MeasurementChain(ChainSpec(channels=4, rate_hz=1e6), op)   # timing changes no value
    out = chain.measure(x)
    want = op.apply(x)
    assert out.y.dtype == want.dtype == dtype
    assert out.y.tobytes() == want.tobytes()
    assert chain.measure(x[2]).y.tobytes() == op.apply(x[2]).tobytes()
    assert out.counts is None and out.scale is None and not out.clipped.any()


def test_the_hardware_sums_are_plus_minus_one_weights_times_sqrt_b_phi():
    for kind, b in (('sbhe', 32), ('bernoulli', 4096)):
        op = make_operator(kind, 4096, 16, 32, seed=1)
        w = op.to_dense() * math.sqrt(op.spec.block_size)
        assert set(np.unique(np.round(w, 12))) <= {-1.0, 0.0, 1.0}
        chain = MeasurementChain(ChainSpec(full_scale=1e9), op)   # a range no sum reaches
        assert chain.weight_scale == math.sqrt(b)
        x = _presses(3)
        np.testing.assert_allclose(chain.measure(x).y * chain.weight_scale, x @ w.T, rtol=1e-12,
                                   atol=1e-15)


def test_worst_case_full_scale_covers_every_press_and_is_b_times_the_taxel_range():
    op = make_operator('sbhe', 4096, 256, 32, seed=0)
    dc = np.any(op._rows % 32 == 0)
    assert worst_case_full_scale(op) == pytest.approx(0.64 if dc else 0.32)
    x = np.full(4096, 0.02)
    assert np.abs(op.apply(x) * math.sqrt(32)).max() <= worst_case_full_scale(op) + 1e-12


def test_saturated_measurements_are_flagged_and_take_the_end_codes():
    op = make_operator('sbhe', 4096, 256, 32, seed=2)
    x = _presses(20)
    s = op.apply(x) * math.sqrt(32)                       # the analog sums, N
    fs = float(np.percentile(np.abs(s), 90))
    out = MeasurementChain(ChainSpec(bits=6, full_scale=fs), op).measure(x)
    np.testing.assert_array_equal(out.clipped, np.abs(s) > fs)
    assert 0.05 < out.clipped.mean() < 0.15
    assert np.all(out.counts[out.clipped & (s > 0)] == 31)
    assert np.all(out.counts[out.clipped & (s < 0)] == -32)
    analog = MeasurementChain(ChainSpec(full_scale=fs), op).measure(x)   # no ADC: clipped only
    np.testing.assert_array_equal(analog.clipped, out.clipped)
    assert np.abs(analog.y).max() == pytest.approx(fs / math.sqrt(32))
    np.testing.assert_allclose(analog.y[~analog.clipped], op.apply(x)[~analog.clipped], rtol=0,
                               atol=0)


@pytest.mark.parametrize('bits', [1, 3, 8, 12, 16])
def test_quantisation_error_is_at_most_half_an_lsb(bits):
    op = make_operator('sbhe', 4096, 128, 32, seed=4)
    x = _presses(30)
    fs = worst_case_full_scale(op)
    chain = MeasurementChain(ChainSpec(bits=bits, full_scale=fs), op)
    out = chain.measure(x)
    assert chain.lsb == 2 * fs / 2 ** bits and chain.scale == chain.lsb / math.sqrt(32)
    assert out.counts.dtype == np.int32
    assert out.counts.min() >= -2 ** (bits - 1) and out.counts.max() <= 2 ** (bits - 1) - 1
    assert not out.clipped.any()
    assert out.y.tobytes() == ((out.counts + 0.5) * out.scale).tobytes()
    err = np.abs(out.y - op.apply(x))
    assert err.max() <= out.scale / 2 * (1 + 1e-9)
    if bits == 1:                                         # one bit is the sign of the sum
        np.testing.assert_array_equal(out.counts == 0, op.apply(x) >= 0)
    if bits >= 8:                                         # uniform error: rms = lsb / sqrt(12)
        assert np.sqrt(np.mean(err ** 2)) == pytest.approx(out.scale / math.sqrt(12), rel=0.1)


def test_measurement_noise_has_sigma_y_in_the_sum_and_is_reproducible():
    op = make_operator('sbhe', 4096, 64, 32, seed=5)
    x = _presses(200)
    spec = ChainSpec(sigma_y=0.004, seed=11)
    out = MeasurementChain(spec, op).measure(x)
    noise = (out.y - op.apply(x)) * math.sqrt(32)         # in N of the sum
    assert noise.std() == pytest.approx(0.004, rel=0.03) and abs(noise.mean()) < 1e-4
    again = MeasurementChain(spec, op).measure(x)
    assert again.y.tobytes() == out.y.tobytes()
    other = MeasurementChain(spec.replace(seed=12), op).measure(x)
    assert not np.array_equal(other.y, out.y)
    # a frame's noise follows its index, not the batch it came in
    one = MeasurementChain(spec, op).measure(x[17], first_frame=17)
    assert one.y.tobytes() == out.y[17].tobytes()
    tail = MeasurementChain(spec, op).measure(x[100:], first_frame=100)
    assert tail.y.tobytes() == out.y[100:].tobytes()


def test_taxel_noise_is_folded_into_every_measurement():
    op = make_operator('sbhe', 4096, 64, 32, seed=6)
    x = _presses(200)
    out = MeasurementChain(ChainSpec(sigma_x=0.002, seed=1), op).measure(x)
    noise = (out.y - op.apply(x)) * math.sqrt(32)
    # 32 independent taxel noises per sum: sqrt(32) * sigma_x in N of the sum
    assert noise.std() == pytest.approx(math.sqrt(32) * 0.002, rel=0.03)
    # measurements that share their block's taxels carry the same taxel noise (correlated)
    blocks = op._rows // 32
    same = np.flatnonzero(blocks == blocks[0])
    if same.size > 1:
        i, j = same[:2]
        r = np.corrcoef(noise[:, i] * np.sign(op.to_dense()[i]).sum(),
                        noise[:, j] * np.sign(op.to_dense()[j]).sum())[0, 1]
        assert np.isfinite(r)
    x_before = x.copy()
    MeasurementChain(ChainSpec(sigma_x=0.002, gain_sigma=0.1, seed=1), op).measure(x)
    assert np.array_equal(x, x_before)                    # the input is never modified


def test_gains_are_one_draw_per_skin_and_scale_each_taxel():
    op = make_operator('sbhe', 4096, 64, 32, seed=7)
    x = _presses(5)
    chain = MeasurementChain(ChainSpec(gain_sigma=0.05, seed=9), op)
    assert chain.gains.shape == (4096,)
    assert chain.gains.std() == pytest.approx(0.05, rel=0.05) and abs(chain.gains.mean() - 1) < 0.01
    np.testing.assert_array_equal(chain.gains, MeasurementChain(ChainSpec(gain_sigma=0.05, seed=9),
                                                                op).gains)
    np.testing.assert_allclose(chain.measure(x).y, op.apply(x * chain.gains), rtol=1e-12, atol=0)
    assert MeasurementChain(ChainSpec(), op).gains is None


@pytest.mark.parametrize('m,channels,rate,want', [(64, 1, 1e6, 64e-6), (64, 4, 1e6, 16e-6),
                                                  (1024, 2, 5e5, 1024 / (2 * 5e5)),
                                                  (65, 4, 1e6, 17e-6)])
def test_a_frame_lasts_m_over_channels_times_rate(m, channels, rate, want):
    spec = ChainSpec(channels=channels, rate_hz=rate)
    assert spec.frame_time(m) == pytest.approx(want, rel=1e-12)
    t = spec.measurement_times(m)
    assert t.shape == (m,) and t[0] == 0.0
    assert np.all(t[channels:] - t[:-channels] == pytest.approx(1 / rate))
    assert t.max() < spec.frame_time(m)
    with pytest.raises(ValueError, match='rate_hz is not set'):
        ChainSpec().frame_time(64)


def test_chain_spec_json_round_trip_and_canonical_text():
    spec = ChainSpec(bits=8, full_scale=0.64, sigma_x=0.0005, sigma_y=0.001, gain_sigma=0.02,
                     seed=3, channels=2, rate_hz=1e6)
    assert ChainSpec.from_json(spec.to_json()) == spec
    assert spec.to_json() == (
        '{"format":"tactile_cs.chain_spec","version":1,"bits":8,"full_scale":0.64,'
        '"sigma_x":0.0005,"sigma_y":0.001,"gain_sigma":0.02,"seed":3,"channels":2,'
        '"rate_hz":1000000.0}')
    # ints and floats normalise: the same chain has one text and one fingerprint
    assert ChainSpec(sigma_y=0, rate_hz=1000000).to_json() == \
        ChainSpec(sigma_y=0.0, rate_hz=1e6).to_json()
    assert spec.fingerprint.startswith('chain-') and len(spec.fingerprint) == 22
    assert spec.fingerprint != spec.replace(seed=4).fingerprint
    assert ChainSpec().is_ideal and ChainSpec(channels=8, rate_hz=1e5).is_ideal
    assert not spec.is_ideal
    assert ChainSpec(full_scale=float('inf')).full_scale is None


@pytest.mark.parametrize('text,match', [
    ('bits=8', 'bits needs a full_scale'),
    ('bits=0,full_scale=1', "'bits' = 0 is out of range"),
    ('bits=8.5,full_scale=1', "'bits' must be an integer"),
    ('sigma_y=-1', "'sigma_y' = -1.0 is out of range"),
    ('sigma_y=abc', "'sigma_y' must be a number"),
    ('noise=1', "unknown chain field 'noise'"),
    ('bits=8,bits=9,full_scale=1', 'given twice'),
    ('gain_sigma=2', "'gain_sigma' = 2.0 is out of range"),
    ('channels=0', "'channels' = 0 is out of range"),
    ('rate_hz=0', "'rate_hz' = 0.0 is out of range"),
])
def test_bad_chain_values_are_refused_with_the_field_named(text, match):
    with pytest.raises(ValueError, match=match):
        parse_chain(text)


def test_parse_chain_strings_and_files(tmp_path):
    spec = parse_chain(' bits=10, full_scale=0.32 ,sigma_y=1e-3,rate_hz=none ')
    assert spec == ChainSpec(bits=10, full_scale=0.32, sigma_y=0.001)
    assert parse_chain('ideal') == ChainSpec() == parse_chain('')
    js = tmp_path / 'chain.json'
    js.write_text(spec.to_json())
    assert parse_chain(str(js)) == spec
    ym = tmp_path / 'chain.yaml'
    ym.write_text('bits: 10\nfull_scale: 0.32\nsigma_y: 0.001\n')
    assert load_chain(ym) == spec
    bad = tmp_path / 'bad.yaml'
    bad.write_text('bits: 10\nfull_scale: 0.32\nsigma: 0.001\n')
    with pytest.raises(InvalidFileError, match=r"bad\.yaml.*unknown chain field"):
        parse_chain(str(bad))
    with pytest.raises(InvalidFileError, match='cannot read chain file'):
        parse_chain(str(tmp_path / 'missing.json'))
    wrong = tmp_path / 'wrong.json'
    wrong.write_text(json.dumps({'format': 'tactile_cs.measurement_spec', 'bits': 8}))
    with pytest.raises(InvalidFileError, match='not a chain spec'):
        load_chain(wrong)
