"""The taxel-radius ablation option: default pitch / 2 unchanged; a fixed radius on coarse arrays."""
import numpy as np
import pytest

from tactile_sim.core.contact import press_batch
from tactile_sim.core.dataset import generate_dataset
from tactile_sim.core.objects import load_object


def test_default_is_half_pitch_and_fixed_radius_changes_only_coarse_arrays():
    ball = load_object('volleyball')
    poses = np.array([[0.0, 0.0, 0.0], [6.0, 4.0, 10.0]])
    for n in (64, 8, 4):
        default = press_batch(ball, poses, n)
        np.testing.assert_array_equal(default, press_batch(ball, poses, n, taxel_radius=0.128 / n))
    # 64 x 64: pitch 4 mm, so R = 2 mm is the default
    np.testing.assert_array_equal(press_batch(ball, poses, 64), press_batch(ball, poses, 64, taxel_radius=0.002))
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
