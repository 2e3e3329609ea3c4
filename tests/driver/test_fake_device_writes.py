"""The fake skin's writes watch its stop event: a line nobody reads never holds it past a stop,
and the bytes it reports are the bytes that went out."""

import os
import threading

import pytest

from tactile_bringup.fake_device import open_pty, write_all

pytestmark = pytest.mark.pure


def drain(fd: int) -> int:
    """Read everything buffered on ``fd`` without blocking; -> bytes read."""
    os.set_blocking(fd, False)
    total = 0
    while True:
        try:
            chunk = os.read(fd, 1 << 16)
        except BlockingIOError:
            return total
        if not chunk:
            return total
        total += len(chunk)


def test_a_write_into_a_full_line_gives_up_at_stop_and_returns_what_went_out():
    master, slave, _ = open_pty()
    try:
        data = b'\x55' * 4_000_000          # far more than a pty buffers
        stop = threading.Event()
        timer = threading.Timer(0.3, stop.set)
        timer.start()
        n = write_all(master, data, stop)
        timer.join()
        assert 0 < n < len(data)
        assert drain(slave) == n
        assert os.get_blocking(master)      # the caller's file descriptor is left as it was
    finally:
        os.close(master)
        os.close(slave)


def test_without_stop_everything_is_written():
    master, slave, _ = open_pty()
    try:
        assert write_all(master, b'\x01\x02\x03' * 100) == 300
        assert drain(slave) == 300
    finally:
        os.close(master)
        os.close(slave)
