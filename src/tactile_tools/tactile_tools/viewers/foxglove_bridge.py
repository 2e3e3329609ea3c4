"""Serve the tactile graph to Foxglove over its WebSocket protocol (``foxglove-sdk``).

Channels (what ``foxglove_bridge`` would offer on a full ROS install, decimated to ``fps``):

- ``/tactile/image``, ``/tactile/recovered``: ``foxglove.RawImage`` ``32FC1`` with the forces
  in newtons, bit for bit as published (an Image panel shows them scaled grey, or colour-mapped
  with its value range settings);
- ``/tactile/image/heatmap``, ``/tactile/recovered/heatmap``: ``foxglove.RawImage`` ``rgb8``,
  the same viridis heat map the web page draws on a fixed 0..vmax N scale (opens in an Image
  panel with no settings);
- ``/tactile/label``, ``/tactile/true_label``: JSON ``{class, stamp_ns}``;
- ``/tactile/true_pose``: ``foxglove.PoseInFrame``;
- ``/tactile/decision``: JSON, one message per press decision (press, class, confidence,
  time_ms, stamp_ns, and truth / correct as the viewer judged it when it was forwarded);
- ``/diagnostics``: JSON, one entry per node (level, message, received, published, dropped);
- ``/tactile/viewer_stats``: JSON, frame rate, running accuracy, latency p50/p99 per stage (the
  layout's rate plot reads ``/tactile/viewer_stats.fps``).
"""

from __future__ import annotations

import json

TOPIC_STATS = '/tactile/viewer_stats'

LABEL_SCHEMA = {'type': 'object', 'title': 'tactile.Label',
                'properties': {'class': {'type': 'string'}, 'stamp_ns': {'type': 'integer'}}}
STATS_SCHEMA = {'type': 'object', 'title': 'tactile.ViewerStats',
                'properties': {'fps': {'type': 'number'}, 'accuracy': {'type': ['number', 'null']},
                               'matched': {'type': 'integer'}, 'latency': {'type': 'object'},
                               'pred': {'type': ['string', 'null']},
                               'truth': {'type': ['string', 'null']}}}
DECISION_SCHEMA = {'type': 'object', 'title': 'tactile.Decision',
                   'properties': {'press': {'type': 'integer'}, 'class': {'type': 'string'},
                                  'confidence': {'type': 'number'}, 'time_ms': {'type': 'number'},
                                  'stamp_ns': {'type': 'integer'},
                                  'truth': {'type': ['string', 'null']},
                                  'correct': {'type': ['boolean', 'null']}}}
DIAG_SCHEMA = {'type': 'object', 'title': 'tactile.Diagnostics',
               'properties': {'nodes': {'type': 'array'}}}


def _schema(name: str, schema: dict):
    import foxglove
    return foxglove.Schema(name=name, encoding='jsonschema', data=json.dumps(schema).encode())


class FoxgloveSink:
    """Owns a ``foxglove`` WebSocket server (its own SDK context) and its channels."""

    def __init__(self, host: str = '127.0.0.1', port: int = 8765, namespace: str = ''):
        import foxglove
        from foxglove.channels import PoseInFrameChannel, RawImageChannel

        self.ctx = foxglove.Context()
        self.server = foxglove.start_server(name='tactile', host=host, port=port, context=self.ctx)
        ns = namespace.rstrip('/')
        self.topics = {k: f'{ns}/{t}' for k, t in (
            ('image', 'tactile/image'), ('recovered', 'tactile/recovered'),
            ('label', 'tactile/label'), ('truth', 'tactile/true_label'),
            ('pose', 'tactile/true_pose'), ('decision', 'tactile/decision'))}
        self.images = {k: RawImageChannel(self.topics[k], context=self.ctx)
                       for k in ('image', 'recovered')}
        self.heatmaps = {k: RawImageChannel(self.topics[k] + '/heatmap', context=self.ctx)
                         for k in ('image', 'recovered')}
        self.labels = {k: foxglove.Channel(self.topics[k],
                                           schema=_schema('tactile.Label', LABEL_SCHEMA),
                                           message_encoding='json', context=self.ctx)
                       for k in ('label', 'truth')}
        self.pose = PoseInFrameChannel(self.topics['pose'], context=self.ctx)
        self.decision = foxglove.Channel(self.topics['decision'],
                                         schema=_schema('tactile.Decision', DECISION_SCHEMA),
                                         message_encoding='json', context=self.ctx)
        self._decision_seq = -1     # seq of the newest decision forwarded
        self.diag = foxglove.Channel('/diagnostics',
                                     schema=_schema('tactile.Diagnostics', DIAG_SCHEMA),
                                     message_encoding='json', context=self.ctx)
        self.stats = foxglove.Channel(TOPIC_STATS,
                                      schema=_schema('tactile.ViewerStats', STATS_SCHEMA),
                                      message_encoding='json', context=self.ctx)
        self._sent: dict[str, int] = {}
        self.logged = 0

    @property
    def port(self) -> int:
        return self.server.port

    def _new(self, key: str, stamp: int) -> bool:
        if self._sent.get(key) == stamp:
            return False
        self._sent[key] = stamp
        return True

    def publish(self, frame: dict, images: dict, stats: dict) -> None:
        """Log what changed since the last call (images, labels, pose) and the stats."""
        import math

        from foxglove.messages import Pose, PoseInFrame, Quaternion, RawImage, Timestamp, Vector3

        def ts(ns):
            return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)
        for kind, (stamp, forces, rgb) in images.items():
            if not self._new(kind, stamp):
                continue
            h, w = forces.shape
            self.images[kind].log(RawImage(timestamp=ts(stamp), frame_id='tactile_skin', width=w,
                                           height=h, encoding='32FC1', step=4 * w,
                                           data=forces.astype('<f4').tobytes()), log_time=stamp)
            self.heatmaps[kind].log(RawImage(timestamp=ts(stamp), frame_id='tactile_skin', width=w,
                                             height=h, encoding='rgb8', step=3 * w,
                                             data=rgb.tobytes()), log_time=stamp)
            self.logged += 2
        for kind, key in (('label', 'pred'), ('truth', 'truth')):
            value = frame[key]
            if value is not None and self._new(kind, value[0]):
                self.labels[kind].log({'class': value[1], 'stamp_ns': value[0]}, log_time=value[0])
                self.logged += 1
        if frame['pose'] is not None and self._new('pose', frame['pose'][0]):
            stamp, x, y, yaw = frame['pose']
            self.pose.log(PoseInFrame(timestamp=ts(stamp), frame_id='tactile_skin', pose=Pose(
                position=Vector3(x=x, y=y, z=0.0),
                orientation=Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))),
                log_time=stamp)
        # decisions are events: forward each once, oldest first, even if several came in one tick
        for d in reversed(frame['decisions']):
            if d['seq'] > self._decision_seq:
                self._decision_seq = d['seq']
                self.decision.log(d, log_time=d['stamp_ns'])
                self.logged += 1
        self.diag.log({'nodes': stats['nodes']})
        self.stats.log({k: stats[k] for k in ('fps', 'accuracy', 'matched', 'latency', 'pred',
                                              'truth')})

    def close(self) -> None:
        self.server.stop()
