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


def test_the_fastdds_profile_loads_unless_the_user_chose_otherwise(tmp_path):
    assert fastdds.profile_to_load({}, cwd=str(tmp_path)) == fastdds.PROFILE_PATH
    assert fastdds.profile_to_load({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'localhost'},
                                   cwd=str(tmp_path)) == fastdds.PROFILE_PATH
    for env in ({fastdds.PROFILE_ENV: 'off'}, {'FASTRTPS_DEFAULT_PROFILES_FILE': 'mine.xml'},
                {'FASTDDS_DEFAULT_PROFILES_FILE': 'mine.xml'},
                {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'},
                {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}):
        assert fastdds.profile_to_load(env, cwd=str(tmp_path)) is None, env
    (tmp_path / fastdds.CWD_PROFILE).write_text('<dds/>')
    assert fastdds.profile_to_load({}, cwd=str(tmp_path)) is None
    env = {}
    assert fastdds.apply_profile(env) in (None, fastdds.PROFILE_PATH)
    assert env.get('FASTRTPS_DEFAULT_PROFILES_FILE') in (None, fastdds.PROFILE_PATH)


def test_the_fastdds_profile_is_well_formed_xml_that_keeps_discovery_on_the_loopback():
    import xml.etree.ElementTree as ET
    root = ET.parse(fastdds.PROFILE_PATH).getroot()
    ns = {'d': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    udp = [t for t in root.iterfind('.//d:transport_descriptor', ns)
           if t.findtext('d:type', namespaces=ns) == 'UDPv4']
    assert udp and all(t.findtext('.//d:address', namespaces=ns) == '127.0.0.1' for t in udp)
    assert root.findtext('.//d:participant/d:rtps/d:useBuiltinTransports', namespaces=ns) == 'false'
def test_the_participant_count_reads_the_domains_bound_discovery_ports(tmp_path, monkeypatch):
    base = fastdds.PORT_BASE + fastdds.DOMAIN_GAIN * 3        # domain 3
    rows = [(base + 10, '07'), (base + 11, '07'),      # participant 0: discovery + user port
            (base + 12, '07'), (base + 14, '01'),      # participant 1; an established socket
            (base + 0, '07'),                          # the domain's multicast port
            (base + 250 + 10, '07')]                   # participant 0 of domain 4
    table = tmp_path / 'udp'
    table.write_text('  sl  local_address rem_address   st\n' + ''.join(
        f'   {i}: 00000000:{port:04X} 00000000:0000 {st} 0\n' for i, (port, st) in enumerate(rows)))
    assert fastdds.local_participants(3, (str(table),)) == 2
    assert fastdds.local_participants(3, (str(tmp_path / 'missing'),)) is None
    monkeypatch.setenv(fastdds.PARTICIPANT_COUNT_ENV, 'off')
    assert fastdds.local_participants(3, (str(table),)) is None
