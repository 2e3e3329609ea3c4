"""Dataset rosbag2 (MCAP) writer/loader, the object figure and the ``generate`` CLI."""

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from tactile_common.core.errors import InvalidFileError
from tactile_sim.cli import generate
from tactile_sim.core.dataset import generate_dataset
from tactile_sim.core.spheres import SphereObject
from tactile_sim.io.dataset_bag import read_dataset_bag, write_dataset_bag
from tactile_sim.io.figures import object_figure

pytestmark = pytest.mark.pure

RES = (64, 8, 1)


def ball():
    return SphereObject('ball', [[0.0, 0.0, 0.0]], [0.05])


def bar():
    x = np.arange(-0.06, 0.0601, 0.002)
    return SphereObject('bar', np.column_stack([x, np.zeros_like(x), np.zeros_like(x)]),
                        np.full(len(x), 0.004))


@pytest.fixture(scope='module')
def ds():
    return generate_dataset([ball(), bar()], RES, perturbations=[0, 7, 200], seed=3, progress=False)


@pytest.fixture(scope='module')
def bag(ds, tmp_path_factory):
    return write_dataset_bag(ds, tmp_path_factory.mktemp('bags') / 'small')


def assert_same(a, b):
    assert a.class_names == b.class_names and a.meta == b.meta
    for name in ('labels', 'poses', 'perturbation'):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert sorted(a.raw) == sorted(b.raw)
    for n in a.raw:
        assert (a.raw[n].tobytes() == b.raw[n].tobytes()
                and a.clean[n].tobytes() == b.clean[n].tobytes())


def test_round_trip_through_the_loader(ds, bag):
    assert_same(read_dataset_bag(bag), ds)


def test_loader_can_skip_resolutions(ds, bag):
    only = read_dataset_bag(bag, resolutions=[8])
    assert only.resolutions == (8,) and only.raw[8].tobytes() == ds.raw[8].tobytes()
    with pytest.raises(InvalidFileError, match=r'small: resolutions \[32\] not in bag'):
        read_dataset_bag(bag, resolutions=[32])


def test_independent_rosbags_reader_decodes_every_topic(ds, bag):
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    k = len(ds)
    seen = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types['/dataset/info'] == 'std_msgs/msg/String'
        assert types['/dataset/label'] == 'std_msgs/msg/Header'
        assert types['/dataset/pose'] == 'geometry_msgs/msg/PoseStamped'
        for conn, t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            seen.setdefault(conn.topic, []).append((t, msg))
    assert len(seen['/dataset/info']) == 1
    info = json.loads(seen['/dataset/info'][0][1].data)
    assert info['class_names'] == ['ball', 'bar'] and info['n_observations'] == k
    stamps = [t for t, _ in seen['/dataset/label']]
    assert stamps == sorted(stamps) and len(set(stamps)) == k
    for n in RES:
        for suffix, images in (('image', ds.raw[n]), ('image_clean', ds.clean[n])):
            msgs = seen[f'/dataset/r{n}/{suffix}']
            assert [t for t, _ in msgs] == stamps  # one message per observation, shared stamps
            for i, (t, m) in enumerate(msgs):
                assert (m.encoding, m.height, m.width, m.step, m.is_bigendian) == ('32FC1', n, n,
                                                                                   4 * n, 0)
                assert m.header.frame_id == 'tactile_skin'
                assert m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == t
                assert m.data.tobytes() == images[i].astype('<f4').tobytes()
    assert [m.frame_id for _, m in seen['/dataset/label']] == [ds.class_names[i] for i in ds.labels]
    for (_t, m), pose in zip(seen['/dataset/pose'], ds.poses, strict=True):
        assert (m.pose.position.x == pytest.approx(pose[0] * 1e-3)
                and m.pose.position.y == pytest.approx(pose[1] * 1e-3))
        assert 2 * np.degrees(np.arctan2(m.pose.orientation.z,
                                         m.pose.orientation.w)) == pytest.approx(pose[2])


def test_mcap_file_has_the_ros2_profile(bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(next(bag.glob('*.mcap')), 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        first = next(reader.iter_decoded_messages(topics=['/dataset/r8/image']))
        assert first.decoded_message.encoding == '32FC1'


def test_same_dataset_gives_identical_bag_bytes(ds, tmp_path):
    a = write_dataset_bag(ds, tmp_path / 'a' / 'bag')
    b = write_dataset_bag(ds, tmp_path / 'b' / 'bag')
    files = sorted(p.name for p in a.iterdir())
    assert files == sorted(p.name for p in b.iterdir()) and 'bag.mcap' in files
    for name in files:
        assert (a / name).read_bytes() == (b / name).read_bytes()
    assert sorted(p.name for p in (tmp_path / 'a').iterdir()) == ['bag']     # no staging leftovers


def test_existing_path_needs_overwrite(ds, tmp_path):
    target = write_dataset_bag(ds, tmp_path / 'bag')
    with pytest.raises(ValueError, match='already exists'):
        write_dataset_bag(ds, target)
    write_dataset_bag(ds, target, overwrite=True)
    assert_same(read_dataset_bag(target), ds)
    (tmp_path / 'notabag').mkdir()
    with pytest.raises(ValueError, match='not a rosbag2 directory'):
        write_dataset_bag(ds, tmp_path / 'notabag', overwrite=True)


def test_unwritable_path_is_a_clear_error(ds, tmp_path):
    (tmp_path / 'file').write_text('x')
    with pytest.raises(ValueError, match='cannot create parent directory'):
        write_dataset_bag(ds, tmp_path / 'file' / 'sub' / 'bag')


def test_interrupted_write_leaves_no_bag(ds, tmp_path, monkeypatch):
    real_write = Writer.write
    calls = []

    def failing(self, *args):
        calls.append(1)
        if len(calls) == 10:
            raise KeyboardInterrupt('simulated interruption')
        return real_write(self, *args)

    old = write_dataset_bag(ds, tmp_path / 'kept')
    monkeypatch.setattr(Writer, 'write', failing)
    with pytest.raises(KeyboardInterrupt):
        write_dataset_bag(ds, tmp_path / 'new')
    calls.clear()
    with pytest.raises(KeyboardInterrupt):
        write_dataset_bag(ds, old, overwrite=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ['kept']        # nothing half-written
    monkeypatch.undo()
    assert_same(read_dataset_bag(old), ds)                                # the old bag survived


def rewrite(src, dst, skip=lambda topic, i: False, edit=None, version=None, drop=()):
    """Copy a bag message by message, dropping or editing some (for loader validation tests)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    counts = {}
    with Reader(src) as r, Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}
        for c in r.connections:
            if c.topic not in drop:
                conns[c.id] = w.add_connection(c.topic, c.msgtype, typestore=store)
        for c, t, raw in r.messages(connections=[c for c in r.connections if c.id in conns]):
            i = counts[c.topic] = counts.get(c.topic, -1) + 1
            if skip(c.topic, i):
                continue
            if c.topic == '/dataset/info' and version is not None:
                info = json.loads(store.deserialize_cdr(raw, c.msgtype).data)
                info['format_version'] = version
                raw = store.serialize_cdr(store.types[c.msgtype](data=json.dumps(info)), c.msgtype)
            if edit is not None and c.topic == edit[0] and i == 0:
                msg = store.deserialize_cdr(raw, c.msgtype)
                raw = store.serialize_cdr(edit[1](msg), c.msgtype)
            w.write(conns[c.id], t, raw)
    return dst


@pytest.mark.parametrize('how, match', [
    ({'drop': ['/dataset/pose']}, 'missing topic /dataset/pose'),
    ({'drop': ['/dataset/info']}, 'missing or mistyped /dataset/info'),
    ({'skip': lambda topic, i: topic == '/dataset/info'}, 'exactly one message, found 0'),
    ({'skip': lambda topic, i: topic == '/dataset/label'}, '/dataset/label has 0 messages'),
    ({'skip': lambda topic, i: topic == '/dataset/r8/image' and i == 2},
     'has 5 messages, expected 6'),
    ({'version': 99}, 'format_version 99 is not supported'),
    ({'edit': ('/dataset/r8/image_clean', lambda m: setattr(m, 'encoding', 'mono8') or m)},
     'expected 32FC1'),
    ({'edit': ('/dataset/label', lambda m: setattr(m, 'frame_id', 'teapot') or m)},
     "label 'teapot'"),
])
def test_loader_rejects_broken_bags(bag, tmp_path, how, match):
    broken = rewrite(bag, tmp_path / 'broken', **how)
    with pytest.raises(InvalidFileError, match=match) as e:
        read_dataset_bag(broken)
    assert 'broken' in str(e.value)


def test_loader_rejects_non_bags(tmp_path):
    with pytest.raises(InvalidFileError, match='no metadata.yaml'):
        read_dataset_bag(tmp_path)
    (tmp_path / 'metadata.yaml').write_text('garbage: [')
    with pytest.raises(InvalidFileError, match='cannot open bag'):
        read_dataset_bag(tmp_path)


def test_object_figure_writes_a_png(ds, tmp_path):
    out = object_figure(ds, path=tmp_path / 'fig' / 'objects.png')
    data = out.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 5000
    images = np.stack([ds.clean[64][0]] * 16)
    object_figure(images, [f'object_{i}' for i in range(16)], tmp_path / 'grid.png')
    with pytest.raises(ValueError, match='one class name per image'):
        object_figure(images, ['a'], tmp_path / 'bad.png')


def test_cli_reports_user_errors_with_exit_code_2(tmp_path, capsys):
    (tmp_path / 'exists').mkdir()
    assert generate.main(['--out', str(tmp_path / 'exists'), '--quiet']) == 2
    assert 'already exists' in capsys.readouterr().err
    assert generate.main(['--out', str(tmp_path / 'x'), '--resolutions', '0', '--quiet']) == 2
    assert 'resolutions must be integers >= 1' in capsys.readouterr().err
    assert not (tmp_path / 'x').exists()


def test_cli_generates_a_small_catalogue_bag(tmp_path, capsys):
    pytest.importorskip('tactile_sim.core.objects')
    out = tmp_path / 'data' / 'bag'
    assert generate.main(['--out', str(out), '--objects', 'racquetball', 'tuna_can',
                          '--resolutions', '64', '4', '--quiet']) == 0
    line = capsys.readouterr().out
    assert '720 observations' in line and 'presses/s' in line
    loaded = read_dataset_bag(out)
    assert loaded.class_names == ('racquetball', 'tuna_can') and loaded.resolutions == (64, 4)
    assert Path(tmp_path / 'data' / 'bag_objects.png').is_file()
    assert generate.main(['--out', str(out), '--objects', 'no_such_object', '--quiet',
                          '--overwrite']) == 2
