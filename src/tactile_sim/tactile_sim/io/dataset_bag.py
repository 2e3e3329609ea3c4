"""TactileDataset <-> rosbag2 directory (metadata version 9, MCAP storage), written with
``rosbags``.

Layout (all stamps deterministic: observation ``k`` at ``STAMP_BASE_NS + k * STAMP_STEP_NS``,
shared by every topic of that observation; log time = header stamp):

============================  ===========================  ==================================
topic                         type                         content
============================  ===========================  ==================================
``/dataset/info``             ``std_msgs/msg/String``      one JSON message (stamp of obs. 0):
                                                           format + version, class names,
                                                           resolutions, K, exact poses and
                                                           perturbation indices, meta, sha256
                                                           of the content (see below)
``/dataset/label``            ``std_msgs/msg/Header``      ``frame_id`` = class id
``/dataset/pose``             ``geometry_msgs/msg/         position x, y (m), yaw quaternion;
                              PoseStamped``                ``frame_id`` = ``tactile_skin``
``/dataset/r{N}/image``       ``sensor_msgs/msg/Image``    raw (noisy) forces, 32FC1 N x N, N
``/dataset/r{N}/image_clean`` ``sensor_msgs/msg/Image``    noiseless forces, 32FC1 N x N, N
============================  ===========================  ==================================

The bag is written into a hidden sibling directory and renamed into place only when complete.

rosbags writes MCAP chunk CRCs of 0, so the info message carries its own checksums: ``sha256`` maps
each image topic to the sha256 hex of its ``(K, N, N)`` '<f4' C-order array, ``/dataset/label`` to
that of the ``(K,)`` '<i8' label indices, ``poses`` / ``perturbation`` to those of the ``(K, 3)``
'<f8' / ``(K,)`` '<i8' arrays and ``meta`` to that of ``json.dumps(meta, sort_keys=True)``. The
reader recomputes them, so a flipped bit in the payload is an error, not different forces.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from tactile_common.core.errors import InvalidFileError
from tactile_sim.core.dataset import TactileDataset

FORMAT = 'tactile_sim.dataset'
# 1: no content checksums (refused: cannot be verified). 2 was never written: the reliability
# tests use it as the "future version" probe. 3: info carries the 'sha256' dict.
FORMAT_VERSION = 3
FRAME_ID = 'tactile_skin'
STAMP_BASE_NS = 1_000_000_000 * 1_000_000_000   # 1e9 s: a fixed, clearly synthetic epoch
STAMP_STEP_NS = 10_000_000                       # 10 ms between observations
INFO_TOPIC = '/dataset/info'
LABEL_TOPIC = '/dataset/label'
POSE_TOPIC = '/dataset/pose'
STRING, HEADER, POSE, IMAGE = ('std_msgs/msg/String', 'std_msgs/msg/Header',
                               'geometry_msgs/msg/PoseStamped', 'sensor_msgs/msg/Image')
_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
_MIN_CDR_BYTES = 16  # no serialized Header / PoseStamped / Image is shorter


def image_topic(n: int, clean: bool = False) -> str:
    """Topic of the ``n x n`` images (raw, or noiseless with ``clean``)."""
    return f'/dataset/r{n}/image_clean' if clean else f'/dataset/r{n}/image'


def _stamp(ns: int):
    sec, nanosec = divmod(ns, 1_000_000_000)
    return _TYPESTORE.types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec)


def _array_sha256(a, dtype: str) -> str:
    """sha256 hex of ``a`` as C-order bytes of ``dtype`` (e.g. '<f4' for (K, N, N) images)."""
    return hashlib.sha256(np.ascontiguousarray(a, dtype=dtype)).hexdigest()


def _json_sha256(obj) -> str:
    """sha256 hex of ``json.dumps(obj, sort_keys=True)`` (``obj`` as decoded from JSON)."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode('utf-8')).hexdigest()


def _content_sha256(ds: TactileDataset) -> dict:
    """The ``sha256`` dict of the info message: content name -> hex digest (see module doc)."""
    sums = {image_topic(n, clean): _array_sha256((ds.clean if clean else ds.raw)[n], '<f4')
            for n in ds.resolutions for clean in (False, True)}
    sums[LABEL_TOPIC] = _array_sha256(ds.labels, '<i8')
    sums['poses'] = _array_sha256(ds.poses, '<f8')
    sums['perturbation'] = _array_sha256(ds.perturbation, '<i8')
    # hash meta as the reader will see it (e.g. tuples become lists, int keys strings)
    sums['meta'] = _json_sha256(json.loads(json.dumps(ds.meta)))
    return sums


def _info_json(ds: TactileDataset) -> str:
    return json.dumps({
        'format': FORMAT,
        'format_version': FORMAT_VERSION,
        'class_names': list(ds.class_names),
        'resolutions': list(ds.resolutions),
        'n_observations': len(ds),
        'stamp_base_ns': STAMP_BASE_NS,
        'stamp_step_ns': STAMP_STEP_NS,
        'poses': ds.poses.tolist(),
        'perturbation': ds.perturbation.tolist(),
        'meta': ds.meta,
        'sha256': _content_sha256(ds),
    }, sort_keys=True)


def _write(ds: TactileDataset, tmp: Path) -> None:
    t = _TYPESTORE.types
    serialize = _TYPESTORE.serialize_cdr
    with Writer(tmp, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        info = w.add_connection(INFO_TOPIC, STRING, typestore=_TYPESTORE)
        label = w.add_connection(LABEL_TOPIC, HEADER, typestore=_TYPESTORE)
        pose = w.add_connection(POSE_TOPIC, POSE, typestore=_TYPESTORE)
        images = [(w.add_connection(image_topic(n, clean), IMAGE, typestore=_TYPESTORE),
                   np.ascontiguousarray((ds.clean if clean else ds.raw)[n], dtype='<f4'))
                  for n in ds.resolutions for clean in (False, True)]
        w.write(info, STAMP_BASE_NS, serialize(t[STRING](data=_info_json(ds)), STRING))
        for k in range(len(ds)):
            ns = STAMP_BASE_NS + k * STAMP_STEP_NS
            header = t[HEADER](stamp=_stamp(ns), frame_id=FRAME_ID)
            w.write(label, ns, serialize(t[HEADER](stamp=_stamp(ns),
                                                   frame_id=ds.class_names[ds.labels[k]]), HEADER))
            dx, dy, rot = ds.poses[k]
            yaw = math.radians(rot)
            msg = t[POSE](header=header, pose=t['geometry_msgs/msg/Pose'](
                position=t['geometry_msgs/msg/Point'](x=dx * 1e-3, y=dy * 1e-3, z=0.0),
                orientation=t['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                              w=math.cos(yaw / 2))))
            w.write(pose, ns, serialize(msg, POSE))
            for conn, stack in images:
                n = stack.shape[1]
                img = t[IMAGE](header=header, height=n, width=n, encoding='32FC1', is_bigendian=0,
                               step=4 * n, data=stack[k].reshape(-1).view(np.uint8))
                w.write(conn, ns, serialize(img, IMAGE))


def write_dataset_bag(dataset: TactileDataset, path, *, overwrite: bool = False) -> Path:
    """Write ``dataset`` as a rosbag2 directory (metadata v9, MCAP) at ``path``; returns the path.

    The bag is built in a hidden sibling directory and renamed into place at the end, so a failed or
    interrupted write never leaves a complete-looking bag at ``path``. With ``overwrite`` an
    existing bag directory (one containing ``metadata.yaml``) is replaced; anything else is never
    deleted.

    Raises:
        ValueError: ``path`` exists (without ``overwrite``, or is not a bag) or cannot be written.
    """
    path = Path(path)
    if path.exists() or path.is_symlink():
        if not overwrite:
            raise ValueError(f'{path}: already exists (pass overwrite=True / --overwrite to '
                             'replace it)')
        if not (path.is_dir() and (path / 'metadata.yaml').is_file()):
            raise ValueError(f'{path}: exists and is not a rosbag2 directory; refusing to '
                             'overwrite it')
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ValueError(f'{path}: cannot create parent directory ({e.strerror or e})') from None
    if not os.access(path.parent, os.W_OK | os.X_OK):
        raise ValueError(f'{path}: parent directory {path.parent} is not writable')
    # The bag is built as <parent>/.<name>.partial-<pid>/<name> so that its storage file is already
    # called <name>.mcap (rosbags names it after the directory) when it is renamed into place.
    staging = path.parent / f'.{path.name}.partial-{os.getpid()}'
    old = path.parent / f'.{path.name}.old-{os.getpid()}'
    shutil.rmtree(staging, ignore_errors=True)
    try:
        staging.mkdir()
        _write(dataset, staging / path.name)
        if path.exists():
            path.rename(old)
        (staging / path.name).rename(path)
    except BaseException:
        if old.exists() and not path.exists():
            old.rename(path)
        raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    shutil.rmtree(old, ignore_errors=True)
    return path


def _decode_info(bag: Path, reader: Reader):
    """The validated info message (a :class:`~tactile_sim.io.dataset_info_schema.DatasetInfo`)."""
    from tactile_common.core.schema import validate
    from tactile_sim.io.dataset_info_schema import DatasetInfo, describe

    conns = [c for c in reader.connections if c.topic == INFO_TOPIC]
    if len(conns) != 1 or conns[0].msgtype != STRING:
        raise InvalidFileError(bag, f'missing or mistyped {INFO_TOPIC} ({STRING}); not a tactile '
                                    'dataset bag')
    msgs = list(reader.messages(connections=conns))
    if len(msgs) != 1:
        raise InvalidFileError(bag,
                               f'{INFO_TOPIC} must hold exactly one message, found {len(msgs)}')
    try:
        info = json.loads(_TYPESTORE.deserialize_cdr(msgs[0][2], STRING).data)
    except (ValueError, TypeError, IndexError, AssertionError) as e:
        raise InvalidFileError(bag, f'{INFO_TOPIC} is not valid JSON ({e})') from None
    return validate(DatasetInfo, info, describe, bag)


def _check_sha256(bag: Path, info, name: str, digest: str) -> None:
    """Compare the recomputed ``digest`` of content ``name`` with the one the info message holds."""
    if name not in info.sha256:
        raise InvalidFileError(bag, f'{INFO_TOPIC}: no sha256 for {name}')
    if info.sha256[name] != digest:
        raise InvalidFileError(bag, f'{name}: content checksum mismatch (the bag is corrupt)')


def _check_storage_size(bag: Path, k: int, sizes) -> None:
    """Refuse a declared K the storage cannot hold, before K-sized arrays are allocated.

    Lower bound, in bytes: every observation has a label and a pose message and, per loaded side
    ``n``, two images of ``4 n^2`` bytes of float32; each CDR message is >= 16 bytes (encapsulation,
    stamp, string length). The storage is every file of the bag directory but metadata.yaml; this
    holds because dataset bags are written uncompressed.
    """
    need = k * (2 * _MIN_CDR_BYTES + sum(2 * (_MIN_CDR_BYTES + 4 * n * n) for n in sizes))
    size = sum(f.stat().st_size for f in bag.iterdir() if f.is_file() and f.name != 'metadata.yaml')
    if need > size:
        raise InvalidFileError(bag, f'declares {k} observations but the storage holds only {size} '
                                    f'bytes (at least {need} needed)')


def _observation_index(bag, topic, ns, base, step, k) -> int:
    i, rem = divmod(ns - base, step)
    if rem or not 0 <= i < k:
        raise InvalidFileError(bag, f'{topic}: timestamp {ns} ns is not an observation stamp')
    return i


def read_dataset_bag(path, resolutions=None) -> TactileDataset:
    """Load a bag written by :func:`write_dataset_bag`, validating it.

    Args:
        path: the bag directory.
        resolutions: array sides to load (``None``: all in the bag). Other image topics are skipped.

    Raises:
        InvalidFileError: naming the bag, for a missing/unreadable bag, missing topics or wrong
            types, an unknown info format version, inconsistent message counts or stamps, images
            of the wrong encoding/shape, requested resolutions the bag lacks, more declared
            observations than the storage can hold, or content that fails its sha256.
    """
    bag = Path(path)
    if not (bag / 'metadata.yaml').is_file():
        raise InvalidFileError(bag, 'not a rosbag2 directory (no metadata.yaml)')
    try:
        reader = Reader(bag)
        reader.open()
    except Exception as e:  # rosbags raises several unrelated types for corrupt bags
        raise InvalidFileError(bag, f'cannot open bag ({type(e).__name__}: {e})') from None
    try:
        return _read(bag, reader, resolutions)
    except InvalidFileError:
        raise
    except Exception as e:
        raise InvalidFileError(bag, f'corrupt bag ({type(e).__name__}: {e})') from None
    finally:
        reader.close()


def _read(bag: Path, reader: Reader, resolutions) -> TactileDataset:
    info = _decode_info(bag, reader)
    k = info.n_observations
    base, step = info.stamp_base_ns, info.stamp_step_ns
    class_names = tuple(info.class_names)
    in_bag = list(info.resolutions)
    wanted = in_bag if resolutions is None else [int(n) for n in resolutions]
    missing = [n for n in wanted if n not in in_bag]
    if missing:
        raise InvalidFileError(bag, f'resolutions {missing} not in bag (it has {in_bag})')
    by_topic = {c.topic: c for c in reader.connections}
    expected = {LABEL_TOPIC: HEADER, POSE_TOPIC: POSE}
    for n in wanted:
        expected[image_topic(n)] = IMAGE
        expected[image_topic(n, clean=True)] = IMAGE
    for topic, msgtype in expected.items():
        conn = by_topic.get(topic)
        if conn is None:
            raise InvalidFileError(bag, f'missing topic {topic}')
        if conn.msgtype != msgtype:
            raise InvalidFileError(bag, f'{topic} has type {conn.msgtype}, expected {msgtype}')
        if conn.msgcount != k:
            raise InvalidFileError(bag, f'{topic} has {conn.msgcount} messages, expected {k} (one '
                                        'per observation)')

    _check_storage_size(bag, k, wanted)
    labels = np.full(k, -1, dtype=np.int64)
    yaw_xy = np.full((k, 3), np.nan)
    arrays = {topic: np.full((k, n, n), np.nan, dtype=np.float32)
              for n in wanted for topic in (image_topic(n), image_topic(n, clean=True))}
    sizes = {topic: int(topic.split('/')[2][1:]) for topic in arrays}
    index = {name: i for i, name in enumerate(class_names)}
    deserialize = _TYPESTORE.deserialize_cdr
    for conn, ns, data in reader.messages(connections=[by_topic[t] for t in expected]):
        topic = conn.topic
        i = _observation_index(bag, topic, ns, base, step, k)
        if topic in arrays:
            msg = deserialize(data, IMAGE)
            n = sizes[topic]
            if (msg.encoding != '32FC1' or msg.height != n or msg.width != n or msg.step != 4 * n
                    or msg.is_bigendian or msg.data.size != 4 * n * n):
                raise InvalidFileError(bag, f'{topic}: expected 32FC1 little-endian {n} x {n} '
                                            f'(step {4 * n}), got {msg.encoding} {msg.height} x '
                                            f'{msg.width} step {msg.step}')
            arrays[topic][i] = msg.data.view('<f4').reshape(n, n)
        elif topic == LABEL_TOPIC:
            name = deserialize(data, HEADER).frame_id
            if name not in index:
                raise InvalidFileError(bag,
                                       f'{topic}: label {name!r} is not one of the class names')
            labels[i] = index[name]
        else:
            p = deserialize(data, POSE).pose
            yaw_xy[i] = (p.position.x, p.position.y,
                         2.0 * math.atan2(p.orientation.z, p.orientation.w))

    if (labels < 0).any():
        raise InvalidFileError(bag, f'{LABEL_TOPIC}: observations '
                                    f'{np.flatnonzero(labels < 0)[:5].tolist()} have no label '
                                    '(duplicate stamps)')
    poses = np.asarray(info.poses, dtype=np.float64)
    if poses.shape != (k, 3):
        raise InvalidFileError(bag,
                               f'{INFO_TOPIC}: poses have shape {poses.shape}, expected ({k}, 3)')
    expected_xyyaw = np.column_stack([poses[:, 0] * 1e-3, poses[:, 1] * 1e-3,
                                      np.deg2rad(poses[:, 2])])
    err = np.abs(yaw_xy - expected_xyyaw)
    err[:, 2] = np.abs((yaw_xy[:, 2] - expected_xyyaw[:, 2] + math.pi) % (2 * math.pi) - math.pi)
    if not (err <= 1e-9).all():
        raise InvalidFileError(bag, f'{POSE_TOPIC} disagrees with the poses in {INFO_TOPIC} (or '
                                    'has gaps)')
    for topic, a in arrays.items():
        if np.isnan(a).any():
            raise InvalidFileError(bag, f'{topic}: missing observations or NaN values')
        _check_sha256(bag, info, topic, _array_sha256(a, '<f4'))
    perturbation = np.asarray(info.perturbation, dtype=np.int64)
    _check_sha256(bag, info, LABEL_TOPIC, _array_sha256(labels, '<i8'))
    _check_sha256(bag, info, 'poses', _array_sha256(poses, '<f8'))
    _check_sha256(bag, info, 'perturbation', _array_sha256(perturbation, '<i8'))
    _check_sha256(bag, info, 'meta', _json_sha256(info.meta))
    try:
        return TactileDataset(
            class_names=class_names, labels=labels, poses=poses, perturbation=perturbation,
            raw={n: arrays[image_topic(n)] for n in wanted},
            clean={n: arrays[image_topic(n, clean=True)] for n in wanted},
            meta=info.meta)
    except ValueError as e:
        raise InvalidFileError(bag, f'inconsistent content ({e})') from None
