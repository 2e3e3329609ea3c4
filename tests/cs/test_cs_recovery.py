"""Fast db2 transform and FISTA wavelet recovery."""

import numpy as np
import pytest
import pywt

from tactile_cs.core.recovery import WaveletRecovery
from tactile_cs.core.sbhe import make_operator
from tactile_cs.core.wavelets import Wavelet2D

pytestmark = pytest.mark.pure


def ball_press(depth, radius=0.105, n_side=64, center=(0.0, 0.0), size=0.256):
    """Analytic indentation of a ball pressed ``depth`` metres past first touch, newtons
    (k = 1 N/m): delta = max(0, depth - (R - sqrt(R^2 - rho^2)))."""
    pitch = size / n_side
    coords = (np.arange(n_side) - (n_side - 1) / 2) * pitch
    rho2 = (coords[None, :] - center[0]) ** 2 + (coords[:, None] + center[1]) ** 2
    sag = radius - np.sqrt(np.maximum(radius ** 2 - rho2, 0.0))
    return np.maximum(0.0, depth - sag)


def noisy(clean, seed, sigma=0.001):
    rng = np.random.default_rng(seed)
    return np.clip(clean + rng.normal(0.0, sigma, clean.shape), 0.0, 0.02)


def rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


@pytest.mark.filterwarnings('ignore:Level value of')     # pywt: fine for periodization
@pytest.mark.parametrize('level', [1, 2, 3, 4])
@pytest.mark.parametrize('shape', [(64, 64), (64, 32)])
def test_wavelet_equals_pywt(level, shape):
    w = Wavelet2D(shape, 'db2', level)
    x = np.random.default_rng(level).standard_normal((3,) + shape)
    c = w.forward(x)
    for i in range(3):
        ref, _ = pywt.coeffs_to_array(pywt.wavedec2(x[i], 'db2', mode='periodization',
                                                    level=level))
        np.testing.assert_allclose(c[i], ref, atol=1e-12)
    np.testing.assert_allclose(w.inverse(c), x, atol=1e-12)
    np.testing.assert_allclose(w.forward(x[0]), c[0], atol=1e-12)


def test_wavelet_defaults_orthogonality_and_float32():
    w = Wavelet2D()
    assert w.level == 4 and w.approx_shape == (4, 4)
    # The transform matrix of a small case is orthogonal: columns of forward(identity).
    small = Wavelet2D((16, 16), 'db2')
    eye = np.eye(256).reshape(256, 16, 16)
    mat = small.forward(eye).reshape(256, 256)
    np.testing.assert_allclose(mat @ mat.T, np.eye(256), atol=1e-12)
    x = np.random.default_rng(0).random((64, 64)).astype(np.float32)
    assert w.forward(x).dtype == np.float32
    np.testing.assert_allclose(w.forward(x), w.forward(x.astype(np.float64)), atol=1e-5)


@pytest.mark.parametrize('kwargs,match', [
    (dict(wavelet='bior2.2'), 'not orthogonal'),
    (dict(wavelet='nope'), 'unknown wavelet'),
    (dict(shape=(60, 64), level=3), 'not divisible'),
    (dict(level=0), 'positive integer'),
    (dict(shape=(64,)), 'two integers'),
])
def test_wavelet_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Wavelet2D(**kwargs)


def test_wavelet_bad_shape():
    with pytest.raises(ValueError, match=r'expected shape \(\.\.\., 64, 64\), got \(64, 63\)'):
        Wavelet2D().forward(np.zeros((64, 63)))


def test_recovers_k_sparse_image():
    w = Wavelet2D()
    rng = np.random.default_rng(0)
    c = np.zeros(4096)
    idx = rng.choice(4096, 60, replace=False)
    c[idx] = rng.choice([-1.0, 1.0], 60) * (1.0 + rng.random(60))
    x = w.inverse(c.reshape(64, 64))
    op = make_operator('sbhe', m=1024, seed=0)
    rec = WaveletRecovery(op, lam=1e-3, tol=1e-8, max_iter=3000, force_range=None)
    assert rel(rec.recover(op.apply(x.reshape(-1))), x) < 1e-2


@pytest.mark.parametrize('m', [1365, 1024])
def test_press_patch_better_than_back_projection_and_raw(m):
    clean = ball_press(0.008, center=(0.01, -0.02))
    raw = noisy(clean, seed=1)
    op = make_operator('sbhe', m=m, seed=2)
    y = op.apply(raw.reshape(-1))
    x = WaveletRecovery(op).recover(y)
    back = op.adjoint(y).reshape(64, 64)
    assert x.shape == (64, 64) and x.dtype == np.float64
    assert rel(x, clean) < 0.5 * rel(back, clean)
    assert rel(x, clean) < rel(raw, clean)
    assert x.min() >= 0.0 and x.max() <= 0.02


def test_gaussian_operator_uses_its_lipschitz_constant():
    clean = ball_press(0.008, n_side=32)
    op = make_operator('gaussian', n=1024, m=400, seed=0)
    y = op.apply(clean.reshape(-1))
    x = WaveletRecovery(op, shape=(32, 32), lam=1e-5, tol=1e-5, max_iter=300).recover(y)
    assert op.lipschitz > 1.5
    assert rel(x, clean) < 0.2


def test_batch_equals_single_and_is_deterministic():
    op = make_operator('sbhe', m=1365, seed=3)
    frames = np.stack([noisy(ball_press(d), seed=i) for i, d in enumerate((0.002, 0.005, 0.009))])
    ys = op.apply(frames.reshape(3, -1))
    rec = WaveletRecovery(op)
    batch = rec.recover_batch(ys)
    for i in range(3):
        np.testing.assert_allclose(rec.recover(ys[i]), batch[i], atol=1e-12)
    assert rec.recover_batch(ys).tobytes() == batch.tobytes()


def test_sequence_warm_start_needs_fewer_iterations():
    depths = np.linspace(0.004, 0.006, 11)
    op = make_operator('sbhe', m=1365, seed=4)
    frames = np.stack([noisy(ball_press(d), seed=i) for i, d in enumerate(depths)])
    ys = op.apply(frames.reshape(len(depths), -1))
    rec = WaveletRecovery(op, tol=1e-4)
    cold = rec.recover_batch(ys)
    cold_iters = rec.n_iter_.copy()
    warm = rec.recover_sequence(ys)
    warm_iters = rec.n_iter_.copy()
    assert warm_iters[1:].sum() < cold_iters[1:].sum()
    clean = np.stack([ball_press(d) for d in depths])
    for i in range(len(depths)):
        # Both stop near the same minimiser: differences far below the error itself.
        assert rel(warm[i], cold[i]) < 0.2 * rel(cold[i], clean[i])


def test_zero_measurements_give_zero_image():
    op = make_operator('sbhe', m=64, seed=0)
    rec = WaveletRecovery(op)
    np.testing.assert_array_equal(rec.recover(np.zeros(64)), np.zeros((64, 64)))
    assert rec.n_iter_.tolist() == [1]


def test_default_lambda_from_noise_level():
    rec = WaveletRecovery(make_operator('sbhe', m=64, seed=0), noise_sigma=0.002, lam_scale=0.5)
    assert np.isclose(rec.lam, 0.5 * 0.002 * np.sqrt(2 * np.log(4096)))


def test_bad_recovery_inputs():
    op = make_operator('sbhe', m=64, seed=0)
    rec = WaveletRecovery(op)
    with pytest.raises(ValueError, match=r'y must have shape \(64,\)'):
        rec.recover(np.zeros(63))
    with pytest.raises(ValueError, match='use recover_batch'):
        rec.recover(np.zeros((2, 64)))
    with pytest.raises(ValueError, match='NaN or Inf'):
        rec.recover(np.full(64, np.nan))
    with pytest.raises(ValueError, match=r'x0 must have shape \(64, 64\)'):
        rec.recover(np.zeros(64), x0=np.zeros((32, 32)))
    with pytest.raises(ValueError, match='operator has n=4096 but shape'):
        WaveletRecovery(op, shape=(32, 32))
    with pytest.raises(ValueError, match='lam must be finite'):
        WaveletRecovery(op, lam=-1.0)
    with pytest.raises(ValueError, match='max_iter'):
        WaveletRecovery(op, max_iter=0)
    with pytest.raises(ValueError, match='force_range'):
        WaveletRecovery(op, force_range=(0.02, 0.0))
    with pytest.raises(ValueError, match='MeasurementOperator'):
        WaveletRecovery(op.to_dense())
