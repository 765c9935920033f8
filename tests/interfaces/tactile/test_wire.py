"""Wire format: encoding by hand, incremental decoding, resynchronisation, counters."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from interfaces.tactile.wire import (
    BINARY_FRAME_SIZE,
    SYNC,
    AutoDecoder,
    BinaryDecoder,
    TextLineDecoder,
    crc16_ccitt_false,
    decode_all,
    encode_binary,
    encode_text,
    make_decoder,
)

VALUES = np.arange(55, dtype=np.uint16).reshape(11, 5) * 70


def test_crc_is_ccitt_false_check_value() -> None:
    # The catalogue check value of CRC-16/CCITT-FALSE for "123456789".
    assert crc16_ccitt_false(b"123456789") == 0x29B1


def test_binary_frame_layout_by_hand() -> None:
    frame = encode_binary(0x1234, VALUES)
    assert len(frame) == BINARY_FRAME_SIZE == 117
    assert frame[:2] == b"\xaa\x55"
    assert frame[2] == 55
    assert frame[3:5] == b"\x34\x12"  # seq, little-endian
    # row 0 col 1 is the second value: 70 = 0x0046, little-endian
    assert frame[7:9] == b"\x46\x00"
    # value index = row * 5 + col: row 2, col 3 -> index 13
    (v13,) = struct.unpack_from("<H", frame, 5 + 2 * 13)
    assert v13 == VALUES[2, 3] == 13 * 70
    (crc,) = struct.unpack_from("<H", frame, 115)
    assert crc == crc16_ccitt_false(frame[2:115])


def test_text_line_by_hand() -> None:
    line = encode_text(VALUES)
    assert line.endswith(b"\n")
    assert line.split(b",")[:3] == [b"0", b"70", b"140"]
    assert len(line.split(b",")) == 55


@pytest.mark.parametrize("bad", [np.zeros(54), np.full(55, -1), np.full(55, 70000)])
def test_encode_refuses_bad_values(bad: np.ndarray) -> None:
    with pytest.raises(ValueError, match="frame"):
        encode_binary(0, bad)


def test_round_trip_byte_by_byte() -> None:
    data = b"".join(encode_binary(s, VALUES + s) for s in range(5))
    decoder = BinaryDecoder()
    frames = [f for b in data for f in decoder.feed(bytes([b]))]
    assert [f.seq for f in frames] == [0, 1, 2, 3, 4]
    np.testing.assert_array_equal(frames[3].values, VALUES + 3)
    assert decoder.stats.frames == 5 and decoder.stats.dropped == 0 and decoder.stats.garbage_bytes == 0


def test_resync_after_garbage_and_fake_sync() -> None:
    junk = b"\x00\xff" + SYNC + b"\x37" + b"noise" + SYNC  # a fake sync with a wrong length, then a dangling one
    frames, stats = decode_all(junk + encode_binary(7, VALUES) + b"\xaa", "binary")
    assert [f.seq for f in frames] == [7]
    assert stats.length_errors == 1
    assert stats.garbage_bytes > 0


def test_bad_crc_is_dropped_and_counted() -> None:
    bad = bytearray(encode_binary(1, VALUES))
    bad[40] ^= 0x01
    frames, stats = decode_all(encode_binary(0, VALUES) + bytes(bad) + encode_binary(2, VALUES), "binary")
    assert [f.seq for f in frames] == [0, 2]
    assert stats.crc_errors == 1
    assert stats.seq_gaps == 1 and stats.frames_lost == 1


def test_truncated_frame_does_not_swallow_the_next() -> None:
    data = encode_binary(0, VALUES) + encode_binary(1, VALUES)[:60] + encode_binary(2, VALUES)
    frames, stats = decode_all([data[i : i + 13] for i in range(0, len(data), 13)], "binary")
    assert [f.seq for f in frames] == [0, 2]
    assert stats.crc_errors == 1


def test_sequence_gap_and_wrap() -> None:
    seqs = [65534, 65535, 0, 1, 5]
    frames, stats = decode_all(b"".join(encode_binary(s, VALUES) for s in seqs), "binary")
    assert [f.seq for f in frames] == seqs
    assert stats.seq_gaps == 1 and stats.frames_lost == 3


def test_text_lines_wrong_length_and_malformed() -> None:
    good = encode_text(VALUES)
    data = good + b"1,2,3\r\n" + b"hello\n" + good.replace(b"70", b"x7", 1) + good.rstrip(b"\n") + b"\r\n"
    decoder = TextLineDecoder()
    frames = decoder.feed(data)
    assert [f.seq for f in frames] == [0, 1]
    np.testing.assert_array_equal(frames[1].values, VALUES)
    assert decoder.stats.length_errors == 1
    assert decoder.stats.malformed == 2


def test_text_line_without_newline_is_bounded() -> None:
    decoder = TextLineDecoder()
    assert decoder.feed(b"1" * 10_000) == []
    assert decoder.stats.malformed == 1
    assert decoder.feed(encode_text(VALUES))[0].values[0, 1] == 70


def test_auto_detects_either_format() -> None:
    auto = AutoDecoder()
    assert auto.feed(b"junk\n" + encode_text(VALUES))[0].values[10, 4] == VALUES[10, 4]
    assert auto.format == "text"
    auto = AutoDecoder()
    assert auto.feed(b"junk\n" + encode_binary(9, VALUES))[0].seq == 9
    assert auto.format == "binary"


def test_unknown_format_is_named() -> None:
    with pytest.raises(ValueError, match="'morse'"):
        make_decoder("morse")


@settings(max_examples=60, deadline=None)
@given(
    junk=st.lists(st.binary(max_size=300), min_size=1, max_size=6),
    seqs=st.lists(st.integers(0, 65535), min_size=1, max_size=5),
    cut=st.integers(1, 200),
)
def test_garbage_never_breaks_valid_frames(junk: list[bytes], seqs: list[int], cut: int) -> None:
    """Any garbage between complete frames: every frame after a garbage gap is still found."""
    parts = []
    for j, s in zip(junk, seqs, strict=False):
        parts += [j, b"\x00" * 117, encode_binary(s, VALUES)]  # 117 zero bytes end any half-frame
    data = b"".join(parts)
    frames, stats = decode_all([data[i : i + cut] for i in range(0, len(data), cut)], "binary")
    expected = [s for _, s in zip(junk, seqs, strict=False)]
    assert [f.seq for f in frames][-len(expected):] == expected
    for f in frames:
        assert f.values.shape == (11, 5)
