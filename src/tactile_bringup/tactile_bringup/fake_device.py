"""``tactile fake-device``: a simulated tactile skin that speaks the serial frame format.

    tactile fake-device --pty [--link PATH] [--objects banana cup ...] [--rate 100]
                [--encoding f32|u16]
                [--measurements M --phi-seed S [--chain SPEC]]
                [--garbage P --bit-flips P --truncate P --drop P]
    tactile fake-device --port /dev/ttyUSB0 ...   (write to an existing serial port / pty / file)

``--pty`` opens a pseudo-terminal (``os.openpty``, raw mode) and prints its slave path on the first
line of stdout (``fake_device: /dev/pts/7``); it streams while a driver has the pty open and
starts over (spec first) when the driver reconnects. ``--link`` also points a symlink at it, the way
udev's ``/dev/serial/by-id/...`` names a USB skin, so a driver configured with the link finds the
device again after it is "replugged" on a new pty. Frames are the simulator's (``generate_dataset``:
the chosen objects, a seeded subset of the paper's pose grid, sensor noise), in a seeded shuffled
order, stamped with a device clock that starts at an arbitrary value and may run fast or slow
(``--skew-ppm``). ``--measurements M`` makes it a compressed-sensing skin: it sends its SBHE spec
each time a driver opens the port (and every ``--spec-every`` frames) and then y = Phi x per frame;
``--chain bits=12,full_scale=0.64,...`` measures through that chain (``tactile_cs.core.chain``)
instead, names it in the spec and, with ADC bits, sends the codes and their scale (int16 counts up
to 16 bits, int32 above) rather than float32. Faults are injected
per frame with a seeded generator. When it ends (``--max-frames`` reached, the line closed, or
Ctrl-C / SIGTERM) it prints to stderr what it sent and what it corrupted, in words and as one
JSON line for tests to hold against the driver's /diagnostics::

    fake_device: interrupted (SIGINT): sent 1885 frames (1329 intact) in 1711217 bytes; ...
    fake_device: counts {"frames": 1885, "intact": 1329, "spec": 0, "bytes": 1711217, ...}
"""

from __future__ import annotations

import argparse
import os
import select
import signal
import sys
import threading
import time
import tty
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tactile_driver.core import frame as fmt

FAULTS = ('drop', 'garbage', 'bit_flip', 'truncate')


@dataclass
class SkinFrames:
    """Frames to send: ``images (F, N, N)`` float32 newtons, ``labels (F,)`` class ids (strings)."""
    images: np.ndarray
    labels: list[str]


def simulate(objects, n_side: int = 64, poses_per_object: int = 5, seed: int = 0,
             press_depth: float = 0.010, noise_sigma: float = 0.001, mesh_dir=None,
             rest_frames: int = 0, zero_offset: float = 0.0) -> SkinFrames:
    """Simulated frames of ``objects`` (class ids), ``poses_per_object`` seeded poses each, in a
    seeded shuffled order. ``rest_frames`` untouched frames (noise only) come first;
    ``zero_offset`` adds a fixed per-taxel offset |N(0, zero_offset)| N to every frame, the same
    in every run (like one uncalibrated skin), so taring has something to remove."""
    from tactile_sim.core.dataset import generate_dataset
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(7,)))
    pert = np.sort(rng.choice(360, size=min(poses_per_object, 360), replace=False))
    ds = generate_dataset(tuple(objects), resolutions=(n_side,), press_depth=press_depth,
                          noise_sigma=noise_sigma, seed=seed, mesh_dir=mesh_dir,
                          perturbations=pert, progress=False)
    order = rng.permutation(len(ds))
    images = ds.raw[n_side][order]
    labels = [ds.class_names[k] for k in ds.labels[order]]
    if rest_frames:
        rest = np.clip(rng.normal(0.0, noise_sigma, (rest_frames, n_side, n_side)), 0.0, None)
        images = np.concatenate([rest.astype(np.float32), images])
        labels = [''] * rest_frames + labels
    if zero_offset:
        # the skin's own fixed offset: the same for every run of this device, whatever --seed
        unit = np.random.default_rng(np.random.SeedSequence(0, spawn_key=(8, n_side)))
        images = images + np.abs(unit.normal(0.0, zero_offset, (n_side, n_side))).astype(np.float32)
    return SkinFrames(images.astype(np.float32), labels)


@dataclass
class FaultPlan:
    """Per-frame fault probabilities, applied with a seeded generator."""
    drop: float = 0.0
    garbage: float = 0.0
    bit_flip: float = 0.0
    truncate: float = 0.0
    seed: int = 0


@dataclass
class SentFrame:
    """What the device did with one frame: its bytes on the wire and whether a driver can decode
    it (``intact``) — for tests that compare the driver's output with what was sent."""
    seq: int
    device_time_ns: int
    payload_type: int
    wire: bytes
    intact: bool
    fault: str | None
    label: str = ''


@dataclass
class FakeDevice:
    """Encodes frames with the device clock and injects faults; the writer is separate."""
    frames: SkinFrames
    encoding: str = 'f32'               # 'f32' newtons or 'u16' counts
    scale: float = 1e-6                 # newtons per count (u16)
    measurement_spec: object = None     # tactile_cs MeasurementSpec: send y = Phi x instead
    chain: object = None                # tactile_cs ChainSpec: measure through it (ADC: counts)
    spec_every: int = 0                 # resend the spec every this many frames (0 = at start only)
    faults: FaultPlan = field(default_factory=FaultPlan)
    clock_start_ns: int = 1_234_567_000_000
    skew_ppm: float = 0.0
    seq_start: int = 0
    stats: Counter = field(default_factory=Counter)

    def __post_init__(self):
        if self.encoding not in ('f32', 'u16'):
            raise ValueError(f"encoding must be 'f32' or 'u16', got {self.encoding!r}")
        self._rng = np.random.default_rng(np.random.SeedSequence(self.faults.seed, spawn_key=(9,)))
        self._op = self.measurement_spec.build() if self.measurement_spec is not None else None
        self._chain = None
        if self.chain is not None:
            if self._op is None:
                raise ValueError('a measurement chain needs a measurement spec (--measurements)')
            from tactile_cs.core.chain import MeasurementChain
            self._chain = MeasurementChain(self.chain, self._op)
        self._seq = self.seq_start
        self._t0 = None

    def device_time_ns(self) -> int:
        """The device clock: an arbitrary start, running at (1 + skew) x host monotonic time."""
        now = time.monotonic_ns()
        if self._t0 is None:
            self._t0 = now
        return self.clock_start_ns + int((now - self._t0) * (1.0 + self.skew_ppm * 1e-6))

    def _frame_bytes(self, index: int, t_ns: int) -> tuple[int, bytes]:
        image = self.frames.images[index % len(self.frames.images)]
        if self._chain is not None:
            # frame index = the chain's frame: its noise draw, the same on every run
            out = self._chain.measure(image.reshape(-1), first_frame=index)
            if out.counts is None:
                return fmt.MEASUREMENTS_F32, fmt.encode_frame(
                    fmt.MEASUREMENTS_F32, self._seq, t_ns, out.y.astype(np.float32))
            bits = self.chain.bits
            ptype = fmt.MEASUREMENTS_I16 if bits <= 16 else fmt.MEASUREMENTS_I32
            return ptype, fmt.encode_frame(ptype, self._seq, t_ns, out.counts, out.scale, bits)
        if self._op is not None:
            y = self._op.apply(image.reshape(-1).astype(np.float64)).astype(np.float32)
            return fmt.MEASUREMENTS_F32, fmt.encode_frame(fmt.MEASUREMENTS_F32, self._seq, t_ns, y)
        if self.encoding == 'u16':
            return fmt.IMAGE_U16, fmt.encode_frame(fmt.IMAGE_U16, self._seq, t_ns,
                                                   fmt.counts_for(image, self.scale), self.scale)
        return fmt.IMAGE_F32, fmt.encode_frame(fmt.IMAGE_F32, self._seq, t_ns, image)

    def spec_frame(self) -> SentFrame:
        """The measurement spec as one frame (intact; specs are never fault-injected)."""
        t_ns = self.device_time_ns()
        spec = self.measurement_spec.with_chain(self.chain)   # names the chain it measures through
        wire = fmt.encode_frame(fmt.SPEC_JSON, self._seq, t_ns, spec.to_json())
        sent = SentFrame(self._seq, t_ns, fmt.SPEC_JSON, wire, True, None)
        self._seq += 1
        self.stats['spec'] += 1
        return sent

    def next_frame(self, index: int, first: bool = False) -> list[SentFrame]:
        """Frame ``index`` of the sequence (with the spec before it at the ``first`` frame of a
        connection and every ``spec_every`` frames), faults applied."""
        out = []
        if self._op is not None and (first or index == 0
                                     or (self.spec_every and index % self.spec_every == 0)):
            out.append(self.spec_frame())
        t_ns = self.device_time_ns()
        ptype, wire = self._frame_bytes(index, t_ns)
        label = self.frames.labels[index % len(self.frames.labels)]
        f, r = self.faults, self._rng.random(4)
        fault = None
        if r[0] < f.drop:
            fault, wire = 'drop', b''
        elif r[1] < f.bit_flip:
            bit = int(self._rng.integers(8 * len(wire)))
            b = bytearray(wire)
            b[bit // 8] ^= 1 << (bit % 8)
            fault, wire = 'bit_flip', bytes(b)
        elif r[2] < f.truncate:
            fault, wire = 'truncate', wire[:int(self._rng.integers(1, len(wire)))]
        prefix = b''
        if r[3] < f.garbage:
            # garbage that contains no sync word (a real line glitch rarely forges one)
            junk = self._rng.integers(0, 256, int(self._rng.integers(1, 64)),
                                      dtype=np.uint8).tobytes()
            prefix = junk.replace(fmt.SYNC[:1], b'\x00')
            self.stats['garbage'] += 1
        if fault:
            self.stats[fault] += 1
        else:
            self.stats['intact'] += 1
        out.append(SentFrame(self._seq, t_ns, ptype, prefix + wire, fault is None, fault, label))
        self._seq += 1
        self.stats['frames'] += 1
        return out


def open_pty(link: str | os.PathLike | None = None) -> tuple[int, int, str]:
    """A raw-mode pseudo-terminal: ``(master_fd, slave_fd, slave_path)``.

    The slave is put in raw mode at once, before any byte is written: the default line
    discipline would translate CR to NL and hold input until a newline. The caller keeps
    ``slave_fd`` open while the device is "plugged in" (so the pty exists until a driver opens
    the path) and closes ``master_fd`` to unplug it: the driver's reads then fail with EIO.
    ``link``, if given, is (re)pointed at the slave path.
    """
    master, slave = os.openpty()
    tty.setraw(slave)
    path = os.ttyname(slave)
    if link is not None:
        link = Path(link)
        tmp = link.with_name(link.name + '.new')
        tmp.unlink(missing_ok=True)
        tmp.symlink_to(path)
        os.replace(tmp, link)
    return master, slave, path


def write_all(fd: int, data: bytes, stop: threading.Event | None = None) -> int:
    """Write ``data`` to ``fd``; returns the bytes written. With ``stop``, a full line (a pty
    nobody reads) is waited on in 0.05 s polls, not in a blocking write, and the rest is given
    up once ``stop`` is set: fewer bytes are returned."""
    view = memoryview(data)
    if stop is None:
        while view:
            view = view[os.write(fd, view):]
        return len(data)
    was_blocking = os.get_blocking(fd)
    os.set_blocking(fd, False)
    try:
        poller = select.poll()
        poller.register(fd, select.POLLOUT)
        while view and not stop.is_set():
            if not poller.poll(50):
                continue
            try:
                view = view[os.write(fd, view):]
            except BlockingIOError:
                continue
    finally:
        os.set_blocking(fd, was_blocking)
    return len(data) - len(view)


def reader_present(master_fd: int) -> bool:
    """Has some process the slave side of this pty open? (The master polls POLLHUP while no
    slave file descriptor is open: the pty's equivalent of a USB host dropping DTR.)"""
    poller = select.poll()
    poller.register(master_fd, select.POLLHUP)
    return not any(ev & select.POLLHUP for _, ev in poller.poll(0))


def wait_for_reader(master_fd: int, stop: threading.Event, settle_s: float = 0.1) -> bool:
    """Block until a driver opens the pty (False if ``stop`` is set first). ``settle_s`` lets
    the opener finish configuring the port: pyserial flushes its input right after opening."""
    while not stop.is_set():
        if reader_present(master_fd):
            return not stop.wait(settle_s)
        stop.wait(0.02)
    return False


def stream(device: FakeDevice, fd: int, rate_hz: float, max_frames: int = 0,
           stop: threading.Event | None = None, on_sent=None, start: int = 0,
           alive=None) -> int:
    """Write frames ``start, start + 1, ...`` to ``fd`` at ``rate_hz`` (0 = as fast as the line
    takes them) until ``max_frames`` (0 = forever), ``stop``, or ``alive()`` turns False;
    ``on_sent(SentFrame)`` sees every frame. Returns the number of frames written (the last one
    possibly in part, when ``stop`` came during its write). An OSError of the line (unplugged)
    propagates."""
    t0 = time.monotonic()
    k = 0
    while (not max_frames or k < max_frames) and not (stop is not None and stop.is_set()):
        if alive is not None and not alive():
            break
        if rate_hz > 0:
            delay = t0 + k / rate_hz - time.monotonic()
            if delay > 0:
                if stop is not None:
                    if stop.wait(delay):
                        break
                else:
                    time.sleep(delay)
        for sent in device.next_frame(start + k, first=(k == 0)):
            if sent.wire:
                device.stats['bytes'] += write_all(fd, sent.wire, stop)
            if on_sent is not None:
                on_sent(sent)
        k += 1
    return k


#: The keys of the ``counts`` line, in order (0 when nothing of the kind happened).
COUNT_KEYS = ('frames', 'intact', 'spec', 'bytes') + FAULTS


def report(stats, why: str) -> str:
    """The two end-of-run lines: what was sent and corrupted, in words and as JSON."""
    import json
    c = {k: int(stats.get(k, 0)) for k in COUNT_KEYS}
    corrupted = c['drop'] + c['bit_flip'] + c['truncate']
    words = (f'fake_device: {why}: sent {c["frames"]} frames ({c["intact"]} intact'
             + (f', {c["spec"]} spec' if c['spec'] else '') + f') in {c["bytes"]} bytes; '
             f'corrupted {corrupted}: {c["drop"]} dropped, {c["bit_flip"]} bit-flipped, '
             f'{c["truncate"]} truncated; garbage before {c["garbage"]} frame(s)')
    return words + '\nfake_device: counts ' + json.dumps(c, separators=(', ', ': '))


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='tactile fake-device', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument('--pty', action='store_true', help='open a pseudo-terminal; print its path')
    where.add_argument('--port', help='write to this existing serial port / pty / file')
    p.add_argument('--link', help='with --pty: also point this symlink at the pty')
    p.add_argument('--objects', nargs='+', default=['banana', 'cracker_box', 'racquetball'],
                   help='class ids of the objects to press (tactile_sim.core.objects.CLASS_NAMES)')
    p.add_argument('--poses-per-object', type=int, default=10)
    p.add_argument('--resolution', type=int, default=64, help='taxels per side N')
    p.add_argument('--mesh-dir', default=None, help='YCB meshes (default: built-in stand-ins)')
    p.add_argument('--seed', type=int, default=0, help='seed of poses, noise and order')
    p.add_argument('--rate', type=float, default=100.0, help='frames per second (0 = flat out)')
    p.add_argument('--max-frames', type=int, default=0,
                   help='stop after this many (0 = cycle forever)')
    p.add_argument('--encoding', choices=('f32', 'u16'), default='f32')
    p.add_argument('--scale', type=float, default=1e-6, help='newtons per count (u16)')
    p.add_argument('--rest-frames', type=int, default=0, help='untouched frames first (for tare)')
    p.add_argument('--zero-offset', type=float, default=0.0,
                   help='fixed per-taxel zero offset scale (N), like an uncalibrated skin')
    p.add_argument('--measurements', type=int, default=0, metavar='M',
                   help='send y = Phi x (M values) instead of images, and the spec at start')
    p.add_argument('--kind', default='sbhe')
    p.add_argument('--block-size', type=int, default=32)
    p.add_argument('--phi-seed', type=int, default=0)
    p.add_argument('--chain', default='', metavar='SPEC',
                   help='with --measurements: measure through this chain (bits=12,full_scale=0.64,'
                        'sigma_y=0.001,... or a chain file; tactile_cs.core.chain); with bits '
                        'the skin sends ADC counts and their scale (default: ideal, float32 y)')
    p.add_argument('--spec-every', type=int, default=0,
                   help='also resend the spec every K frames (0 = only when a driver opens the '
                        'port)')
    p.add_argument('--skew-ppm', type=float, default=0.0, help='device clock rate error')
    for name in FAULTS:
        p.add_argument('--' + name.replace('_', '-') + ('s' if name == 'bit_flip' else ''),
                       dest=name, type=float, default=0.0, metavar='P',
                       help=f'probability per frame of a {name.replace("_", " ")}')
    p.add_argument('--fault-seed', type=int, default=0)
    return p


def main(argv=None) -> int:
    stop, streaming = threading.Event(), threading.Event()
    caught = []

    def on_signal(signum, _frame):
        # only once, so the summary on the way out is not cut short by a second signal; while
        # streaming only flag: every wait and write watches `stop`, and an exception raised
        # between two counter updates would leave the counts inconsistent
        if stop.is_set():
            return
        caught.append(signal.Signals(signum).name)
        stop.set()
        if not streaming.is_set():
            raise KeyboardInterrupt
    for sig in (signal.SIGINT, signal.SIGTERM):     # first: Ctrl-C while simulating ends with 0
        signal.signal(sig, on_signal)
    args = _parser().parse_args(argv)
    try:
        spec = chain = None
        if args.measurements:
            from tactile_cs.core.chain import parse_chain
            from tactile_cs.core.sbhe import make_operator
            spec = make_operator(args.kind, args.resolution ** 2, args.measurements,
                                 args.block_size, args.phi_seed).spec
            chain = parse_chain(args.chain)
            chain = None if chain.is_ideal else chain
        elif args.chain:
            raise ValueError('--chain needs --measurements M')
        frames = simulate(args.objects, args.resolution, args.poses_per_object, args.seed,
                          mesh_dir=args.mesh_dir, rest_frames=args.rest_frames,
                          zero_offset=args.zero_offset)
        device = FakeDevice(frames, encoding=args.encoding, scale=args.scale,
                            measurement_spec=spec, chain=chain, spec_every=args.spec_every,
                            faults=FaultPlan(args.drop, args.garbage, args.bit_flip, args.truncate,
                                             args.fault_seed), skew_ppm=args.skew_ppm)
    except (ValueError, OSError) as exc:
        print(f'fake_device: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 0
    slave = None
    try:
        streaming.set()     # from here on a signal only flags
        if args.pty:
            fd, slave, path = open_pty(args.link)
            os.close(slave)    # only the driver holds the slave: its open/close is our "DTR"
            slave = None
        else:
            path = args.port
            fd = os.open(path, os.O_WRONLY | os.O_NOCTTY)
            if os.isatty(fd):
                tty.setraw(fd)
    except OSError as exc:
        print(f'fake_device: error: cannot open {args.port or "a pty"}: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 0
    code = 0
    try:
        print(f'fake_device: {path}' + (f' (link {args.link})' if args.link else ''), flush=True)
        sent = 0
        if not args.pty:
            sent = stream(device, fd, args.rate, args.max_frames, stop)
        while args.pty and not stop.is_set() and (not args.max_frames or sent < args.max_frames):
            # a pty: stream while a driver has it open; wait (and start over with the spec)
            # whenever it closes, like a USB skin that follows the host's DTR line
            if not wait_for_reader(fd, stop):
                break
            print('fake_device: reader connected', file=sys.stderr, flush=True)
            try:
                sent += stream(device, fd, args.rate, args.max_frames and args.max_frames - sent,
                               stop, start=sent, alive=lambda: reader_present(fd))
            except OSError:
                pass     # the reader went away mid-write
        if not stop.is_set():
            print(report(device.stats, 'finished'), file=sys.stderr, flush=True)
            if args.pty:
                stop.wait()   # keep the pty (and its unread bytes) until told to stop
        why = f'interrupted ({caught[0]})' if caught else 'stopped'
    except OSError as exc:
        why, code = f'line closed ({exc})', 1
    finally:
        os.close(fd)
    print(report(device.stats, why), file=sys.stderr, flush=True)
    return code


if __name__ == '__main__':
    sys.exit(main())
