"""A fake skin on a pseudo-terminal (os.openpty) for the driver tests (their ROS graph is the
suite's ``graph`` fixture, tests/conftest.py)."""

import os
import threading

import pytest

from tactile_bringup.fake_device import FakeDevice, open_pty, stream


class PtySkin:
    """A fake device on a fresh pty (optionally behind a symlink), written by a thread."""

    def __init__(self, device: FakeDevice, link=None):
        self.device = device
        self.master, self.slave, self.path = open_pty(link)
        self.sent = []
        self._thread = None
        self._stop = threading.Event()
        self.error = None

    def send(self, n_frames: int, rate_hz: float = 500.0, wait: bool = False):
        def run():
            try:
                stream(self.device, self.master, rate_hz, n_frames, self._stop, self.sent.append)
            except OSError as exc:   # unplugged while writing
                self.error = exc
        self._thread = threading.Thread(target=run, daemon=True)
        self._thread.start()
        if wait:
            self.join()
        return self

    def write(self, data: bytes):
        os.write(self.master, data)

    def join(self, timeout=30.0):
        if self._thread is not None:
            self._thread.join(timeout)
            assert not self._thread.is_alive(), 'fake device writer is stuck'

    def unplug(self):
        """Close the master side (what a driver sees when a USB device is pulled)."""
        self._stop.set()
        self.join()
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass

    @property
    def intact(self):
        return [s for s in self.sent if s.intact and s.payload_type != 3]


@pytest.fixture
def pty_skins():
    made = []

    def make(device, link=None):
        skin = PtySkin(device, link)
        made.append(skin)
        return skin
    yield make
    for skin in made:
        skin.unplug()
