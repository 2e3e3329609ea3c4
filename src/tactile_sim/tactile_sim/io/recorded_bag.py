"""A bag recorded from the live graph (``record``) -> ``TactileDataset`` for training.

Images (``sensor_msgs/Image`` 32FC1 N x N) are matched to true labels (``std_msgs/Header``,
``frame_id`` = class id) by exact header stamp; poses (``geometry_msgs/PoseStamped``) likewise
when present. Pure Python (rosbags), no rclpy.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from tactile_common.core.errors import InvalidFileError

IMAGE_TOPIC = '/tactile/image'
LABEL_TOPIC = '/tactile/true_label'
POSE_TOPIC = '/tactile/true_pose'


def _stamp_ns(header) -> int:
    """Stamp of a std_msgs/Header (rosbags message) in ns."""
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def read_recorded_bag(path: str | os.PathLike, image_topic: str = IMAGE_TOPIC,
                      label_topic: str = LABEL_TOPIC, pose_topic: str = POSE_TOPIC,
                      class_names: tuple[str, ...] | None = None):
    """Read a recorded bag into a :class:`tactile_sim.core.dataset.TactileDataset`.

    Args:
        path: rosbag2 directory.
        image_topic, label_topic, pose_topic: topics to read; the pose topic is optional.
        class_names: label vocabulary (label = index); default ``CLASS_NAMES`` if every label is
            one of the paper's classes, else the sorted labels found (your own objects).

    Returns:
        A dataset with one observation per image that has a label of the same stamp, in stamp
        order: ``labels (K,)`` int64, ``poses (K, 3)`` float64 ``(dx_mm, dy_mm, rot_deg)`` (NaN
        without a pose of that stamp), ``perturbation (K,)`` = -1, ``raw {N: (K, N, N)}`` float32
        newtons. A live stream has no noiseless images, so ``clean`` holds the same arrays as
        ``raw`` (``meta['clean_is_raw']``; ``TactileDataset`` requires equal resolutions).
        ``meta`` counts unmatched images and labels and duplicate stamps.

    Raises:
        InvalidFileError: naming the bag, if it cannot be read, lacks the image or label topic,
            has images that are not 32FC1 of one square size, or labels outside ``class_names``.
    """
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.rosbag2.errors import ReaderError
    from rosbags.typesys import Stores, get_typestore

    from tactile_sim.core.dataset import TactileDataset

    bag = Path(path)
    if not bag.exists():
        raise InvalidFileError(bag, 'no such bag')

    images: dict[int, np.ndarray] = {}
    labels: dict[int, str] = {}
    poses: dict[int, tuple[float, float, float]] = {}
    duplicates = 0
    try:
        with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            by_topic = {c.topic: c for c in reader.connections}
            for topic in (image_topic, label_topic):
                if topic not in by_topic:
                    raise InvalidFileError(bag, f'no topic {topic} (topics: '
                                                f'{" ".join(sorted(by_topic))})')
            wanted = [by_topic[t] for t in (image_topic, label_topic, pose_topic) if t in by_topic]
            for conn, _, raw in reader.messages(connections=wanted):
                msg = reader.deserialize(raw, conn.msgtype)
                stamp = _stamp_ns(msg if conn.topic == label_topic else msg.header)
                if conn.topic == image_topic:
                    if msg.encoding != '32FC1' or msg.is_bigendian or msg.height != msg.width \
                            or msg.step != 4 * msg.width or len(msg.data) != 4 * msg.height ** 2:
                        raise InvalidFileError(bag, f'{image_topic}: expected square 32FC1 '
                                                    f'images, got {msg.encoding} '
                                                    f'{msg.height} x {msg.width}')
                    target = images
                    value = np.frombuffer(msg.data, dtype='<f4').reshape(msg.height, msg.width)
                elif conn.topic == label_topic:
                    target, value = labels, msg.frame_id
                else:
                    q = msg.pose.orientation
                    target = poses
                    value = (msg.pose.position.x * 1e3, msg.pose.position.y * 1e3,
                             math.degrees(2.0 * math.atan2(q.z, q.w)))
                duplicates += stamp in target
                target[stamp] = value
    except InvalidFileError:
        raise
    except (ReaderError, AnyReaderError, OSError) as exc:
        raise InvalidFileError(bag, f'not a readable rosbag2 bag ({exc})') from None
    # rosbags' decoders raise KeyError, struct.error, MemoryError... on damage
    except Exception as exc:
        raise InvalidFileError(bag, f'corrupt bag ({type(exc).__name__}: {exc})') from None

    sizes = {a.shape[0] for a in images.values()}
    if len(sizes) > 1:
        raise InvalidFileError(bag, f'{image_topic}: mixed image sizes {sorted(sizes)}')
    if class_names is None:
        from tactile_sim.core.objects import CLASS_NAMES
        found = set(labels.values())
        # the paper's ids keep their paper order; a skin's own objects are listed sorted
        class_names = CLASS_NAMES if found <= set(CLASS_NAMES) else tuple(sorted(found))
    class_index = {name: i for i, name in enumerate(class_names)}
    unknown = sorted(set(labels.values()) - set(class_index))
    if unknown:
        raise InvalidFileError(bag, f'{label_topic}: unknown class ids {unknown}')
    stamps = sorted(set(images) & set(labels))
    if not stamps:
        raise InvalidFileError(bag, f'no {image_topic} message has a {label_topic} message '
                                    f'with the same stamp ({len(images)} images, '
                                    f'{len(labels)} labels)')
    n = sizes.pop()
    raw = {n: np.stack([images[s] for s in stamps]).astype(np.float32, copy=False)}
    nan = (math.nan, math.nan, math.nan)
    return TactileDataset(
        class_names=tuple(class_names),
        labels=np.array([class_index[labels[s]] for s in stamps], dtype=np.int64),
        poses=np.array([poses.get(s, nan) for s in stamps], dtype=np.float64).reshape(-1, 3),
        perturbation=np.full(len(stamps), -1, dtype=np.int64),
        raw=raw,
        clean=dict(raw),
        meta={'source': 'recorded_bag', 'bag': str(bag), 'image_topic': image_topic,
              'label_topic': label_topic, 'pose_topic': pose_topic if poses else None,
              'stamps_ns': [int(s) for s in stamps], 'clean_is_raw': True,
              'unmatched_images': len(set(images) - set(labels)),
              'unmatched_labels': len(set(labels) - set(images)),
              'duplicate_stamps': int(duplicates)},
    )
