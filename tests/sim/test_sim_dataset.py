"""Perturbation grid, noise, coarse signals and generate_dataset (tactile_sim.core.dataset)."""

import numpy as np
import pytest

from tactile_sim.core.contact import press_batch
from tactile_sim.core.dataset import (
    ICRA17_DEPTHS,
    RESOLUTIONS,
    TactileDataset,
    add_noise,
    block_average,
    generate_dataset,
    perturbation_grid,
    press_sequence,
)
from tactile_sim.core.spheres import SphereObject

pytestmark = pytest.mark.pure

PERTURBATIONS = [0, 1, 11, 359]


def ball():
    return SphereObject('ball', [[0.0, 0.0, 0.0]], [0.05])


def slab():
    g = np.arange(-0.03, 0.0301, 0.0015)
    xx, yy = np.meshgrid(g, g[:20])
    c = np.column_stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)])
    return SphereObject('slab', c, np.full(len(c), 0.0015))


@pytest.fixture(scope='module')
def small():
    return generate_dataset([ball(), slab()], RESOLUTIONS, perturbations=PERTURBATIONS, seed=7,
                            progress=False)


def test_perturbation_grid_is_the_papers_360_in_documented_order():
    g = perturbation_grid()
    assert g.shape == (360, 3) and g.dtype == np.float64
    np.testing.assert_array_equal(np.unique(g[:, 0]), np.arange(0, 11, 2))
    np.testing.assert_array_equal(np.unique(g[:, 2]), np.arange(0, 46, 5))
    np.testing.assert_array_equal(g[:11], [[0, 0, r] for r in range(0, 46, 5)] + [[0, 2, 0]])
    np.testing.assert_array_equal(g[60], [2, 0, 0])      # dx outer: 6 dy x 10 rot per dx
    assert len(np.unique(g, axis=0)) == 360


def test_dataset_shapes_order_and_labels(small):
    k = 2 * len(PERTURBATIONS)
    assert len(small) == k and small.class_names == ('ball', 'slab')
    np.testing.assert_array_equal(small.labels, [0] * 4 + [1] * 4)
    np.testing.assert_array_equal(small.perturbation, PERTURBATIONS * 2)
    np.testing.assert_array_equal(small.poses, np.tile(perturbation_grid()[PERTURBATIONS], (2, 1)))
    assert small.resolutions == RESOLUTIONS
    for n in RESOLUTIONS:
        assert small.raw[n].shape == small.clean[n].shape == (k, n, n)
        assert small.raw[n].dtype == small.clean[n].dtype == np.float32
    assert small.meta['seed'] == 7 and small.meta['press_depth'] == 0.01
    assert small.meta['sources'] == {'ball': 'primitive', 'slab': 'primitive'}


def test_each_resolution_is_its_own_simulated_array(small):
    poses = perturbation_grid()[PERTURBATIONS]
    for n in RESOLUTIONS:
        np.testing.assert_array_equal(small.clean[n][4:], press_batch(slab(), poses, n, 0.01))
    # The 1 x 1 taxel (R = 128 mm) sits over the ball's top: it reads the full press depth.
    assert small.clean[1][0, 0, 0] == np.float32(0.01)


def test_same_seed_same_bytes_different_seed_different_noise(small):
    again = generate_dataset([ball(), slab()], RESOLUTIONS, perturbations=PERTURBATIONS, seed=7,
                             progress=False, workers=1)
    other = generate_dataset([ball(), slab()], RESOLUTIONS, perturbations=PERTURBATIONS, seed=8,
                             progress=False)
    for n in RESOLUTIONS:
        assert again.raw[n].tobytes() == small.raw[n].tobytes()
        assert again.clean[n].tobytes() == small.clean[n].tobytes()
        assert other.clean[n].tobytes() == small.clean[n].tobytes()
        assert other.raw[n].tobytes() != small.raw[n].tobytes()
    assert again.meta == small.meta


def test_noise_of_a_resolution_does_not_depend_on_the_others(small):
    only8 = generate_dataset([ball(), slab()], [8], perturbations=PERTURBATIONS, seed=7,
                             progress=False)
    assert only8.raw[8].tobytes() == small.raw[8].tobytes()


def test_noise_statistics_before_clipping():
    clean = np.full((200, 64, 64), 0.01, dtype=np.float32)
    noisy = add_noise(clean, 0.001, (0.0, 0.02), np.random.default_rng(0))
    assert noisy.dtype == np.float32
    assert abs(noisy.mean() - 0.01) < 2e-5
    assert noisy.std() == pytest.approx(0.001, rel=0.01)


def test_noise_is_clipped_to_the_taxel_range():
    clean = np.concatenate([np.zeros(50_000), np.full(50_000, 0.02)]).astype(np.float32)
    noisy = add_noise(clean, 0.001, (0.0, 0.02), np.random.default_rng(1))
    assert noisy.min() == 0.0 and noisy.max() == np.float32(0.02)
    assert 0.45 < np.mean(noisy[:50_000] == 0) < 0.55      # half of the zero readings clip to 0
    assert 0.45 < np.mean(noisy[50_000:] == np.float32(0.02)) < 0.55


def test_raw_signal_is_noisy_clean_within_range(small):
    diff = small.raw[64].astype(np.float64) - small.clean[64]
    assert 0.0005 < diff.std() < 0.0011       # sigma 0.001, less after clipping at 0
    assert small.raw[64].min() >= 0 and small.raw[64].max() <= np.float32(0.02)


def test_block_average_means_blocks():
    rng = np.random.default_rng(2)
    img = rng.random((3, 64, 64)).astype(np.float32)
    for n in RESOLUTIONS:
        b = 64 // n
        out = block_average(img, n)
        assert out.shape == (3, n, n) and out.dtype == np.float32
        i, j = n // 2, max(0, n // 2 - 1)
        assert out[1, i, j] == pytest.approx(img[1, i * b:(i + 1) * b, j * b:(j + 1) * b].mean(),
                                             rel=1e-6)
    np.testing.assert_allclose(block_average(img, 1)[:, 0, 0], img.mean(axis=(1, 2)), rtol=1e-6)
    with pytest.raises(ValueError, match='dividing 64'):
        block_average(img, 3)
    with pytest.raises(ValueError, match='shape'):
        block_average(img[0], 8)


def test_press_sequence_ends_at_the_icra_press():
    assert len(ICRA17_DEPTHS) == 100 and ICRA17_DEPTHS[-1] == 0.01 and ICRA17_DEPTHS[0] == 1e-4
    seq = press_sequence(slab(), 64, ICRA17_DEPTHS)
    np.testing.assert_array_equal(seq[-1], press_batch(slab(), [[0, 0, 0]], 64, 0.01)[0])


@pytest.mark.parametrize('kwargs, match', [
    ({'resolutions': [0]}, 'resolutions'),
    ({'resolutions': [8, 8]}, 'duplicates'),
    ({'press_depth': 0.03}, 'press_depth'),
    ({'press_depth': -0.001}, 'press_depth'),
    ({'noise_sigma': -1.0}, 'sigma'),
    ({'force_range': (0.02, 0.0)}, 'force_range'),
    ({'seed': -1}, 'seed'),
    ({'perturbations': [360]}, 'perturbation'),
    ({'perturbations': np.zeros((2, 2))}, 'perturbations'),
    ({'workers': 0}, 'workers'),
])
def test_bad_arguments_are_rejected(kwargs, match):
    args = {'resolutions': [4], 'perturbations': [0], 'progress': False, **kwargs}
    with pytest.raises(ValueError, match=match):
        generate_dataset([ball()], **args)


def test_bad_objects_are_rejected():
    with pytest.raises(ValueError, match='unique'):
        generate_dataset([ball(), ball()], [4], perturbations=[0], progress=False)
    with pytest.raises(ValueError, match='SphereObject'):
        generate_dataset([3], [4], perturbations=[0], progress=False)


def test_custom_poses_are_used_verbatim():
    poses = np.array([[1.0, -2.0, 30.0], [0.0, 0.0, 0.0]])
    ds = generate_dataset([slab()], [16], perturbations=poses, progress=False)
    np.testing.assert_array_equal(ds.poses, poses)
    np.testing.assert_array_equal(ds.perturbation, [0, 1])
    assert ds.meta['perturbation_grid'] is False


def test_dataset_validates_its_arrays():
    with pytest.raises(ValueError, match='float32'):
        TactileDataset(('a',), [0], [[0, 0, 0]], [0], {2: np.zeros((1, 2, 2))},
                       {2: np.zeros((1, 2, 2))})
    with pytest.raises(ValueError, match='labels'):
        TactileDataset(('a',), [1], [[0, 0, 0]], [0], {}, {})


def test_catalogue_objects_by_name():
    objects = pytest.importorskip('tactile_sim.core.objects')
    ds = generate_dataset(['racquetball', 'tuna_can'], [8], perturbations=[0], progress=False)
    assert ds.class_names == ('racquetball', 'tuna_can') and ds.clean[8].max() > 0
    assert set(ds.meta['sources']) == {'racquetball', 'tuna_can'}
    assert 'racquetball' in objects.CLASS_NAMES
    with pytest.raises(ValueError, match='no_such_object'):
        generate_dataset(['no_such_object'], [8], perturbations=[0], progress=False)
