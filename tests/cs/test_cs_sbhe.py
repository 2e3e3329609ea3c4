"""SBHE and alternative measurement operators: definition, fast paths, determinism, coverage."""

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse
from hypothesis import given, settings
from hypothesis import strategies as st

from tactile_cs.core.sbhe import KINDS, MeasurementOperator, make_operator

pytestmark = pytest.mark.pure

PAPER_M = (1024, 256, 64, 16, 4, 1)


def reference_sbhe(n, m, block_size, seed):
    """Q_m W P_n built densely from scipy.linalg.hadamard and the documented draw order."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    perm = rng.permutation(n)
    rows = rng.permutation(n)[:m]
    # (P x)[j] = x[perm[j]]; sparse only to keep the product cheap.
    p = scipy.sparse.csr_matrix((np.ones(n), (np.arange(n), perm)), shape=(n, n))
    h = scipy.linalg.hadamard(block_size) / np.sqrt(block_size)
    w = scipy.sparse.block_diag([h] * (n // block_size), format='csr')
    return (w[rows] @ p).toarray()


@pytest.mark.parametrize('n,block_size,m', [(4096, 32, 64), (4096, 32, 1365), (1024, 32, 1),
                                              (1024, 32, 31), (1024, 32, 33), (1024, 32, 1024),
                                              (256, 16, 16), (256, 16, 200), (64, 64, 5)])
def test_dense_equals_scipy_hadamard_reference(n, block_size, m):
    op = make_operator('sbhe', n=n, m=m, block_size=block_size, seed=7)
    np.testing.assert_array_equal(op.to_dense(), reference_sbhe(n, m, block_size, 7))


@pytest.mark.parametrize('m', PAPER_M + (1365,))
def test_orthonormal_rows_and_unit_lipschitz(m):
    op = make_operator('sbhe', m=m, seed=1)
    # Phi Phi^T = I through the fast paths (they equal the dense matrix, tested above) ...
    np.testing.assert_allclose(op.apply(op.adjoint(np.eye(m))), np.eye(m), atol=1e-12)
    if m <= 256:                    # ... and densely where that is cheap
        d = op.to_dense()
        np.testing.assert_allclose(d @ d.T, np.eye(m), atol=1e-12)
    assert op.lipschitz == 1.0


@pytest.mark.parametrize('kind,m', [(kind, m) for kind in ('sbhe', 'sbhe_stratified')
                                    for m in (1, 16, 33, 256, 257, 1365)]
                         + [(kind, m) for kind in ('gaussian', 'bernoulli') for m in (1, 33)])
@pytest.mark.parametrize('dtype', [np.float32, np.float64])
def test_fast_paths_equal_dense(kind, m, dtype):
    op = make_operator(kind, m=m, seed=3)
    d = op.to_dense()
    rng = np.random.default_rng(0)
    x = rng.random((5, 4096)).astype(dtype)
    y = rng.standard_normal((5, m)).astype(dtype)
    tol = dict(rtol=1e-5, atol=1e-5) if dtype == np.float32 else dict(rtol=1e-12, atol=1e-12)
    assert op.apply(x).dtype == dtype and op.adjoint(y).dtype == dtype
    np.testing.assert_allclose(op.apply(x), x.astype(np.float64) @ d.T, **tol)
    np.testing.assert_allclose(op.adjoint(y), y.astype(np.float64) @ d, **tol)
    # A single frame gives the same numbers as the same frame inside a batch.
    np.testing.assert_allclose(op.apply(x[2]), op.apply(x)[2], **tol)
    np.testing.assert_allclose(op.adjoint(y[2]), op.adjoint(y)[2], **tol)
    assert op.apply(x[2]).shape == (m,) and op.adjoint(y[2]).shape == (4096,)


@pytest.mark.parametrize('kind,m', [('sbhe', 1), ('sbhe', 64), ('sbhe', 1365),
                                    ('sbhe_stratified', 300), ('gaussian', 40)])
def test_fused_gradient_equals_dense(kind, m):
    # Phi^T (Phi x - y), the recovery's inner step.
    op = make_operator(kind, m=m, seed=8)
    d = op.to_dense()
    rng = np.random.default_rng(1)
    x, y = rng.random((3, 4096)), rng.standard_normal((3, m))
    np.testing.assert_allclose(op._normal_residual(x, y), (x @ d.T - y) @ d, atol=1e-12)


def test_integer_input_gives_float64():
    op = make_operator('sbhe', m=64, seed=0)
    x = np.arange(4096)
    assert op.apply(x).dtype == np.float64
    np.testing.assert_allclose(op.apply(x), op.to_dense() @ x, rtol=1e-12)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2 ** 32), m=st.integers(1, 4096), a=st.floats(-3, 3),
       b=st.floats(-3, 3))
def test_linearity_and_adjoint_identity(seed, m, a, b):
    op = make_operator('sbhe', m=m, seed=seed)
    rng = np.random.default_rng(seed)
    x1, x2 = rng.standard_normal((2, 4096))
    y = rng.standard_normal(m)
    np.testing.assert_allclose(op.apply(a * x1 + b * x2), a * op.apply(x1) + b * op.apply(x2),
                               atol=1e-10)
    assert np.isclose(op.apply(x1) @ y, x1 @ op.adjoint(y), rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize('kind', KINDS)
def test_same_seed_identical_bytes_different_seed_differs(kind):
    a = make_operator(kind, m=256, seed=11)
    b = make_operator(kind, m=256, seed=11)
    c = make_operator(kind, m=256, seed=12)
    assert a.to_dense().tobytes() == b.to_dense().tobytes()
    assert a.spec == b.spec
    x = np.random.default_rng(0).random(4096)
    assert a.apply(x).tobytes() == b.apply(x).tobytes()
    assert a.spec.checksum != c.spec.checksum
    assert not np.array_equal(a.to_dense(), c.to_dense())


def test_documented_draw_order_for_stratified():
    n, b, m = 4096, 32, 200
    rng = np.random.default_rng(np.random.SeedSequence(5))
    perm = rng.permutation(n)
    q, r = divmod(m, n // b)
    counts = np.full(n // b, q)
    counts[rng.permutation(n // b)[:r]] += 1
    rows = np.concatenate([k * b + rng.permutation(b)[:c] for k, c in enumerate(counts) if c])
    h = scipy.linalg.hadamard(b) / np.sqrt(b)
    ref = np.zeros((m, n))
    for i, row in enumerate(rows):
        blk, rr = divmod(row, b)
        ref[i, perm[blk * b:(blk + 1) * b]] = h[rr]
    np.testing.assert_array_equal(make_operator('sbhe_stratified', m=m, seed=5).to_dense(), ref)


@pytest.mark.parametrize('m', [1, 2, 4, 16, 40, 64, 100, 127, 128, 129, 256, 1024])
def test_coverage_bound_many_seeds(m):
    bound = 32 * min(m, 4096 // 32)
    for seed in range(40):
        op = make_operator('sbhe', m=m, seed=seed)
        used = op.taxels_used()
        assert used.size <= bound
        assert used.size % 32 == 0 and np.all(np.diff(used) > 0)
        if seed < 3:
            np.testing.assert_array_equal(used,
                                          np.flatnonzero(np.any(op.to_dense() != 0, axis=0)))


def test_m64_uses_at_most_half_the_taxels():
    sizes = [make_operator('sbhe', m=64, seed=s).taxels_used().size for s in range(200)]
    assert max(sizes) <= 2048
    # Uniform row selection rarely hits 64 distinct blocks (expected ~1626 taxels, fact sheet).
    assert 1450 < np.mean(sizes) < 1800


@pytest.mark.parametrize('m', [1, 4, 16, 64, 100, 128, 129, 256, 1024])
def test_stratified_coverage_exact(m):
    for seed in range(10):
        op = make_operator('sbhe_stratified', m=m, seed=seed)
        assert op.taxels_used().size == 32 * min(m, 128)
        if seed == 0:
            np.testing.assert_allclose(op.apply(op.adjoint(np.eye(m))), np.eye(m), atol=1e-12)
        rows_per_block = np.bincount(op._rows // 32, minlength=128)
        assert rows_per_block.max() - rows_per_block.min() <= 1


def test_dense_kinds_definition():
    g = make_operator('gaussian', m=128, seed=2)
    d = g.to_dense()
    assert g.spec.block_size == 4096
    assert abs(d.std() * np.sqrt(4096) - 1) < 0.01 and abs(d.mean() * np.sqrt(4096)) < 0.01
    assert g.taxels_used().size == 4096
    bern = make_operator('bernoulli', m=64, seed=2).to_dense()
    np.testing.assert_array_equal(np.abs(bern), np.full((64, 4096), 1 / 64.0))
    # Lipschitz constant = largest eigenvalue of Phi^T Phi.
    assert np.isclose(g.lipschitz, np.linalg.eigvalsh(d @ d.T)[-1], rtol=1e-6)


@pytest.mark.parametrize('kwargs,match', [
    (dict(kind='dct'), 'unknown measurement kind'),
    (dict(n=4100), 'not divisible by block_size'),
    (dict(block_size=24, n=4800), 'power of two'),
    (dict(m=4097), r'm must be in \[1, n=4096\]'),
    (dict(m=0), 'm must be in'),
    (dict(m=64.0), 'm must be an integer'),
    (dict(m=True), 'm must be an integer'),
    (dict(n='4096'), 'n must be an integer'),
    (dict(seed=-1), 'seed must be in'),
    (dict(seed=1.5), 'seed must be an integer'),
    (dict(n=10 ** 12), 'n must be in'),
    (dict(kind='gaussian', n=4096, m=4096 * 2), 'm must be in'),
])
def test_bad_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_operator(**kwargs)


def test_bad_signals():
    op = make_operator('sbhe', m=16, seed=0)
    with pytest.raises(ValueError, match=r'shape \(4096,\) or \(k, 4096\), got \(4095,\)'):
        op.apply(np.zeros(4095))
    with pytest.raises(ValueError, match=r'got \(2, 2, 4096\)'):
        op.apply(np.zeros((2, 2, 4096)))
    with pytest.raises(ValueError, match='NaN or Inf'):
        op.apply(np.r_[np.nan, np.zeros(4095)])
    with pytest.raises(ValueError, match='NaN or Inf'):
        op.adjoint(np.r_[np.inf, np.zeros(15)])
    with pytest.raises(ValueError, match='shape \\(16,\\)'):
        op.adjoint(np.zeros(17))
    with pytest.raises(ValueError, match='real numbers'):
        op.apply(np.zeros(4096, dtype=complex))


def test_never_stores_dense_matrix():
    op = make_operator('sbhe', m=4096, seed=0)
    assert isinstance(op, MeasurementOperator)
    assert all(np.asarray(v).size <= 2 * 4096 for v in vars(op).values()
               if isinstance(v, np.ndarray))


@pytest.mark.parametrize('b', [1, 2, 4, 32, 256])
def test_sylvester_hadamard_is_scipys(b):
    from tactile_cs.core.sbhe import sylvester_hadamard
    np.testing.assert_array_equal(sylvester_hadamard(b), scipy.linalg.hadamard(b))
