"""The serial frame format: round trips, resynchronisation, and that nothing corrupt gets out."""

import zlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tactile_driver.core import frame as fmt
from tactile_driver.core.frame import FrameDecoder, encode_frame

pytestmark = pytest.mark.pure


def image(seed=0, n=8):
    return np.random.default_rng(seed).random((n, n), dtype=np.float32) * 0.02


def frames(k, n=8, start=0):
    return [encode_frame(fmt.IMAGE_F32, start + i, 1000 * (start + i), image(start + i, n))
            for i in range(k)]


def test_layout_matches_the_documented_table():
    a = image(1, 4)
    wire = encode_frame(fmt.IMAGE_F32, 7, 123456789, a)
    assert wire[:4] == bytes.fromhex('a55ac33c') and wire[4] == 1 and wire[5] == 0
    assert int.from_bytes(wire[6:8], 'little') == 4 and int.from_bytes(wire[8:10], 'little') == 4
    assert int.from_bytes(wire[12:16], 'little') == 7
    assert int.from_bytes(wire[16:24], 'little') == 123456789
    assert int.from_bytes(wire[28:32], 'little') == 64
    assert int.from_bytes(wire[32:36], 'little') == zlib.crc32(wire[:32])
    assert wire[36:100] == a.astype('<f4').tobytes()
    assert int.from_bytes(wire[100:104], 'little') == zlib.crc32(wire[:100])
    assert len(wire) == fmt.HEADER_SIZE + 64 + 4


def test_round_trip_all_payload_types_and_uint16_scale():
    a = image(2, 16)
    counts = fmt.counts_for(a, 1e-6)
    y = np.arange(5, dtype=np.float32)
    wire = (encode_frame(fmt.IMAGE_F32, 0, 10, a) + encode_frame(fmt.IMAGE_U16, 1, 20, counts, 1e-6)
            + encode_frame(fmt.MEASUREMENTS_F32, 2, 30, y) + encode_frame(fmt.SPEC_JSON, 3, 40,
                                                                          '{"a": 1}'))
    dec = FrameDecoder()
    out = dec.feed(wire)
    assert [f.kind for f in out] == ['image_f32', 'image_u16', 'measurements_f32', 'spec_json']
    np.testing.assert_array_equal(out[0].data, a)
    np.testing.assert_allclose(out[1].data, a, atol=0.6e-6)   # quantised to 1 uN counts
    assert out[1].data.dtype == np.float32 and out[1].scale == pytest.approx(1e-6)
    np.testing.assert_array_equal(out[2].data, y.reshape(1, -1))
    assert out[3].data == b'{"a": 1}'
    assert [f.device_time_ns for f in out] == [10, 20, 30, 40]
    assert dec.stats['frames'] == 4 and sum(v for k, v in dec.stats.items() if k != 'frames') == 0


def test_byte_by_byte_feed_gives_the_same_frames():
    wire = b''.join(frames(3))
    dec = FrameDecoder()
    out = [f for b in wire for f in dec.feed(bytes([b]))]
    assert [f.seq for f in out] == [0, 1, 2] and dec.buffered == 0


def test_garbage_between_frames_is_skipped_and_counted():
    f = frames(3)
    wire = b'\x00\x01junk' + f[0] + b'\xa5\x5a' + b'xyz' * 10 + f[1] + b'\xa5' + f[2]
    dec = FrameDecoder()
    assert [x.seq for x in dec.feed(wire)] == [0, 1, 2]
    assert dec.stats['garbage_bytes'] == 6 + 2 + 30 + 1


def test_every_single_bit_flip_is_rejected_and_the_next_frame_survives():
    f = frames(2, n=2)
    for bit in range(8 * len(f[0])):
        bad = bytearray(f[0])
        bad[bit // 8] ^= 1 << (bit % 8)
        dec = FrameDecoder()
        out = dec.feed(bytes(bad) + f[1])
        assert [x.seq for x in out] == [1], bit
        errors = dec.stats['crc'] + dec.stats['header_crc'] + dec.stats['truncated']
        assert errors == 1 or (bit < 32 and dec.stats['garbage_bytes'] > 0), (bit, dec.stats)


def test_truncated_frame_is_counted_and_following_frames_are_not_lost():
    f = frames(3)
    for cut in (2, 10, 36, 40, len(f[1]) - 1):
        dec = FrameDecoder()
        out = dec.feed(f[0] + f[1][:cut] + f[2])
        assert [x.seq for x in out] == [0, 2], cut
        if cut > 4:
            assert dec.stats['truncated'] == 1, (cut, dec.stats)
        assert dec.stats['seq_gaps'] == 1 and dec.stats['frames_missed'] == 1


def test_partial_frame_at_disconnect_counts_as_truncated():
    f = frames(2)
    dec = FrameDecoder()
    assert len(dec.feed(f[0] + f[1][:50])) == 1
    dec.reset()
    assert dec.stats['truncated'] == 1 and dec.buffered == 0


def test_sequence_gaps_restarts_and_wrap():
    wire = b''.join(encode_frame(fmt.IMAGE_F32, s, 0, image(0, 2)) for s in
                    (2 ** 32 - 2, 2 ** 32 - 1, 0, 3, 4, 1, 1))
    dec = FrameDecoder()
    assert len(dec.feed(wire)) == 7
    assert dec.stats['seq_gaps'] == 1 and dec.stats['frames_missed'] == 2
    assert dec.stats['seq_restarts'] == 1 and dec.stats['seq_repeats'] == 1


@pytest.mark.parametrize('field, value, why', [(4, 2, 'version'), (5, 9, 'payload_type')])
def test_crc_valid_but_unsupported_header_is_refused(field, value, why):
    good = frames(1)[0]
    header = bytearray(good[:32])
    header[field] = value
    forged = bytes(header) + zlib.crc32(header).to_bytes(4, 'little') + good[36:]
    dec = FrameDecoder()
    assert dec.feed(forged + frames(1, start=5)[0])[0].seq == 5
    assert dec.stats[f'bad_header.{why}'] == 1


def test_huge_claimed_length_is_refused_without_waiting():
    good = frames(1)[0]
    header = bytearray(good[:32])
    header[28:32] = (2 ** 31).to_bytes(4, 'little')
    forged = bytes(header) + zlib.crc32(header).to_bytes(4, 'little')
    dec = FrameDecoder()
    assert [x.seq for x in dec.feed(forged + frames(1, start=3)[0])] == [3]
    assert dec.stats['bad_header.size'] == 1


def test_encoder_refuses_what_the_format_cannot_carry():
    with pytest.raises(ValueError):
        encode_frame(fmt.IMAGE_U16, 0, 0, np.full((2, 2), 70000))
    with pytest.raises(ValueError):
        encode_frame(7, 0, 0, image())
    with pytest.raises(ValueError):
        encode_frame(fmt.SPEC_JSON, 0, 0, 'x' * (fmt.MAX_SPEC_BYTES + 1))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 2), st.integers(0, 10 ** 6)), min_size=1, max_size=8),
       st.binary(max_size=64), st.integers(0, 10 ** 9))
def test_fuzz_decoder_yields_only_frames_that_were_sent_intact(ops, junk, seed):
    """Random garbage, bit flips and cuts: every decoded frame equals a sent intact frame."""
    rng = np.random.default_rng(seed)
    sent = {}
    wire = bytearray()
    for seq, (op, r) in enumerate(ops):
        a = image(seq, 3)
        f = encode_frame(fmt.IMAGE_F32, seq, seq, a)
        if op == 1:
            f = bytearray(f)
            f[r % len(f)] ^= 1 << (r % 8)
            f = bytes(f)
        elif op == 2:
            f = f[:r % len(f)]
        else:
            sent[seq] = a
        wire += junk[:r % (len(junk) + 1)] + f
    dec = FrameDecoder()
    out = []
    pos = 0
    while pos < len(wire):
        step = int(rng.integers(1, 200))
        out += dec.feed(bytes(wire[pos:pos + step]))
        pos += step
    for fr in out:
        assert fr.seq in sent
        np.testing.assert_array_equal(fr.data, sent[fr.seq])


# ---- measurements as ADC counts (payload types 4 and 5) --------------------------------------

def chain_output(bits=12, m=16, seed=3):
    """A measurement chain's codes and scale for a few random presses (tactile_cs.core.chain)."""
    from tactile_cs.core.chain import ChainSpec, MeasurementChain
    from tactile_cs.core.sbhe import make_operator
    op = make_operator('sbhe', n=64, m=m, block_size=16, seed=seed)
    x = np.random.default_rng(seed).random((4, 64)) * 0.02
    return MeasurementChain(ChainSpec(bits=bits, full_scale=0.16, sigma_y=1e-3), op).measure(x)


@pytest.mark.parametrize('ptype, bits', [(fmt.MEASUREMENTS_I16, 12), (fmt.MEASUREMENTS_I16, 16),
                                         (fmt.MEASUREMENTS_I32, 20), (fmt.MEASUREMENTS_I32, 1)])
def test_adc_counts_round_trip_to_the_chains_y_in_float32(ptype, bits):
    out = chain_output(bits)
    wire = b''.join(encode_frame(ptype, k, 10 * k, out.counts[k], out.scale, bits)
                    for k in range(len(out.counts)))
    dec = FrameDecoder()
    got = dec.feed(wire)
    assert [f.kind for f in got] == [fmt.PAYLOAD_TYPES[ptype]] * 4
    for f, counts, y in zip(got, out.counts, out.y, strict=True):
        assert f.bits == bits and f.scale == out.scale          # the float64 scale, exactly
        np.testing.assert_array_equal(f.counts[0], counts)
        assert f.data.dtype == np.float32 and f.data.shape == (1, 16)
        # bit for bit the float32 of the chain's y = (c + 1/2) * scale
        assert f.data[0].tobytes() == y.astype(np.float32).tobytes()
    assert dec.stats['frames'] == 4 and dec.rejected == 0


def test_adc_counts_layout_bits_in_the_header_and_float64_scale_first_in_the_payload():
    counts = np.array([-2048, -1, 0, 2047])
    wire = encode_frame(fmt.MEASUREMENTS_I16, 9, 5, counts, 0.1, bits=12)
    assert wire[5] == 4 and int.from_bytes(wire[10:12], 'little') == 12
    assert np.frombuffer(wire[24:28], '<f4')[0] == 1.0            # header scale unused
    assert int.from_bytes(wire[28:32], 'little') == 8 + 2 * 4
    assert np.frombuffer(wire[36:44], '<f8')[0] == 0.1
    assert wire[44:52] == counts.astype('<i2').tobytes()
    assert int.from_bytes(wire[52:56], 'little') == zlib.crc32(wire[:52])


def test_every_bit_flip_of_a_counts_frame_is_rejected():
    good = encode_frame(fmt.MEASUREMENTS_I32, 0, 1, np.arange(-3, 3), 1e-4, bits=8)
    after = encode_frame(fmt.MEASUREMENTS_I32, 1, 2, np.arange(3), 1e-4, bits=8)
    for bit in range(8 * len(good)):
        bad = bytearray(good)
        bad[bit // 8] ^= 1 << (bit % 8)
        dec = FrameDecoder()
        assert [f.seq for f in dec.feed(bytes(bad) + after)] == [1], bit


def forged_counts(ptype, bits, payload, seq=0):
    """A frame with both CRCs right around whatever header bits and payload it is given."""
    elem = 2 if ptype == fmt.MEASUREMENTS_I16 else 4
    m = (len(payload) - 8) // elem
    header = fmt.HEADER.pack(fmt.SYNC, 1, ptype, 1, m, bits, seq, 0, 1.0, len(payload))
    head = header + zlib.crc32(header).to_bytes(4, 'little')
    return head + payload + zlib.crc32(head + payload).to_bytes(4, 'little')


@pytest.mark.parametrize('scale, counts, why', [
    (0.5, [0, 128], 'range'), (0.5, [-129, 0], 'range'),
    (0.0, [0, 1], 'scale'), (-1.0, [0, 1], 'scale'), (float('nan'), [0, 1], 'scale'),
    (float('inf'), [0, 1], 'scale')])
def test_intact_counts_outside_their_bits_or_with_a_bad_scale_are_refused(scale, counts, why):
    payload = np.float64(scale).tobytes() + np.array(counts, '<i2').tobytes()
    nxt = encode_frame(fmt.MEASUREMENTS_I16, 1, 0, np.array([1, 2]), 0.5, bits=8)
    dec = FrameDecoder()
    assert [f.seq for f in dec.feed(forged_counts(fmt.MEASUREMENTS_I16, 8, payload) + nxt)] == [1]
    assert dec.stats[f'bad_payload.{why}'] == 1 and dec.rejected == 1
    assert dec.stats['garbage_bytes'] == 0      # the refused frame is skipped whole


@pytest.mark.parametrize('ptype, bits, length_delta, why', [
    (fmt.MEASUREMENTS_I16, 0, 0, 'bits'), (fmt.MEASUREMENTS_I16, 17, 0, 'bits'),
    (fmt.MEASUREMENTS_I32, 33, 0, 'bits'), (fmt.MEASUREMENTS_I16, 8, -8, 'size'),
    (fmt.MEASUREMENTS_I16, 8, 2, 'size')])
def test_counts_header_with_wrong_bits_or_length_is_refused(ptype, bits, length_delta, why):
    payload = np.float64(0.5).tobytes() + np.zeros(4, '<i2' if ptype == 4 else '<i4').tobytes()
    header = fmt.HEADER.pack(fmt.SYNC, 1, ptype, 1, 4, bits, 0, 0, 1.0,
                             len(payload) + length_delta)
    forged = header + zlib.crc32(header).to_bytes(4, 'little') + payload + b'\0' * 4
    dec = FrameDecoder()
    nxt = encode_frame(fmt.MEASUREMENTS_I16, 1, 0, np.array([1, 2]), 0.5, bits=8)
    assert [f.seq for f in dec.feed(forged + nxt)] == [1]
    assert dec.stats[f'bad_header.{why}'] == 1


def test_counts_encoder_refuses_codes_outside_their_bits_and_bad_scales_or_bits():
    ok = np.array([-128, 127])
    encode_frame(fmt.MEASUREMENTS_I16, 0, 0, ok, 1.0, bits=8)
    for kw in (dict(bits=None), dict(bits=0), dict(bits=17), dict(bits=True)):
        with pytest.raises(ValueError, match='bits'):
            encode_frame(fmt.MEASUREMENTS_I16, 0, 0, ok, 1.0, **kw)
    with pytest.raises(ValueError, match='bits'):
        encode_frame(fmt.MEASUREMENTS_I32, 0, 0, ok, 1.0, bits=33)
    for bad in (np.array([-129, 0]), np.array([0, 128]), np.array([0.0, 1.0])):
        with pytest.raises(ValueError, match='integers in -128..127'):
            encode_frame(fmt.MEASUREMENTS_I16, 0, 0, bad, 1.0, bits=8)
    for scale in (0.0, -1.0, float('nan'), float('inf')):
        with pytest.raises(ValueError, match='scale'):
            encode_frame(fmt.MEASUREMENTS_I16, 0, 0, ok, scale, bits=8)
