"""Match a frame to a value sent beside it on another topic by acquisition stamp (pure).

A depth-binned classifier needs, per measurement frame, the arm's travel at that frame; the
travel comes on its own topic with the frame's stamp. :class:`StampBuffer` keeps the latest
values by stamp (bounded: the oldest stamps go first) and finds a frame's value: the one of
the same stamp, or with a tolerance the nearest within it (an arm sampled on another clock).
"""

from __future__ import annotations

import bisect
import numbers

__all__ = ['StampBuffer']


class StampBuffer:
    """``add(stamp_ns, value)``; ``match(stamp_ns)`` -> the value, or None when none is close.

    Args:
        capacity: values kept (the smallest stamps are evicted first).
        tolerance_ns: 0 = the exact stamp; > 0: the nearest stamp at most this far.
    """

    def __init__(self, capacity: int = 2000, tolerance_ns: int = 0):
        for name, v, lo in (('capacity', capacity, 1), ('tolerance_ns', tolerance_ns, 0)):
            if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < lo:
                raise ValueError(f'{name} must be an integer >= {lo}, got {v!r}')
        self.capacity, self.tolerance_ns = int(capacity), int(tolerance_ns)
        self._stamps: list[int] = []      # sorted
        self._values: dict[int, object] = {}
        self.evicted = 0

    def __len__(self) -> int:
        return len(self._stamps)

    def add(self, stamp_ns: int, value) -> None:
        if stamp_ns in self._values:      # a repeated stamp: the newer value wins
            self._values[stamp_ns] = value
            return
        # stamps come mostly in order: insort is an append then
        bisect.insort(self._stamps, stamp_ns)
        self._values[stamp_ns] = value
        if len(self._stamps) > self.capacity:
            del self._values[self._stamps.pop(0)]
            self.evicted += 1

    def match(self, stamp_ns: int):
        value = self._values.get(stamp_ns)
        if value is not None or self.tolerance_ns == 0:
            return value
        i = bisect.bisect_left(self._stamps, stamp_ns)
        near = [s for s in self._stamps[max(i - 1, 0):i + 1]
                if abs(s - stamp_ns) <= self.tolerance_ns]
        if not near:
            return None
        return self._values[min(near, key=lambda s: (abs(s - stamp_ns), s))]
