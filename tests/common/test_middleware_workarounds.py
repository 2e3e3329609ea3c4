"""Every middleware workaround is listed once, with its upstream reference, the versions it
applies to, its switch and the code that does it; the switches work."""

from __future__ import annotations

import importlib
import time

import pytest

from tactile_common.ros import middleware
from tactile_common.ros.middleware import fastdds

pytestmark = pytest.mark.pure


def test_each_workaround_names_upstream_versions_switch_and_an_existing_implementation():
    rows = middleware.all_workarounds()
    assert len({w.name for w in rows}) == len(rows) >= 6
    for w in rows:
        assert w.problem and w.upstream and w.applies_to and w.switch, w
        for ref in w.where.split(','):
            module, _, attr = ref.strip().split(' ')[0].partition('.')
            mod = importlib.import_module(f'tactile_common.ros.middleware.{module}')
            assert hasattr(mod, attr), f'{w.name}: {ref} does not exist'


def test_the_port_file_clean_up_can_be_switched_off(tmp_path, monkeypatch):
    port = tmp_path / f'fastrtps_port{fastdds.PORT_BASE + 11}'
    port.write_bytes(b'')
    later = time.time() + 10
    monkeypatch.setenv(fastdds.SHM_CLEANUP_ENV, 'off')
    assert fastdds.remove_stale_empty_ports(0, str(tmp_path), now=later) == []
    monkeypatch.setenv(fastdds.SHM_CLEANUP_ENV, 'on')
    assert fastdds.remove_stale_empty_ports(0, str(tmp_path), now=later) == [port.name]
