"""Device time -> ROS time: stamp each frame with its acquisition instant on the host clock.

The skin stamps a frame with its own clock ``d`` (ns) when it samples the taxels; the driver sees
the frame complete at host time ``r``. Then ``r = d + offset + delay`` with an unknown clock
``offset`` and a transport ``delay >= 0`` (bytes on the wire, USB polling, OS scheduling) that
varies from frame to frame and is occasionally large (a descheduled reader). Stamping with ``r``
would put that jitter into every stamp; stamping with ``d + offset`` does not.

Estimate (the one-way "minimum filter" of NTP / ``cuckoo_time_translator``-style drivers):
``offset_hat = min(r_k - d_k)`` over the frames of the last ``window_s`` seconds of device time.
Because every delay is >= 0, the minimum is the sample with the least delay, so the estimate is
``offset + min delay``: it is never too early (a mapped stamp is never later than the moment
the driver received the frame) and delay spikes do not move it at all. What remains:

- a constant bias equal to the smallest delay seen (at least the wire time of one frame:
  ``bytes * 10 / baud``, e.g. 16 ms for a 64 x 64 float frame at 1 Mbaud, ~0 through a pty);
  subtract a known constant with ``latency_ns`` if the skin's latency has been measured;
- clock skew: the device and host oscillators differ by up to ~100 ppm, so the offset drifts by
  up to 100 us per second; a finite window lets the estimate follow it with an error of at most
  ``skew * window_s`` (1 ms for 100 ppm and 10 s).

A device reset (its clock jumps back) or a jump of device time against host time by more than
``jump_ns`` restarts the estimate (``resets`` counts them). Stamps are strictly increasing and
never later than the frame's arrival (both hold because a serial line delivers in order).
"""

from __future__ import annotations

from collections import deque


class DeviceClockMapper:
    """Maps device timestamps (ns) to host timestamps (ns) with a sliding-window minimum.

    Args:
        window_s: device-time span of the samples the minimum is taken over (s).
        jump_ns: a disagreement between elapsed device time and elapsed host time larger than
            this (ns) is a clock jump (device reset, reconnect) and restarts the estimate.
        latency_ns: known constant acquisition-to-arrival latency subtracted from every stamp.
    """

    def __init__(self, window_s: float = 10.0, jump_ns: int = 1_000_000_000, latency_ns: int = 0):
        if window_s <= 0:
            raise ValueError(f'window_s must be positive, got {window_s}')
        self.window_ns = int(window_s * 1e9)
        self.jump_ns = int(jump_ns)
        self.latency_ns = int(latency_ns)
        self.resets = 0
        # (device_ns, offset_ns), offsets increasing
        self._samples: deque[tuple[int, int]] = deque()
        # (device_ns, receive_ns) of the previous frame
        self._last: tuple[int, int] | None = None
        self._last_stamp = -1

    def reset(self) -> None:
        """Forget every sample (e.g. after a reconnect: the device may have rebooted)."""
        self._samples.clear()
        self._last = None

    @property
    def offset_ns(self) -> int | None:
        """Current estimate of ``host - device`` (ns), or None before the first frame."""
        return self._samples[0][1] if self._samples else None

    def update(self, device_ns: int, receive_ns: int) -> int:
        """Add the frame received at host time ``receive_ns`` with device stamp ``device_ns``;
        return its host stamp (ns)."""
        return self.update_many((device_ns,), receive_ns)[0]

    def update_many(self, device_ns, receive_ns: int) -> list[int]:
        """Stamps of the frames that completed in one read (all seen at ``receive_ns``).

        Every frame adds its sample first and all are then stamped with the resulting minimum:
        earlier frames of the chunk really arrived before ``receive_ns``, so the last frame's
        sample is the tightest, and stamping each frame as it is added would give two frames
        the stamp ``receive_ns``.
        """
        for d in device_ns:
            self._add(int(d), int(receive_ns))
        offset = self._samples[0][1] - self.latency_ns
        stamps = []
        for d in device_ns:
            # strictly increasing (no two frames share a stamp), but never later than the arrival
            stamp = min(max(int(d) + offset, self._last_stamp + 1), receive_ns)
            self._last_stamp = stamp
            stamps.append(stamp)
        return stamps

    def _add(self, device_ns: int, receive_ns: int) -> None:
        if self._last is not None:
            d_dev = device_ns - self._last[0]
            d_host = receive_ns - self._last[1]
            # backwards is a device reset; a disagreement beyond jump_ns a clock jump
            if d_dev < 0 or abs(d_dev - d_host) > self.jump_ns:
                self.resets += 1
                self._samples.clear()
        self._last = (device_ns, receive_ns)
        offset = receive_ns - device_ns
        samples = self._samples
        while samples and samples[-1][1] >= offset:   # monotonic deque: O(1) amortised minimum
            samples.pop()
        samples.append((device_ns, offset))
        while samples[0][0] < device_ns - self.window_ns:
            samples.popleft()
