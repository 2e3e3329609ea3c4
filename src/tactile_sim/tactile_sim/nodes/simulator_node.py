"""simulator_node: publishes simulated tactile images (the skin's raw taxel readings).

All frames are simulated once at startup (``generate_dataset`` / ``press_sequence`` /
``generate_press_dataset``, noise seeded) and converted to messages; the timer callback only
stamps and publishes them, so 1 kHz is sustainable.

Mode ``press_in_time`` plays presses as they happen (``tactile_sim.core.press``): approach,
contact onset, deepening to ``press_depth`` over ``press_duration_s``, hold, release, one frame
per ``1 / rate_hz`` (the schedule is sampled at the startup ``rate_hz``). It also publishes
``tactile/true_press`` (``sensor_msgs/TimeReference``) per frame: the press id and the press's
contact-onset stamp, which lies on the press's nominal timeline (its first frame's stamp plus
the onset's schedule time since that frame), and ``tactile/press_travel``
(``geometry_msgs/PointStamped``) per frame: the arm's travel past the object's top (point.z, m;
negative while approaching), what a depth-binned classifier picks its model by.

Publishes ``tactile/image`` (``sensor_msgs/Image`` 32FC1 N x N newtons), ``tactile/true_label``
(``std_msgs/Header``, frame_id = class id) and ``tactile/true_pose``
(``geometry_msgs/PoseStamped``), all three with the same acquisition stamp, plus ``/diagnostics``.
Names are relative: under ``-r __ns:=/left`` they are ``/left/tactile/image``, ...; the skin frame
then defaults to ``left/tactile_skin`` (``frame_id`` overrides it).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PointStamped, PoseStamped
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.time import Time
from sensor_msgs.msg import Image, TimeReference
from std_msgs.msg import Header

from tactile_common.core.cdr import StampedTemplate
from tactile_common.ros import topics
from tactile_common.ros.conversions import (
    array_to_image,
    label_header,
    pose_stamped,
)
from tactile_common.ros.diagnostics import DiagnosticsPublisher, DropCounter
from tactile_common.ros.node_main import run_node
from tactile_common.ros.params import Param, StartupError, declare, install_validator
from tactile_sim.core.objects import CLASS_NAMES

MODES = ('poses', 'press_sequence', 'press_in_time')
PRESS_SHAPES = ('linear', 'smooth')
#: Mode press_in_time keeps every frame in memory: refuse more than this many bytes of frames.
MAX_PRESS_FRAME_BYTES = 2 ** 30
INT_MAX = 2 ** 63 - 1
#: A late timer publishes the missed frames in a burst up to this much backlog; beyond, skips.
MAX_BACKLOG_S = 0.05


def _nonempty(value):
    return None if value else 'must not be empty'


def _pose_indices_problem(value):
    if list(value) == [-1]:
        return None
    if not value or any(not 0 <= v < 360 for v in value) or len(set(value)) != len(value):
        return 'must be [-1] or distinct indices in 0..359'
    return None


PARAMS = (
    Param('objects', list(CLASS_NAMES), 'Class ids of the objects to press: names of the catalogue '
          "(default: all of its classes), else of tactile_sim.core.objects.CLASS_NAMES.",
          check=_nonempty, read_only=True),
    Param('catalogue', '', "Object catalogue YAML (tactile_sim.core.catalogue); '' = the paper's "
          '16 classes.', read_only=True),
    Param('resolution', 64, 'Taxels per side N of the N x N array over 256 mm.', range=(1, 256),
          read_only=True),
    Param('press_depth', 0.010, 'Press depth, metres (the paper: 0.010).', range=(0.0, 0.020),
          read_only=True),
    Param('noise_sigma', 0.001,
          'Sensor noise standard deviation per taxel, newtons (paper: 0.001).',
          range=(0.0, 1.0), read_only=True),
    Param('seed', 0, 'Seed of the sensor noise, the pose subset and the publishing order.',
          range=(0, INT_MAX), read_only=True),
    Param('mesh_dir', '', "Directory with the YCB .ply meshes; '' = built-in stand-ins.",
          read_only=True),
    Param('rate_hz', 100.0, 'Publishing rate, frames per second (runtime-settable).',
          range=(0.01, 10000.0)),
    Param('mode', 'poses', "'poses': every object x pose perturbation in a seeded shuffled order; "
          "'press_sequence': each object pressed frame by frame at increasing depth; "
          "'press_in_time': every object x pose as a press in time (approach, contact onset, "
          'deepening, hold, release) in a seeded shuffled order, with tactile/true_press.',
          choices=MODES, read_only=True),
    Param('poses_per_object', 0, "Modes 'poses' and 'press_in_time': number of perturbations of "
          "the paper's 360-pose grid per object (seeded subset); 0 = all 360.", range=(0, 360),
          read_only=True),
    Param('perturbations', [-1], "Modes 'poses' and 'press_in_time': explicit indices 0..359 into "
          "the paper's pose grid (dx outer, dy, rotation inner), e.g. the test set of a split; "
          '[-1] = not set, use poses_per_object.', check=_pose_indices_problem, read_only=True),
    Param('press_steps', 100,
          "Mode 'press_sequence': frames per press, depths press_depth/steps .. "
          'press_depth.', range=(1, 100000), read_only=True),
    Param('press_duration_s', 0.1, "Mode 'press_in_time': seconds from the array's rest layer at "
          "the object's top to press_depth (10 mm over 0.1 s: a careful robot approach); frames "
          'are sampled at the startup rate_hz.', range=(0.001, 10.0), read_only=True),
    Param('press_hold_s', 0.02, "Mode 'press_in_time': seconds held at press_depth.",
          range=(0.0, 10.0), read_only=True),
    Param('press_release_s', 0.02, "Mode 'press_in_time': seconds from press_depth back to the "
          "object's top.", range=(0.0, 10.0), read_only=True),
    Param('press_approach_s', 0.01, "Mode 'press_in_time': seconds of frames before the array "
          "reaches the object's top (noise only).", range=(0.0, 10.0), read_only=True),
    Param('press_shape', 'linear', "Mode 'press_in_time': depth over time, 'linear' (constant "
          "speed, as the paper's 0.01 m/s) or 'smooth' (minimum jerk).", choices=PRESS_SHAPES,
          read_only=True),
    Param('max_frames', 0, 'Stop publishing after this many frames; 0 = cycle forever.',
          range=(0, INT_MAX), read_only=True),
    Param('wait_for_subscribers', 0, 'Hold the first frame until /tactile/image has this many '
          'subscriptions (0 = start at once).', range=(0, 10000), read_only=True),
    Param('wait_for_press_subscribers', 0, "Mode 'press_in_time': also hold the first frame "
          'until /tactile/true_press has this many subscriptions (e.g. 2: the classifier and a '
          "monitor in other processes, so discovery loses no press's truth); 0 = do not wait.",
          range=(0, 10000), read_only=True),
    Param('frame_id', '', "frame_id of the published images and poses (the skin frame); '' = "
          "derived from the node's namespace: 'tactile_skin' at /, 'left/tactile_skin' under "
          "/left.",
          check=topics.frame_id_problem, read_only=True),
)


def class_names_for(p: dict) -> tuple[str, ...]:
    """The class ids the ``objects`` parameter may name (the catalogue's, or the paper's)."""
    if p.get('catalogue'):
        from tactile_sim.core.catalogue import load_catalogue
        return load_catalogue(p['catalogue']).class_names
    return CLASS_NAMES


def objects_problem(p: dict) -> str | None:
    try:
        names = class_names_for(p)
    except ValueError as exc:
        return f'cannot load catalogue: {exc}'
    if p.get('catalogue') and list(p['objects']) == list(CLASS_NAMES):
        p['objects'] = list(names)       # the default: every class of the catalogue
    bad = [o for o in p['objects'] if o not in names]
    if bad:
        return (f'parameter objects: {", ".join(map(repr, bad))} not allowed; expected one of '
                f'{", ".join(names)}')
    return None


def _load_objects(p: dict, names):
    """SphereObjects of ``names`` from the catalogue (or the built-in paper objects)."""
    from tactile_sim.core.objects import load_object
    mesh_dir = p['mesh_dir'] or None
    if p.get('catalogue'):
        from tactile_sim.core.catalogue import load_catalogue
        built = {o.name: o for o in load_catalogue(p['catalogue']).objects(mesh_dir)}
        return [built[n] for n in names]
    return [load_object(n, mesh_dir) for n in names]


def _perturbations(p: dict):
    """The pose indices of modes 'poses' and 'press_in_time' (None: all 360)."""
    k = p['poses_per_object']
    if list(p['perturbations']) != [-1]:
        return np.asarray(p['perturbations'], dtype=np.int64)
    if 0 < k < 360:
        rng = np.random.default_rng(np.random.SeedSequence(p['seed'], spawn_key=(1,)))
        return np.sort(rng.choice(360, size=k, replace=False))
    return None


def _publish_order(p: dict, count: int) -> np.ndarray:
    return np.random.default_rng(np.random.SeedSequence(p['seed'],
                                                        spawn_key=(2,))).permutation(count)


def press_profile(p: dict):
    """The :class:`~tactile_sim.core.press.PressProfile` of the node parameters ``p``."""
    from tactile_sim.core.press import PressProfile
    return PressProfile(depth=p['press_depth'], press_s=p['press_duration_s'],
                        hold_s=p['press_hold_s'], release_s=p['press_release_s'],
                        approach_s=p['press_approach_s'], shape=p['press_shape'])


@dataclass(frozen=True)
class PressFrames:
    """Mode press_in_time, in publishing order: frame f belongs to press ``press[f]`` (index
    into the presses), ``first[f]`` says it is that press's first frame; ``onset_after_s[s]`` is
    press s's contact onset in seconds after its first frame (``inf``: never touches);
    ``travel[j]`` is the arm's travel past the object's top at frame j of every press, m."""

    press: np.ndarray
    first: np.ndarray
    onset_after_s: np.ndarray
    frames_per_press: int
    travel: np.ndarray


def simulate_presses(p: dict):
    """Mode press_in_time: ``(frames (F, N, N) float32, labels (F,), poses (F, 3), class_names,
    PressFrames)``, presses in a seeded shuffled order."""
    from tactile_sim.core.press import generate_press_dataset, press_schedule
    n = p['resolution']
    names = tuple(p['objects'])
    pert = _perturbations(p)
    schedule = press_schedule(press_profile(p), p['rate_hz'])
    n_press = len(names) * (360 if pert is None else len(pert))
    size = n_press * len(schedule) * n * n * 4
    if size > MAX_PRESS_FRAME_BYTES:
        raise ValueError(f'mode press_in_time: {n_press} presses x {len(schedule)} frames of '
                         f'{n}x{n} would take {size / 2 ** 30:.1f} GiB (limit '
                         f'{MAX_PRESS_FRAME_BYTES / 2 ** 30:g} GiB); choose fewer poses with '
                         'poses_per_object or perturbations, or a lower rate_hz')
    ds = generate_press_dataset(_load_objects(p, names), schedule, n_side=n, perturbations=pert,
                                noise_sigma=p['noise_sigma'], seed=p['seed'],
                                mesh_dir=p['mesh_dir'] or None, progress=False)
    order = _publish_order(p, len(ds))
    f_per = len(schedule)
    frames = ds.frames[order].reshape(-1, n, n)
    press = np.repeat(np.arange(len(ds)), f_per)
    first = np.tile(np.arange(f_per) == 0, len(ds))
    onset = ds.onset_time[order] - schedule.times[0]
    info = PressFrames(press, first, onset, f_per, np.asarray(schedule.depths, dtype=np.float64))
    return (frames, np.repeat(ds.labels[order], f_per), np.repeat(ds.poses[order], f_per, axis=0),
            ds.class_names, info)


def simulate_frames(p: dict):
    """Precompute ``(frames (F, N, N) float32, labels (F,), poses (F, 3) mm/deg, class_names)``
    in publishing order from the node parameters ``p`` (modes poses and press_sequence)."""
    from tactile_sim.core.dataset import add_noise, generate_dataset, press_sequence
    n, mesh_dir = p['resolution'], (p['mesh_dir'] or None)
    names = tuple(p['objects'])
    if p['mode'] == 'poses':
        pert = _perturbations(p)
        ds = generate_dataset(_load_objects(p, names), resolutions=(n,),
                              press_depth=p['press_depth'],
                              noise_sigma=p['noise_sigma'], seed=p['seed'], mesh_dir=mesh_dir,
                              perturbations=pert, progress=False)
        order = _publish_order(p, len(ds))
        return ds.raw[n][order], ds.labels[order], ds.poses[order], ds.class_names
    steps = p['press_steps']
    depths = p['press_depth'] * np.arange(1, steps + 1) / steps
    clean = np.concatenate([press_sequence(obj, n, depths) for obj in _load_objects(p, names)])
    rng = np.random.default_rng(np.random.SeedSequence(p['seed'], spawn_key=(3,)))
    frames = add_noise(clean, p['noise_sigma'], (0.0, 0.020), rng)
    labels = np.repeat(np.arange(len(names)), steps)
    return frames, labels, np.zeros((len(frames), 3)), names


def travel_msg(frame_id: str, z: float) -> PointStamped:
    """The arm's travel past the object's top, ``z`` m along the press direction (unstamped)."""
    msg = PointStamped()
    msg.header.frame_id = frame_id
    msg.point.z = float(z)
    return msg


class FrameMessages:
    """The precomputed frames as serialised (image, true label, pose) triples, each a
    :class:`~tactile_common.core.cdr.StampedTemplate` whose stamp is rewritten when it is
    published. Indexing gives the three messages as rclpy objects, stamped as last published
    (for tests and tools; the timer publishes the bytes)."""

    TYPES = (Image, Header, PoseStamped)

    def __init__(self, triples):
        self.templates = [tuple(StampedTemplate(serialize_message(m)) for m in t) for t in triples]

    def __len__(self) -> int:
        return len(self.templates)

    def __getitem__(self, k: int):
        return tuple(deserialize_message(t.with_stamp(*t.stamp), cls)
                     for t, cls in zip(self.templates[k], self.TYPES, strict=True))


class SimulatorNode(Node):
    """Cycles through precomputed frames on a timer; one image + label + pose per frame."""

    def __init__(self, **kwargs):
        super().__init__('simulator_node', **kwargs)
        self.p = declare(self, PARAMS, cross_check=objects_problem)
        self.presses = None   # PressFrames in mode press_in_time
        try:
            if self.p['mode'] == 'press_in_time':
                frames, labels, poses, class_names, self.presses = simulate_presses(self.p)
            else:
                frames, labels, poses, class_names = simulate_frames(self.p)
        except (ValueError, OSError) as exc:
            raise StartupError(f'cannot simulate the frames: {exc}') from None
        # One message triple per frame, serialised once: the timer only writes the stamp into
        # the bytes and publishes them.
        frame_id = self.frame_id = self.p['frame_id'] or topics.skin_frame_id(self.get_namespace())
        zero = Time().to_msg()
        self._messages = FrameMessages(
            (array_to_image(frame, zero, frame_id), label_header(zero, class_names[label]),
             pose_stamped(zero, frame_id, dx / 1000.0, dy / 1000.0, math.radians(rot)))
            for frame, label, (dx, dy, rot) in zip(frames, labels, poses, strict=True))
        del frames
        self._index = 0
        self._t0_ns = self._k = None
        self._started = self.p['wait_for_subscribers'] == 0 and (
            self.p['mode'] != 'press_in_time' or self.p['wait_for_press_subscribers'] == 0)
        self.counter = DropCounter()
        self._image_pub = topics.IMAGE.publisher(self)
        self._label_pub = topics.TRUE_LABEL.publisher(self)
        self._pose_pub = topics.TRUE_POSE.publisher(self)
        self._press_pub = self._travel_pub = None
        self.press_id = -1            # id of the press being published (counts up from 0)
        self._onset = (0, 0)          # its contact-onset stamp (sec, nanosec); (0, 0): none
        if self.presses is not None:
            self._press_pub = topics.TRUE_PRESS.publisher(self)
            self._travel_pub = topics.PRESS_TRAVEL.publisher(self)
            # one serialised travel per frame of a press: the timer only rewrites the stamp
            self._travel = [StampedTemplate(serialize_message(travel_msg(frame_id, z)))
                            for z in self.presses.travel]
        self._diag = DiagnosticsPublisher(self, self.counter, hardware_id=frame_id,
                                          extra_fn=lambda: {'frames_cached': len(self._messages),
                                                            'rate_hz': self.p['rate_hz'],
                                                            'frame_id': frame_id,
                                                            'output': self._image_pub.topic_name})
        self._timer = self.create_timer(1.0 / self.p['rate_hz'], self._tick)
        install_validator(self, PARAMS, lambda: self.p)
        self.add_post_set_parameters_callback(self._on_params_set)
        n = self.p['resolution']
        self.get_logger().info(
            f"publishing {self._image_pub.topic_name} (sensor_msgs/Image 32FC1 {n}x{n} N, frame_id "
            f"'{frame_id}'), {self._label_pub.topic_name}, {self._pose_pub.topic_name} at "
            f'{self.p["rate_hz"]:g} Hz: {len(self._messages)} '
            f"precomputed frames (mode {self.p['mode']}, {len(set(labels))} object(s), "
            f"seed {self.p['seed']}), max_frames {self.p['max_frames'] or 'unlimited'}")
        if self.presses is not None:
            self.get_logger().info(
                f'press_in_time: {len(self._messages) // self.presses.frames_per_press} presses '
                f'of {self.presses.frames_per_press} frames ({self.p["press_depth"] * 1000:g} mm '
                f'over {self.p["press_duration_s"] * 1000:g} ms); press ids and contact onsets on '
                f'{self._press_pub.topic_name}, the arm\'s travel on {self._travel_pub.topic_name}')

    def _on_params_set(self, parameters):
        for param in parameters:
            if param.name == 'rate_hz':
                self.p['rate_hz'] = param.value
                self._timer.cancel()
                self.destroy_timer(self._timer)
                self._timer = self.create_timer(1.0 / param.value, self._tick)
                self._t0_ns = None  # restart the sampling schedule at the new rate
                self.get_logger().info(f'rate_hz set to {param.value:g}')

    def _tick(self):
        """Publish the frames due on the schedule t0 + k / rate_hz (to the nearest half period).

        Each frame is stamped with the node clock when it is taken (published). A late timer (a
        busy executor or CPU) publishes the missed frames in one burst, so the average rate holds;
        a backlog beyond MAX_BACKLOG_S is skipped (counted as ``overrun`` on /diagnostics).
        """
        if not self._started:
            wanted = self.p['wait_for_subscribers']
            if self._image_pub.get_subscription_count() < wanted:
                self.get_logger().info(f'waiting for {wanted} subscriber(s) on '
                                       f'{self._image_pub.topic_name}',
                                       throttle_duration_sec=5.0)
                return
            wanted = self.p['wait_for_press_subscribers']
            if self._press_pub is not None and self._press_pub.get_subscription_count() < wanted:
                self.get_logger().info(f'waiting for {wanted} subscriber(s) on '
                                       f'{self._press_pub.topic_name}',
                                       throttle_duration_sec=5.0)
                return
            self._started = True
        now_ns = self.get_clock().now().nanoseconds
        rate = self.p['rate_hz']
        if self._t0_ns is None:
            self._t0_ns, self._k = now_ns, 0
        due = int((now_ns - self._t0_ns) * rate * 1e-9 + 0.5) + 1 - self._k
        if due > max(1.0, MAX_BACKLOG_S * rate):
            skipped = due - 1
            self._k += skipped
            self.counter.drop('overrun', skipped)
            self.get_logger().warning(f'{skipped} frame slot(s) skipped: the timer ran '
                                      f'{skipped / rate * 1000:.0f} ms late',
                                      throttle_duration_sec=5.0)
            due = 1
        max_frames = self.p['max_frames']
        templates = self._messages.templates
        publish_image, publish_label = self._image_pub.publish, self._label_pub.publish
        publish_pose = self._pose_pub.publish
        for _ in range(due):
            if max_frames and self.counter.published >= max_frames:
                self._timer.cancel()
                self.get_logger().info(f'published {self.counter.published} frames (max_frames); '
                                       'stopped')
                return
            k = self._index
            self._index = (k + 1) % len(templates)
            image, label, pose = templates[k]
            # acquisition time, shared by the three messages (one clock read per frame)
            if not now_ns:
                now_ns = self.get_clock().now().nanoseconds
            sec, nanosec = divmod(now_ns, 1_000_000_000)
            now_ns = 0
            self._k += 1
            if self._press_pub is not None:   # before the image: consumers see the press first
                self._publish_press(k, sec, nanosec)
                self._travel_pub.publish(
                    self._travel[k % self.presses.frames_per_press].with_stamp(sec, nanosec))
            publish_image(image.with_stamp(sec, nanosec))
            publish_label(label.with_stamp(sec, nanosec))
            publish_pose(pose.with_stamp(sec, nanosec))
            self.counter.published += 1

    def _publish_press(self, k: int, sec: int, nanosec: int):
        presses = self.presses
        if presses.first[k]:
            self.press_id += 1
            after = presses.onset_after_s[presses.press[k]]
            if math.isfinite(after):
                self._onset = divmod(sec * 1_000_000_000 + nanosec + round(after * 1e9),
                                     1_000_000_000)
            else:
                self._onset = (0, 0)
        msg = TimeReference()
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        msg.header.frame_id = self.frame_id
        msg.time_ref.sec, msg.time_ref.nanosec = self._onset
        msg.source = str(max(self.press_id, 0))
        self._press_pub.publish(msg)


def main(args=None):
    return run_node(lambda: SimulatorNode(), 'simulator_node', args, params=PARAMS)


if __name__ == '__main__':
    sys.exit(main())
