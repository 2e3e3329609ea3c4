"""Products whose bits do not depend on the BLAS: accuracy, exactness, and the same bits under
every OpenBLAS kernel and thread count (the CPU-dependence that made runs differ between
machines)."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from tactile_common.core.exact import (
    cos_sin,
    exact_gram,
    ordered_matmul,
    quantise_rows,
    slice_bits,
    split_rows,
)


def _rows_of_mixed_scale(rng, n, d):
    return rng.normal(size=(n, d)) * np.exp2(rng.integers(-30, 30, size=(n, 1)))


@pytest.mark.pure
def test_ordered_matmul_is_as_accurate_as_a_blas_product():
    rng = np.random.default_rng(1)
    A, B = _rows_of_mixed_scale(rng, 40, 300), rng.normal(size=(300, 7))
    bound = np.abs(A) @ np.abs(B) * 300 * np.finfo(float).eps
    assert np.all(np.abs(ordered_matmul(A, B) - A @ B) <= bound)


@pytest.mark.pure
def test_ordered_matmul_is_exact_for_small_integers():
    rng = np.random.default_rng(2)
    A, B = rng.integers(-1000, 1000, (30, 50)).astype(float), rng.integers(-9, 9,
                                                                           (50, 4)).astype(float)
    np.testing.assert_array_equal(ordered_matmul(A, B), A @ B)


@pytest.mark.pure
def test_reused_slices_give_the_same_product():
    rng = np.random.default_rng(3)
    A, B = rng.normal(size=(9, 64)), rng.normal(size=(64, 5))
    bits = slice_bits(64)
    np.testing.assert_array_equal(ordered_matmul(split_rows(A, bits), split_rows(B.T, bits)),
                                  ordered_matmul(A, B))


@pytest.mark.pure
def test_split_rows_recovers_each_row_to_three_slices_of_its_peak():
    rng = np.random.default_rng(4)
    A = _rows_of_mixed_scale(rng, 20, 100)
    s = split_rows(A, slice_bits(100))
    back = sum(p * u[:, None] for p, u in zip(s.parts, s.units, strict=True))
    peak = np.abs(A).max(axis=1, keepdims=True)
    assert np.all(np.abs(back - A) <= peak * 2.0 ** (-3 * s.bits))
    for p in s.parts:
        assert np.array_equal(p, np.rint(p)) and np.abs(p).max() <= 2.0 ** s.bits


@pytest.mark.pure
def test_exact_gram_is_the_gram_of_the_quantised_rows_and_slices_consistently():
    rng = np.random.default_rng(5)
    X = _rows_of_mixed_scale(rng, 50, 4096)
    K = exact_gram(X)
    Q = quantise_rows(X)
    # integer slices of <= 20 bits over 4096 terms: every partial sum is exact, in any order
    np.testing.assert_array_equal(K, Q @ Q.T)
    np.testing.assert_array_equal(K, K.T)
    rows = np.array([3, 17, 42])
    np.testing.assert_array_equal(exact_gram(X[rows]), K[np.ix_(rows, rows)])
    np.testing.assert_array_equal(exact_gram(X[rows], X), K[rows])
    assert np.all(np.abs(Q - X) <= np.abs(X).max(axis=1, keepdims=True) * 2.0 ** -slice_bits(4096))


@pytest.mark.pure
def test_non_finite_input_is_refused():
    with pytest.raises(ValueError, match='NaN or infinite'):
        ordered_matmul(np.array([[1.0, np.nan]]), np.ones((2, 1)))
    with pytest.raises(ValueError, match='inner dimensions'):
        ordered_matmul(np.ones((2, 3)), split_rows(np.ones((2, 4)), slice_bits(3)))


@pytest.mark.pure
def test_cos_sin_are_the_c_library_values():
    angles = np.linspace(-10, 10, 101).reshape(101, 1)
    c, s = cos_sin(angles)
    assert c.shape == s.shape == (101, 1)
    assert c[:, 0].tolist() == [math.cos(t) for t in angles[:, 0]]
    assert s[:, 0].tolist() == [math.sin(t) for t in angles[:, 0]]


_FINGERPRINT = r'''
import hashlib, json
import numpy as np
from threadpoolctl import threadpool_info
from tactile_classify.core.dagsvm import fit_with_validation
from tactile_common.core.exact import exact_gram, ordered_matmul
from tactile_cs.core.sbhe import make_operator

rng = np.random.default_rng(7)
centres = rng.normal(size=(6, 4096))
labels = np.repeat(np.arange(6), 30)
images = centres[labels] + 2.5 * rng.normal(size=(len(labels), 4096))
X = make_operator('gaussian', n=4096, m=16, seed=3).apply(images)
dev, val = np.arange(len(labels)) % 3 == 0, np.arange(len(labels)) % 3 == 1
model, best_C, scores = fit_with_validation(X[dev], labels[dev], X[val], labels[val])[:3]
test = ~(dev | val)
digest = hashlib.sha256()
for a in (X, exact_gram(images[:40]), ordered_matmul(images[:40], images[:40].T), model.coef_,
          model.intercept_, np.asarray(scores, float), np.array([best_C]),
          model.predict(X[test], exact=True).astype(np.int64)):
    digest.update(np.ascontiguousarray(a).tobytes())
plain = hashlib.sha256((images[:40] @ images[:40].T).tobytes()).hexdigest()
arch = sorted(str(i.get('architecture')) for i in threadpool_info()
              if i.get('internal_api') == 'openblas')
print(json.dumps({'arch': ','.join(arch), 'digest': digest.hexdigest(),
                  'plain': plain}))
'''


@pytest.mark.processes
@pytest.mark.slow
def test_training_gives_the_same_bits_under_every_blas_kernel_and_thread_count():
    """OpenBLAS picks its kernel by CPU (OPENBLAS_CORETYPE forces one): an SSE kernel, an AVX one
    and an AVX2/FMA one, each with one and two threads, stand in for different machines."""
    seen = []
    for coretype in ('Prescott', 'Sandybridge', 'Haswell'):
        for threads in ('1', '2'):
            env = dict(os.environ, OPENBLAS_CORETYPE=coretype, OPENBLAS_NUM_THREADS=threads)
            out = subprocess.run([sys.executable, '-c', _FINGERPRINT], env=env, check=True,
                                 capture_output=True, text=True, timeout=120).stdout
            seen.append(json.loads(out.strip().splitlines()[-1]))
    # the kernels really changed: a plain BLAS product gives other bits under some of them
    assert len({s['plain'] for s in seen}) >= 2, seen
    assert len({s['digest'] for s in seen}) == 1, seen


@pytest.mark.pure
def test_two_slices_keep_about_twice_the_slice_bits():
    rng = np.random.default_rng(6)
    A, B = rng.normal(size=(30, 4096)), rng.normal(size=(4096, 8))
    bound = np.abs(A) @ np.abs(B) * 2.0 ** (-2 * slice_bits(4096) + 2)
    assert np.all(np.abs(ordered_matmul(A, B, n_slices=2) - A @ B) <= bound)
    np.testing.assert_array_equal(ordered_matmul(split_rows(A, slice_bits(4096), 2), B, n_slices=2),
                                  ordered_matmul(A, B, n_slices=2))


@pytest.mark.pure
def test_the_compiled_split_of_large_matrices_gives_the_numpy_split_bit_for_bit(monkeypatch):
    import tactile_common.core.exact as exact
    rng = np.random.default_rng(8)
    A = _rows_of_mixed_scale(rng, 64, 1100)
    A[5] = 0.0
    for n_slices in (1, 2, 3):
        monkeypatch.setattr(exact, '_KERNEL_MIN_SIZE', 1 << 62)
        small = split_rows(A, slice_bits(1100), n_slices)
        monkeypatch.setattr(exact, '_KERNEL_MIN_SIZE', 1)
        large = split_rows(A, slice_bits(1100), n_slices)
        assert len(small.parts) == len(large.parts) == n_slices
        for p, q, u, v in zip(small.parts, large.parts, small.units, large.units, strict=True):
            np.testing.assert_array_equal(p, q)
            np.testing.assert_array_equal(u, v)
