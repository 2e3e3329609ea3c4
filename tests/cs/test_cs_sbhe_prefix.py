"""The first k rows of an SBHE draw are the SBHE of m = k with the same seed (anytime decisions)."""

import numpy as np
import pytest

from tactile_cs.core.sbhe import make_operator

pytestmark = pytest.mark.pure


@pytest.mark.parametrize('seed', [0, 7])
def test_sbhe_rows_prefix_is_the_smaller_sbhe(seed):
    full = make_operator('sbhe', 4096, 64, 32, seed)
    x = np.random.default_rng(seed).random((3, 4096)).astype(np.float32)
    y = full.apply(x)
    for k in (1, 4, 16, 32):
        small = make_operator('sbhe', 4096, k, 32, seed)
        np.testing.assert_array_equal(small.to_dense(), full.to_dense()[:k])
        np.testing.assert_array_equal(small.apply(x), y[:, :k])


def test_stratified_sbhe_rows_are_not_prefixes():
    # its rows are drawn block by block, so a smaller m picks other blocks
    full = make_operator('sbhe_stratified', 4096, 64, 32, 0)
    small = make_operator('sbhe_stratified', 4096, 16, 32, 0)
    assert not np.array_equal(small.to_dense(), full.to_dense()[:16])
