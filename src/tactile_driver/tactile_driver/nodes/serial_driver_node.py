"""serial_driver_node: a tactile skin on a serial port -> ``tactile/image`` (or measurements).

A reader thread opens ``port`` with pyserial, feeds the bytes to the frame decoder
(:mod:`tactile_driver.core.frame`), maps each frame's device time to ROS time
(:mod:`tactile_driver.core.timesync`) and publishes:

- image frames (float32 newtons or uint16 counts x scale) as ``tactile/image``
  (``sensor_msgs/Image`` 32FC1 N x N newtons, calibrated, stamp = mapped device time,
  frame_id = ``frame_id``), and with ``label`` set, ``tactile/true_label`` of the same stamp
  (what you are touching, for recording training data);
- measurement frames of a compressed-sensing skin (y = Phi x) as ``tactile/measurements``
  (1 x m 32FC1, frame_id = the spec's fingerprint, exactly like compressor_node) after the
  device's spec frame, which is re-published latched on ``tactile/measurement_spec``. The skin
  may send float32 values or its ADC codes with a scale (y = (c + 1/2) * scale, the convention
  of ``tactile_cs.core.chain``): both publish the same message; codes at an end of their range
  (a measurement that may have saturated) are counted as ``end_codes``; codes of other bits than
  the chain the spec names are dropped as ``chain_bits``.

The device may vanish and come back (USB unplugged, a new pty): the thread closes the port,
retries with exponential back-off (``reconnect_min_s`` .. ``reconnect_max_s``) and logs once per
state change. Every loss is counted on ``/diagnostics`` (``dropped.crc``, ``dropped.truncated``,
``seq_gaps``, ``frames_missed``, ``garbage_bytes``, ``reconnects`` ...).

Service ``~/tare`` (``std_srvs/Trigger``) averages the next ``tare_frames`` image frames at rest
into the per-taxel zero offset and saves the calibration to ``calibration_path`` (if set).
"""

from __future__ import annotations

import sys
import threading
from dataclasses import dataclass

import numpy as np
from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import Trigger

from tactile_common.ros import topics
from tactile_common.ros.diagnostics import ERROR, DiagnosticsPublisher, DropCounter
from tactile_common.ros.node_main import run_node
from tactile_common.ros.params import Param, StartupError, declare, install_validator
from tactile_common.ros.wire import HeaderOut, ImageOut
from tactile_cs.core.spec import MeasurementSpec
from tactile_driver.core import frame as fmt
from tactile_driver.core.calibration import (
    Calibration,
    load_calibration,
    save_calibration,
    tare,
)
from tactile_driver.core.timesync import DeviceClockMapper

DECODER_DROPS = ('header_crc', 'crc', 'truncated')


def _nonempty(value):
    return None if value else 'must not be empty'


PARAMS = (
    Param('port', '/dev/ttyACM0', 'Serial device of the skin (a /dev/serial/by-id/ link survives '
          're-plugging). Runtime-settable: the driver reconnects to the new port.',
          check=_nonempty),
    Param('baudrate', 1000000, 'Baud rate (ignored by USB CDC devices and ptys).',
          range=(50, 100000000), read_only=True),
    Param('frame_id', '', "frame_id of the published images (the skin frame); '' = "
          "'tactile_skin' prefixed by the namespace (/left -> left/tactile_skin).",
          check=topics.frame_id_problem, read_only=True),
    Param('expected_side', 0, 'Accept only N x N image frames of this N (0 = any size).',
          range=(0, fmt.MAX_SIDE), read_only=True),
    Param('reconnect_min_s', 0.1, 'First retry delay after the device is lost (s).',
          range=(0.001, 60.0), read_only=True),
    Param('reconnect_max_s', 2.0, 'Retry delay cap; the delay doubles up to this (s).',
          range=(0.001, 600.0), read_only=True),
    Param('clock_window_s', 10.0, 'Device-to-ROS clock offset = minimum of (receive - device '
          'time) over this much device time (s); see tactile_driver.core.timesync.',
          range=(0.1, 3600.0), read_only=True),
    Param('latency_s', 0.0, 'Known constant acquisition-to-arrival latency subtracted from the '
          'stamps (s).', range=(0.0, 10.0), read_only=True),
    Param('calibration_path', '', "Per-taxel calibration JSON (offset, gain) applied to image "
          "frames; '' = none. Missing file: start uncalibrated, ~/tare writes it.", read_only=True),
    Param('tare_frames', 100, 'Frames ~/tare averages for the zero offset.', range=(1, 100000)),
    Param('tare_timeout_s', 10.0, '~/tare fails if that many frames do not arrive in time (s).',
          range=(0.1, 3600.0)),
    Param('label', '', "Class id of what is being touched: publish tactile/true_label with each "
          "image (for recording training data); '' = none. Runtime-settable."),
    Param('wait_for_subscribers', 0, 'Open the port only once tactile/image (or '
          'tactile/measurements) and, with label set, tactile/true_label have this many '
          'subscriptions, so a recorder started first misses no frame (0 = open at once).',
          range=(0, 10000), read_only=True),
    Param('label_min_force', 0.0, 'Label only images whose largest taxel force reaches this (N), '
          'so idle frames between touches are not recorded as the object.', range=(0.0, 1e9)),
)


def config_problem(p: dict) -> str | None:
    if p['reconnect_min_s'] > p['reconnect_max_s']:
        return (f"reconnect_min_s ({p['reconnect_min_s']:g}) must not exceed reconnect_max_s "
                f"({p['reconnect_max_s']:g})")
    return None


@dataclass
class _TareRequest:
    wanted: int
    frames: list
    done: threading.Event


class SerialDriverNode(Node):
    """Reader thread -> decoder -> clock mapper -> calibration -> publishers."""

    def __init__(self, **kwargs):
        super().__init__('serial_driver_node', **kwargs)
        self.p = declare(self, PARAMS, cross_check=config_problem)
        self.calibration: Calibration | None = None
        self._cal_path = self.p['calibration_path']
        if self._cal_path:
            from pathlib import Path
            if Path(self._cal_path).exists():
                try:
                    self.calibration = load_calibration(self._cal_path)
                except ValueError as exc:
                    raise StartupError(f'calibration refused: {exc}') from None
        self.frame_id = self.p['frame_id'] or topics.skin_frame_id(self.get_namespace())
        self.counter = DropCounter()
        self.decoder = fmt.FrameDecoder()
        self._mirrored: dict[str, int] = {}
        self._rejected_seen = 0
        self.clock = DeviceClockMapper(self.p['clock_window_s'],
                                       latency_ns=int(self.p['latency_s'] * 1e9))
        self.state = 'connecting'
        self.reconnects = 0
        self.bytes_read = 0
        self.end_codes = 0       # ADC codes at an end of their range (maybe saturated)
        self.spec: MeasurementSpec | None = None
        self._tare: _TareRequest | None = None
        self._lock = threading.Lock()
        self._image_pub = topics.IMAGE.publisher(self)
        self._label_pub = topics.TRUE_LABEL.publisher(self)
        self._meas_pub = topics.MEASUREMENTS.publisher(self)
        self._spec_pub = topics.MEASUREMENT_SPEC.publisher(self)
        # published as pre-serialised bytes from the reader thread
        self._image_out, self._label_out = ImageOut(self._image_pub), HeaderOut(self._label_pub)
        self._meas_out = ImageOut(self._meas_pub)
        self._diag = DiagnosticsPublisher(self, self.counter, hardware_id=self.p['port'],
                                          status_fn=self._status, extra_fn=self._extra)
        self._tare_srv = self.create_service(Trigger, '~/tare', self._on_tare)
        install_validator(self, PARAMS, lambda: self.p, cross_check=config_problem)
        self.add_post_set_parameters_callback(self._on_params_set)
        self._stop = threading.Event()
        self._port_changed = threading.Event()
        self._thread = threading.Thread(target=self._run, name='serial_reader', daemon=True)
        cal = (f'calibration {self._cal_path}' if self.calibration else
               f'uncalibrated ({self._cal_path or "no calibration_path"})')
        self.get_logger().info(
            f"reading {self.p['port']} -> {self._image_pub.topic_name} (32FC1 N x N, frame_id "
            f"'{self.frame_id}') or {self._meas_pub.topic_name} + {self._spec_pub.topic_name}"
            f'; {cal}; tare service {self.resolve_service_name(self._tare_srv.srv_name)}')
        self._thread.start()

    # ---- parameters, diagnostics ------------------------------------------------------------
    def _on_params_set(self, parameters):
        for param in parameters:
            if param.name in self.p:
                self.p[param.name] = param.value
                if param.name == 'port':
                    self._diag.hardware_id = param.value
                    self._port_changed.set()

    def _status(self):
        if self.state != 'connected':
            return ERROR, f"device {self.state} ({self.p['port']})"
        return None

    def _extra(self) -> dict:
        s = self.decoder.stats
        out = {'state': self.state, 'port': self.p['port'], 'reconnects': self.reconnects,
               'bytes_read': self.bytes_read,
               'garbage_bytes': s['garbage_bytes'], 'seq_gaps': s['seq_gaps'],
               'frames_missed': s['frames_missed'], 'seq_restarts': s['seq_restarts'],
               'clock_resets': self.clock.resets, 'calibrated': self.calibration is not None,
               'end_codes': self.end_codes}
        if self.clock.offset_ns is not None:
            out['clock_offset_ns'] = self.clock.offset_ns
        if self.spec is not None:
            out['fingerprint'] = self.spec.fingerprint
        return out

    def _set_state(self, state: str, detail: str) -> None:
        """Log once per state change (not once per retry)."""
        if state == self.state:
            return
        self.state = state
        text = f"{self.p['port']}: {state}: {detail}"
        # one call site per severity: rclpy refuses a severity change at the same call site
        if state == 'connected':
            self.get_logger().info(text)
        else:
            self.get_logger().warning(text)

    # ---- reader thread ----------------------------------------------------------------------
    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self._read_loop()
            except Exception as exc:  # a bug must not silently kill the reader: log, back off
                self.counter.drop('internal_error')
                self.get_logger().error(f'reader thread error ({type(exc).__name__}: {exc}); '
                                        'restarting it', throttle_duration_sec=5.0)
                self.state = 'error'
                self._stop.wait(self.p['reconnect_max_s'])

    def _subscribers_ready(self) -> bool:
        want = self.p['wait_for_subscribers']
        data = max(self._image_pub.get_subscription_count(),
                   self._meas_pub.get_subscription_count())
        labels = self._label_pub.get_subscription_count() if self.p['label'] else want
        return data >= want and labels >= want

    def _read_loop(self) -> None:
        import serial
        if not self._subscribers_ready():
            self.get_logger().info(f"waiting for {self.p['wait_for_subscribers']} subscriber(s) "
                                   f'before opening {self.p["port"]}')
            while not self._subscribers_ready():
                if self._stop.wait(0.05):
                    return
        delay = self.p['reconnect_min_s']
        first = True
        while not self._stop.is_set():
            port = self.p['port']
            self._port_changed.clear()
            try:
                ser = serial.Serial(port, self.p['baudrate'], timeout=0.05)
            except (serial.SerialException, OSError, ValueError) as exc:
                self._set_state('disconnected', f'cannot open ({exc}); retrying every '
                                f"{delay:g} .. {self.p['reconnect_max_s']:g} s")
                self._stop.wait(delay)
                delay = min(2 * delay, self.p['reconnect_max_s'])
                continue
            if not first:
                self.reconnects += 1
            first = False
            delay = self.p['reconnect_min_s']
            self.clock.reset()           # the device may have rebooted: its clock is new
            self._set_state('connected', 'reading frames')
            lost = None
            try:
                while not self._stop.is_set() and not self._port_changed.is_set():
                    chunk = ser.read(max(1, ser.in_waiting))
                    if chunk:
                        self.bytes_read += len(chunk)
                        receive_ns = self.get_clock().now().nanoseconds
                        frames = self._decode(chunk)
                        if frames:
                            stamps = self.clock.update_many([f.device_time_ns for f in frames],
                                                            receive_ns)
                            for frame, stamp_ns in zip(frames, stamps, strict=True):
                                self._handle(frame, stamp_ns)
            except (serial.SerialException, OSError) as exc:
                lost = exc
            finally:
                ser.close()
                self._count_decoder(reset=True)   # a partial frame in the buffer is truncated
            if lost is not None and not self._stop.is_set():
                self._set_state('disconnected', f'device lost ({lost}); reconnecting')
            elif self._port_changed.is_set():
                self._set_state('switching', f"to port {self.p['port']}")

    def _decode(self, chunk: bytes):
        frames = self.decoder.feed(chunk)
        self._count_decoder()
        return frames

    def _count_decoder(self, reset: bool = False) -> None:
        """Mirror the frames the decoder rejected into the drop counter (``reset``: the line is
        gone, so a partial frame still buffered is truncated)."""
        if reset:
            self.decoder.reset()
        if self.decoder.rejected == self._rejected_seen:
            return                 # nothing new: the per-chunk path stays O(1)
        self._rejected_seen = self.decoder.rejected
        for k, v in list(self.decoder.stats.items()):
            if k in DECODER_DROPS or k.startswith(('bad_header.', 'bad_payload.')):
                n = v - self._mirrored.get(k, 0)
                if n:
                    self._mirrored[k] = v
                    self.counter.drop(k, n)
                    self.get_logger().warning(f'{n} frame(s) dropped ({k}) on {self.p["port"]}',
                                              throttle_duration_sec=5.0)

    def _drop(self, reason: str, detail: str) -> None:
        count = self.counter.drop(reason)
        self.get_logger().warning(f'frame dropped: {detail} ({count} dropped for {reason})',
                                  throttle_duration_sec=5.0)

    def _handle(self, frame: fmt.Frame, stamp_ns: int) -> None:
        self.counter.received += 1
        if frame.payload_type == fmt.SPEC_JSON:
            self._on_spec(frame)
        elif frame.payload_type in fmt.MEASUREMENT_TYPES:
            self._on_measurements(frame, stamp_ns)
        else:
            self._on_image(frame, stamp_ns)

    def _on_spec(self, frame: fmt.Frame) -> None:
        try:
            spec = MeasurementSpec.from_json(frame.data.decode('utf-8'))
        except (UnicodeDecodeError, ValueError) as exc:
            self._drop('bad_spec', f'device spec refused: {exc}')
            return
        if self.spec is None or spec != self.spec:
            self.get_logger().info(f'device measurement spec {spec.fingerprint} (m = {spec.m}, '
                                   f'n = {spec.n}, chain {spec.chain_spec.describe()!r}); '
                                   f'latched on {self._spec_pub.topic_name}')
        self.spec = spec
        self._spec_pub.publish(String(data=spec.to_json()))
        self.counter.published += 1

    def _on_measurements(self, frame: fmt.Frame, stamp_ns: int) -> None:
        if self.spec is None:
            self._drop('no_spec', 'measurements before the device sent its spec')
            return
        if frame.cols != self.spec.m:
            self._drop('shape', f'{frame.cols} measurements, spec {self.spec.fingerprint} has m = '
                                f'{self.spec.m}')
            return
        if not np.isfinite(frame.data).all():
            self._drop('non_finite', 'measurements contain NaN or Inf')
            return
        if frame.counts is not None:
            chain_bits = self.spec.chain_spec.bits
            if chain_bits is not None and frame.bits != chain_bits:
                self._drop('chain_bits', f'{frame.bits}-bit ADC counts, the spec '
                           f'{self.spec.fingerprint} names a {chain_bits}-bit chain')
                return
            lo, hi = fmt.count_range(frame.bits)
            self.end_codes += int(np.count_nonzero((frame.counts == lo) | (frame.counts == hi)))
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        self._meas_out.publish(frame.data, sec, nanosec, self.spec.fingerprint)
        self.counter.published += 1

    def _on_image(self, frame: fmt.Frame, stamp_ns: int) -> None:
        n = frame.rows
        want = self.p['expected_side']
        if want and n != want:
            self._drop('shape', f'{n} x {n} image, expected_side is {want}')
            return
        raw = frame.data
        if not np.isfinite(raw).all():
            self._drop('non_finite', 'image contains NaN or Inf')
            return
        self._feed_tare(raw)
        cal = self.calibration
        if cal is not None:
            if cal.n_side != n:
                self._drop('calibration_shape', f'{n} x {n} image but the calibration is '
                           f'{cal.n_side} x {cal.n_side} ({self._cal_path})')
                return
            image = cal.apply(raw)
        else:
            image = raw
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        self._image_out.publish(image, sec, nanosec, self.frame_id)
        label = self.p['label']
        if label and float(image.max()) >= self.p['label_min_force']:
            self._label_out.publish(sec, nanosec, label)
        self.counter.published += 1

    # ---- tare -------------------------------------------------------------------------------
    def _feed_tare(self, raw: np.ndarray) -> None:
        with self._lock:
            req = self._tare
            if req is None or req.done.is_set():
                return
            if req.frames and req.frames[0].shape != raw.shape:
                req.frames.clear()   # the frame size changed: start over
            req.frames.append(raw.copy())
            if len(req.frames) >= req.wanted:
                req.done.set()

    def _on_tare(self, request, response):
        """Average the next ``tare_frames`` raw image frames into the zero offset (blocks this
        callback, not the reader thread), apply it and save it."""
        req = _TareRequest(self.p['tare_frames'], [], threading.Event())
        with self._lock:
            self._tare = req
        got = req.done.wait(self.p['tare_timeout_s'])
        with self._lock:
            self._tare = None
            frames = list(req.frames)
        if not got:
            response.success = False
            response.message = (f'tare failed: {len(frames)} of {req.wanted} frames in '
                                f"{self.p['tare_timeout_s']:g} s (device {self.state})")
            self.get_logger().warning(response.message)
            return response
        cal = tare(np.stack(frames), self.calibration)
        self.calibration = cal
        where = 'not saved (calibration_path is empty)'
        if self._cal_path:
            try:
                save_calibration(cal, self._cal_path)
                where = f'saved to {self._cal_path}'
            except OSError as exc:
                where = f'NOT saved to {self._cal_path}: {exc}'
        response.success = True
        response.message = (f'tared {cal.n_side} x {cal.n_side} taxels on {len(frames)} frames '
                            f'(mean offset {float(cal.offset.mean()):.3g} N); {where}')
        self.get_logger().info(response.message)
        return response

    def destroy_node(self):
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        return super().destroy_node()


def main(args=None):
    return run_node(lambda: SerialDriverNode(), 'serial_driver_node', args, params=PARAMS)


if __name__ == '__main__':
    sys.exit(main())
