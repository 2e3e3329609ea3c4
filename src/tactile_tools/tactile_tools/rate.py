"""Message rate over a sliding window that notices when a topic goes silent (pure, no rclpy)."""

from __future__ import annotations

from collections import deque

import numpy as np


class RateMeter:
    """Rate over the last ``window_s`` seconds of arrival times (ns, one clock throughout).

    Unlike a meter that only forgets old arrivals when a new one comes, :meth:`report` takes the
    current time: arrivals older than the window are dropped then, and a topic with nothing for
    ``max(silence_s, 3 mean periods)`` is reported as silent instead of with its last average.
    """

    def __init__(self, window_s: float, silence_s: float = 1.0):
        self.window_ns = int(window_s * 1e9)
        self.silence_ns = int(silence_s * 1e9)
        self.times: deque[int] = deque()
        self.last_ns: int | None = None
        self.total = 0

    def add(self, t_ns: int) -> None:
        self.times.append(t_ns)
        self.last_ns = t_ns
        self.total += 1
        self._evict(t_ns)

    def _evict(self, now_ns: int) -> None:
        while self.times and now_ns - self.times[0] > self.window_ns:
            self.times.popleft()

    def silent_for(self, now_ns: int) -> float | None:
        """Seconds since the last message if the topic counts as silent at ``now_ns``, else None."""
        if self.last_ns is None:
            return None
        gap = now_ns - self.last_ns
        limit = self.silence_ns
        if len(self.times) >= 2:
            period = (self.times[-1] - self.times[0]) / (len(self.times) - 1)
            limit = max(limit, 3 * period)
        return gap / 1e9 if gap > limit else None

    def report(self, now_ns: int | None = None) -> str:
        """``average rate: ... Hz`` with period min/max/std over the window; ``no message for
        X s`` once silent; ``no message yet`` before the first one."""
        if now_ns is not None:
            silent = self.silent_for(now_ns)
            self._evict(now_ns)
            if silent is not None:
                return f'no message for {silent:.1f} s'
        if self.last_ns is None:
            return 'no message yet'
        if len(self.times) < 2:
            return 'no new messages'
        dt = np.diff(np.fromiter(self.times, dtype=np.int64)) / 1e9
        return (f'average rate: {1.0 / dt.mean():.3f} Hz  min: {dt.min():.5f} s  '
                f'max: {dt.max():.5f} s  std dev: {dt.std():.5f} s  window: {len(self.times)}')
