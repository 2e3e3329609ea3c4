"""StampBuffer (tactile_classify.core.stamps): a frame's travel by stamp, bounded."""

import pytest

from tactile_classify.core.stamps import StampBuffer

pytestmark = pytest.mark.pure


def test_exact_stamps_match_and_others_do_not():
    b = StampBuffer(capacity=10)
    for k in range(5):
        b.add(1000 * k, k * 0.001)
    assert b.match(3000) == 0.003 and b.match(0) == 0.0
    assert b.match(3001) is None and b.match(10 ** 9) is None


def test_the_oldest_stamps_are_evicted_first_even_out_of_order():
    b = StampBuffer(capacity=3)
    for s in (30, 10, 20, 40):
        b.add(s, s)
    assert len(b) == 3 and b.evicted == 1
    assert b.match(10) is None and [b.match(s) for s in (20, 30, 40)] == [20, 30, 40]


def test_with_a_tolerance_the_nearest_stamp_within_it_matches():
    b = StampBuffer(capacity=10, tolerance_ns=500)
    b.add(1000, 'a')
    b.add(2000, 'b')
    assert b.match(1300) == 'a' and b.match(1700) == 'b' and b.match(1500) == 'a'
    assert b.match(2501) is None and b.match(499) is None   # (a tie goes to the earlier)
    b.add(2000, 'c')   # a repeated stamp: the newer value
    assert b.match(2000) == 'c' and len(b) == 2


@pytest.mark.parametrize('kw', [{'capacity': 0}, {'capacity': 2.5}, {'tolerance_ns': -1},
                                {'capacity': True}])
def test_bad_arguments_are_refused(kw):
    with pytest.raises(ValueError, match='must be an integer'):
        StampBuffer(**kw)
