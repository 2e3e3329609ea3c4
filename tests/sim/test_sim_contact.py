"""The BubbleTouch contact rule (tactile_sim.core.contact) against closed forms and a brute
force."""

import numpy as np
import pytest

from tactile_sim.core.contact import press, press_batch, press_sequence
from tactile_sim.core.spheres import SphereObject

pytestmark = pytest.mark.pure

SIZE = 0.256


def taxel_xy(n):
    """Taxel centres per docs/ARCHITECTURE.md: col along +x, row along -y, centred."""
    pitch = SIZE / n
    idx = np.arange(n) - (n - 1) / 2
    x = np.broadcast_to(idx[None, :] * pitch, (n, n))
    y = np.broadcast_to(-idx[:, None] * pitch, (n, n))
    return x, y


def brute_force(centers, radii, n, depth, travel=0.020):
    """Every taxel against every sphere, float64 (the rule of fact sheet 1.3)."""
    x, y = taxel_xy(n)
    half = SIZE / n / 2
    a = radii[:, None, None] + half
    rho2 = (x[None] - centers[:, 0, None, None]) ** 2 + (y[None] - centers[:, 1, None, None]) ** 2
    cand = rho2 < a ** 2
    h = np.where(cand, centers[:, 2, None, None] + np.sqrt(np.where(cand, a ** 2 - rho2, 0.0)),
                 -np.inf)
    g = h.max(axis=0)
    top = np.max(centers[:, 2] + radii)
    return np.clip(depth - (top + half - g), 0.0, travel)


def asymmetric_object():
    """An L of spheres, far from the array edges, with no rotational symmetry."""
    pts = ([(x, 0.0) for x in np.arange(-0.03, 0.031, 0.004)]
           + [(-0.03, y) for y in np.arange(0.004, 0.04, 0.004)])
    centers = np.array([(x, y, 0.0) for x, y in pts] + [(0.03, 0.0, 0.004)])
    return SphereObject('ell', centers, np.full(len(centers), 0.005))


def test_single_sphere_matches_closed_form():
    r, x0, y0, z0, p = 0.03, 0.030, 0.020, 0.05, 0.010
    img = press([[x0, y0, z0]], [r], 64, p)
    x, y = taxel_xy(64)
    a = r + SIZE / 128
    rho2 = (x - x0) ** 2 + (y - y0) ** 2
    expected = np.where(rho2 < a * a,
                        np.maximum(0.0, p - (a - np.sqrt(np.maximum(a * a - rho2, 0.0)))), 0.0)
    assert img.dtype == np.float32 and img.shape == (64, 64)
    np.testing.assert_allclose(img, expected, rtol=0, atol=1e-9)
    # +x moves the peak to higher columns, +y to lower rows.
    row, col = np.unravel_index(np.argmax(img), img.shape)
    assert col > 32 and row < 31
    # Contact radius at depth p: rho < sqrt(a^2 - (a - p)^2).
    assert (img > 0).sum() == np.sum(rho2 < a * a - (a - p) ** 2)


def test_flat_top_gives_exactly_press_depth_under_footprint():
    n, p = 32, 0.007
    x, y = taxel_xy(n)
    rows, cols = slice(10, 20), slice(5, 25)
    r = 0.003
    centers = np.column_stack([x[rows, cols].ravel(), y[rows, cols].ravel(), np.full(200, 0.1 - r)])
    img = press(centers, np.full(len(centers), r), n, p)
    assert np.all(np.abs(img[rows, cols] - np.float32(p)) <= 1e-9)
    outside = np.ones((n, n), bool)
    outside[8:22, 3:27] = False  # two taxels beyond the footprint is out of reach (r + R < 2 pitch)
    assert np.all(img[outside] == 0)


def test_dense_box_top_is_nearly_flat():
    # A 1.5 mm sphere grid (the ICRA boxes): the envelope dips < 0.2 mm between spheres.
    g = np.arange(-0.04, 0.0401, 0.0015)
    xx, yy = np.meshgrid(g, g)
    centers = np.column_stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)])
    img = press(centers, np.full(len(centers), 0.0015), 64, 0.01)
    inner = img[28:36, 28:36]
    assert inner.min() > 0.0098 and inner.max() <= np.float32(0.01)


@pytest.mark.parametrize('n', [64, 17, 8, 2, 1])
def test_kernel_matches_brute_force(n):
    rng = np.random.default_rng(3)
    centers = rng.uniform([-0.14, -0.14, 0.0], [0.14, 0.14, 0.03], size=(300, 3))
    radii = rng.uniform(0.001, 0.02, size=300)
    np.testing.assert_allclose(press(centers, radii, n, 0.012),
                               brute_force(centers, radii, n, 0.012), rtol=0, atol=1e-8)


@pytest.mark.parametrize('k', [1, 3])
def test_offset_of_k_pitches_shifts_image_by_k_taxels(k):
    obj = asymmetric_object()
    pitch_mm = 256 / 64
    imgs = press_batch(obj, [[0, 0, 0], [k * pitch_mm, 0, 0], [0, k * pitch_mm, 0]], 64)
    assert imgs[0].sum() > 0
    np.testing.assert_allclose(imgs[1], np.roll(imgs[0], k, axis=1), atol=1e-7)    # +x: +k columns
    np.testing.assert_allclose(imgs[2], np.roll(imgs[0], -k, axis=0), atol=1e-7)   # +y: -k rows


def test_rotation_by_90_degrees_rotates_image_counterclockwise():
    obj = asymmetric_object()
    imgs = press_batch(obj, [[0, 0, 0], [0, 0, 90], [0, 0, 180]], 32)
    np.testing.assert_allclose(imgs[1], np.rot90(imgs[0], 1), atol=1e-6)
    np.testing.assert_allclose(imgs[2], np.rot90(imgs[0], 2), atol=1e-6)
    assert not np.allclose(imgs[1], imgs[0], atol=1e-6)


def test_batch_equals_single_press_of_transformed_object():
    obj = asymmetric_object()
    poses = np.array([[2.0, 4.0, 5.0], [10.0, 0.0, 45.0], [-3.0, 7.5, -20.0]])
    batch = press_batch(obj, poses, 64, 0.008)
    for pose, img in zip(poses, batch):
        moved = obj.transformed(pose[0] * 1e-3, pose[1] * 1e-3, np.deg2rad(pose[2]))
        np.testing.assert_allclose(img, press(moved.centers, moved.radii, 64, 0.008), atol=1e-8)


def test_deformation_never_exceeds_travel_and_scales_with_stiffness():
    rng = np.random.default_rng(0)
    centers = rng.uniform(-0.05, 0.05, size=(500, 3))
    radii = rng.uniform(0.002, 0.01, size=500)
    img = press(centers, radii, 64, 0.020, travel=0.020)
    assert img.max() <= np.float32(0.020) and img.min() >= 0
    assert img.max() == pytest.approx(0.020, abs=1e-3)  # the top sphere sits under a taxel's reach
    np.testing.assert_allclose(press(centers, radii, 64, 0.02, stiffness=3.0), 3.0 * img, rtol=1e-6)


def test_zero_depth_and_out_of_reach_give_no_force():
    assert not press([[0, 0, 0]], [0.02], 64, 0.0).any()
    assert not press([[0.5, 0.5, 0]], [0.02], 64, 0.01).any()    # object beside the array


def test_single_taxel_array_reads_the_press_depth():
    img = press([[0.0, 0.0, 0.0]], [0.05], 1, 0.004)
    assert img.shape == (1, 1) and img[0, 0] == np.float32(0.004)


def test_press_sequence_frames_equal_single_presses():
    obj = asymmetric_object()
    depths = np.arange(1, 21) / 1000.0
    seq = press_sequence(obj, 16, depths, pose=(2.0, 0.0, 10.0))
    assert seq.shape == (20, 16, 16) and seq.dtype == np.float32
    moved = obj.transformed(0.002, 0.0, np.deg2rad(10.0))
    for d, frame in zip(depths, seq):
        np.testing.assert_allclose(frame, press(moved.centers, moved.radii, 16, d), atol=1e-8)
    assert np.all(np.diff(seq.sum(axis=(1, 2))) >= 0)


@pytest.mark.parametrize('n_side', [0, -3, 2.5, True, '8'])
def test_bad_array_side_is_rejected(n_side):
    with pytest.raises(ValueError, match='n_side'):
        press([[0, 0, 0]], [0.01], n_side)


@pytest.mark.parametrize('depth', [0.021, -0.001, float('nan')])
def test_bad_press_depth_is_rejected_with_its_value(depth):
    with pytest.raises(ValueError, match='press_depth') as e:
        press([[0, 0, 0]], [0.01], 8, depth)
    assert repr(depth) in str(e.value)


def test_bad_geometry_is_rejected():
    with pytest.raises(ValueError, match='NaN'):
        press([[0, 0, np.nan]], [0.01], 8)
    with pytest.raises(ValueError, match='shape'):
        press([[0, 0]], [0.01], 8)
    with pytest.raises(ValueError, match='radii'):
        press([[0, 0, 0]], [-0.01], 8)
    with pytest.raises(ValueError, match='poses'):
        press_batch(asymmetric_object(), [[0, 0]], 8)
    with pytest.raises(ValueError, match='press_depth'):
        press_sequence(asymmetric_object(), 8, [0.001, 0.03])


def test_one_pose_batch_equals_the_same_pose_inside_a_larger_batch():
    # A single pose runs the serial kernel, several the parallel one: same bytes.
    obj = asymmetric_object()
    poses = np.array([[4.0, 2.0, 35.0], [0.0, 0.0, 0.0]])
    assert press_batch(obj, poses[:1], 64).tobytes() == press_batch(obj, poses, 64)[:1].tobytes()


def test_tangent_taxels_are_not_candidates():
    # Dyadic geometry (pitch 2^-8 m, R = r = 2^-9 m) makes the four neighbours exactly tangent:
    # rho = r + R, which the strict rule excludes.
    n, size = 64, 0.25
    pitch = size / n
    x = (20 - (n - 1) / 2) * pitch
    y = -(10 - (n - 1) / 2) * pitch
    img = press([[x, y, 0.0]], [pitch / 2], n, 0.01, array_size=size)
    assert img[10, 20] == np.float32(0.01)
    assert np.count_nonzero(img) == 1

