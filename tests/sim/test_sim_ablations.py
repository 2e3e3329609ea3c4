"""The simulation ablation options: taxel radius (default pitch / 2 unchanged; a fixed radius on
coarse arrays) and press depth scaled with the taxel pitch (default 10 mm everywhere unchanged)."""
import numpy as np
import pytest

from tactile_sim.core.contact import press_batch
from tactile_sim.core.dataset import generate_dataset, scaled_press_depths
from tactile_sim.core.objects import load_object

pytestmark = pytest.mark.pure


def test_default_is_half_pitch_and_fixed_radius_changes_only_coarse_arrays():
    ball = load_object('volleyball')
    poses = np.array([[0.0, 0.0, 0.0], [6.0, 4.0, 10.0]])
    for n in (64, 8, 4):
        default = press_batch(ball, poses, n)
        np.testing.assert_array_equal(default, press_batch(ball, poses, n, taxel_radius=0.128 / n))
    # 64 x 64: pitch 4 mm, so R = 2 mm is the default
    np.testing.assert_array_equal(press_batch(ball, poses, 64),
                                  press_batch(ball, poses, 64, taxel_radius=0.002))
    # 4 x 4: smaller spheres reach less of the ball (taxel centres 45 mm from the axis)
    small, big = press_batch(ball, poses, 4, taxel_radius=0.002), press_batch(ball, poses, 4)
    assert small.sum() < big.sum()


def test_dataset_records_the_option_only_when_set():
    a = generate_dataset(objects=['tuna_can'], resolutions=(4,), perturbations=[0], progress=False)
    b = generate_dataset(objects=['tuna_can'], resolutions=(4,), perturbations=[0], progress=False,
                         taxel_radius=0.002)
    assert 'taxel_radius' not in a.meta and b.meta['taxel_radius'] == 0.002
    with pytest.raises(ValueError, match='taxel_radius'):
        press_batch(load_object('tuna_can'), [[0, 0, 0]], 4, taxel_radius=-1.0)


def test_scaled_press_depths_follow_the_pitch_up_to_the_travel():
    assert scaled_press_depths() == {64: 0.010, 32: 0.020, 16: 0.020, 8: 0.020, 4: 0.020, 2: 0.020,
                                     1: 0.020}
    assert scaled_press_depths((64, 128), depth=0.004) == {64: 0.004, 128: 0.002}


def test_dataset_press_depth_per_resolution():
    kw = dict(objects=['volleyball', 'tuna_can'], resolutions=(64, 4), perturbations=[0, 17],
              progress=False, seed=5)
    default = generate_dataset(**kw)
    scaled = generate_dataset(press_depth=scaled_press_depths((64, 4)), **kw)
    deep = generate_dataset(press_depth=0.020, **kw)
    assert scaled.raw[64].tobytes() == default.raw[64].tobytes()     # 10 mm on 64 x 64, as before
    assert scaled.raw[4].tobytes() == deep.raw[4].tobytes()           # 20 mm on 4 x 4
    assert scaled.clean[4].sum() > default.clean[4].sum()
    assert default.meta['press_depth'] == 0.010
    assert scaled.meta['press_depth'] == {'64': 0.010, '4': 0.020}
    with pytest.raises(ValueError, match=r'no depth for resolution\(s\) \[4\]'):
        generate_dataset(press_depth={64: 0.010}, **kw)
