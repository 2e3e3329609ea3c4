"""Small synthetic skin frames for the driver tests (no contact simulation)."""
import numpy as np

from tactile_bringup.fake_device import SkinFrames


def random_skin_frames(n_frames=12, n_side=8, seed=0) -> SkinFrames:
    """Distinct random forces per frame (0-0.02 N), labels obj0, obj1, obj2 in turn."""
    rng = np.random.default_rng(seed)
    images = (rng.random((n_frames, n_side, n_side)) * 0.02).astype(np.float32)
    return SkinFrames(images, [f'obj{k % 3}' for k in range(n_frames)])
