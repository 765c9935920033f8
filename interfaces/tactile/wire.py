"""Wire format of the tactile sensor board (NUCLEO-F030R8 over USB serial).

Two framings are accepted; ``docs/tactile-realtime.md`` is the firmware
writer's specification and must agree with this module.

Binary frame (117 bytes, all multi-byte fields little-endian)::

    offset  size  field
    0       2     sync: 0xAA 0x55
    2       1     n_taxels: 55 (rows x cols, a length check)
    3       2     seq: uint16, +1 per frame, wraps 65535 -> 0
    5       110   55 x uint16 ADC values, row-major (11 rows around the
                  circumference, 5 columns along the axis): index = row*5 + col
    115     2     crc: CRC-16/CCITT-FALSE over bytes 2..114 (n_taxels, seq,
                  values), stored little-endian

CRC-16/CCITT-FALSE: polynomial 0x1021, initial value 0xFFFF, no input or
output reflection, no final XOR; check value 0x29B1 for ASCII "123456789"
(``binascii.crc_hqx(data, 0xFFFF)``).

Text line: 55 decimal integers 0..65535 separated by commas (spaces allowed),
row-major as above, ended by ``\\n`` (``\\r\\n`` accepted). Lines carry no
sequence number; the decoder numbers them itself.

The decoders are incremental: feed them whatever bytes arrived, get back the
complete frames found so far. They resynchronise after garbage, drop and
count frames with a bad CRC or a wrong length, and count sequence gaps.
"""

from __future__ import annotations

import binascii
import logging
import struct
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal, NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "BINARY_FRAME_SIZE",
    "NOMINAL_RATE_HZ",
    "N_COLS",
    "N_ROWS",
    "N_TAXELS",
    "SEQ_MODULUS",
    "SYNC",
    "AutoDecoder",
    "BinaryDecoder",
    "RawFrame",
    "TextLineDecoder",
    "WireDecoder",
    "WireFormat",
    "WireStats",
    "crc16_ccitt_false",
    "decode_all",
    "encode_binary",
    "encode_text",
    "make_decoder",
]

logger = logging.getLogger(__name__)

N_ROWS = 11
N_COLS = 5
N_TAXELS = N_ROWS * N_COLS
NOMINAL_RATE_HZ = 50.0  # the board streams about 50 frames per second (the rate a stream of frames advertises)
SYNC = b"\xaa\x55"
SEQ_MODULUS = 1 << 16
_HEADER = struct.Struct("<2sBH")  # sync, n_taxels, seq
_CRC = struct.Struct("<H")
_PAYLOAD_SIZE = 2 * N_TAXELS
BINARY_FRAME_SIZE = _HEADER.size + _PAYLOAD_SIZE + _CRC.size  # 117
MAX_TEXT_LINE = 64 * N_TAXELS  # longer without a newline: garbage, dropped

WireFormat = Literal["binary", "text", "auto"]


def crc16_ccitt_false(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, xorout 0)."""
    return binascii.crc_hqx(data, 0xFFFF)


class RawFrame(NamedTuple):
    """One decoded frame, before tare.

    Attributes
    ----------
    seq : int
        Sequence number, 0..65535.
    values : ndarray of shape (11, 5), uint16
        ADC counts, rows around the circumference.
    """

    seq: int
    values: NDArray[np.uint16]


@dataclass
class WireStats:
    """Counters of what a decoder saw (all cumulative).

    Attributes
    ----------
    frames : int
        Valid frames returned.
    crc_errors : int
        Binary frames dropped for a bad CRC (including truncated frames,
        which run into the next frame's bytes).
    length_errors : int
        Binary frames with a wrong ``n_taxels`` field, or text lines with a
        number of values other than 55.
    malformed : int
        Text lines that are not comma-separated integers in 0..65535, or
        longer than the line limit.
    garbage_bytes : int
        Bytes skipped while looking for a frame start.
    seq_gaps : int
        Times the sequence number jumped by more than one.
    frames_lost : int
        Frames missing according to those jumps.
    """

    frames: int = 0
    crc_errors: int = 0
    length_errors: int = 0
    malformed: int = 0
    garbage_bytes: int = 0
    seq_gaps: int = 0
    frames_lost: int = 0

    @property
    def dropped(self) -> int:
        """Frames received but refused (CRC, length, malformed)."""
        return self.crc_errors + self.length_errors + self.malformed


def _as_counts(values: ArrayLike) -> NDArray[np.uint16]:
    arr = np.asarray(values)
    if arr.size != N_TAXELS:
        raise ValueError(f"frame has {arr.size!r} values, expected {N_TAXELS} ({N_ROWS} x {N_COLS})")
    if not np.all(np.isfinite(arr)) or arr.min() < 0 or arr.max() >= SEQ_MODULUS:
        raise ValueError(f"frame values must be integers in 0..65535, got range {arr.min()!r}..{arr.max()!r}")
    return np.ascontiguousarray(arr.reshape(N_ROWS, N_COLS), dtype="<u2")


def encode_binary(seq: int, values: ArrayLike) -> bytes:
    """Encode one binary frame.

    Parameters
    ----------
    seq : int
        Sequence number; taken modulo 65536.
    values : array_like of 55 integers, shape (11, 5) or (55,)
        ADC counts 0..65535, row-major.

    Returns
    -------
    bytes
        The 117-byte frame.
    """
    counts = _as_counts(values)
    body = _HEADER.pack(SYNC, N_TAXELS, int(seq) % SEQ_MODULUS)[2:] + counts.tobytes()
    return SYNC + body + _CRC.pack(crc16_ccitt_false(body))


def encode_text(values: ArrayLike) -> bytes:
    """Encode one text line: 55 comma-separated integers and ``\\n``."""
    counts = _as_counts(values)
    return (",".join(str(int(v)) for v in counts.ravel()) + "\n").encode("ascii")


class WireDecoder(Protocol):
    """An incremental decoder: bytes in, complete frames out."""

    @property
    def stats(self) -> WireStats:
        """The decoder's counters (frames, CRC errors, gaps, garbage bytes)."""
        ...

    def feed(self, data: bytes) -> list[RawFrame]:
        """Consume ``data``; return the frames completed by it, in order."""
        ...


class _SeqTracker:
    def __init__(self, stats: WireStats) -> None:
        self._stats = stats
        self._last: int | None = None

    def see(self, seq: int) -> None:
        if self._last is not None:
            gap = (seq - self._last - 1) % SEQ_MODULUS
            if gap:
                self._stats.seq_gaps += 1
                self._stats.frames_lost += gap
                logger.debug("sequence gap: %d -> %d (%d lost)", self._last, seq, gap)
        self._last = seq


class BinaryDecoder:
    """Incremental decoder of binary frames (see the module docstring)."""

    def __init__(self) -> None:
        self.stats = WireStats()
        self._buf = bytearray()
        self._seq = _SeqTracker(self.stats)

    def feed(self, data: bytes) -> list[RawFrame]:
        self._buf += data
        buf = self._buf
        out: list[RawFrame] = []
        pos = 0
        while True:
            start = buf.find(SYNC, pos)
            if start < 0:
                # Keep a trailing 0xAA: it may be the first half of a sync.
                keep = 1 if buf.endswith(SYNC[:1]) else 0
                self.stats.garbage_bytes += len(buf) - pos - keep
                pos = len(buf) - keep
                break
            self.stats.garbage_bytes += start - pos
            pos = start
            if len(buf) - start < _HEADER.size:
                break
            _, n_taxels, seq = _HEADER.unpack_from(buf, start)
            if n_taxels != N_TAXELS:
                self.stats.length_errors += 1
                pos = start + 1  # resynchronise just past this sync
                continue
            if len(buf) - start < BINARY_FRAME_SIZE:
                break
            end = start + BINARY_FRAME_SIZE
            body = bytes(buf[start + 2 : end - _CRC.size])
            (crc,) = _CRC.unpack_from(buf, end - _CRC.size)
            if crc != crc16_ccitt_false(body):
                self.stats.crc_errors += 1
                pos = start + 1
                continue
            values = np.frombuffer(body, dtype="<u2", offset=3).reshape(N_ROWS, N_COLS).astype(np.uint16)
            self._seq.see(seq)
            self.stats.frames += 1
            out.append(RawFrame(seq, values))
            pos = end
        del buf[:pos]
        return out


class TextLineDecoder:
    """Incremental decoder of text lines (55 comma-separated integers)."""

    def __init__(self) -> None:
        self.stats = WireStats()
        self._buf = bytearray()
        self._next_seq = 0

    def feed(self, data: bytes) -> list[RawFrame]:
        self._buf += data
        out: list[RawFrame] = []
        while True:
            nl = self._buf.find(b"\n")
            if nl < 0:
                if len(self._buf) > MAX_TEXT_LINE:
                    self.stats.malformed += 1
                    self.stats.garbage_bytes += len(self._buf)
                    self._buf.clear()
                break
            line = bytes(self._buf[:nl]).strip()
            del self._buf[: nl + 1]
            if not line:
                continue
            frame = self._parse(line)
            if frame is not None:
                out.append(frame)
        return out

    def _parse(self, line: bytes) -> RawFrame | None:
        fields = line.split(b",")
        if len(fields) != N_TAXELS:
            if len(fields) > 1:
                self.stats.length_errors += 1
            else:
                self.stats.malformed += 1
            return None
        try:
            values = [int(f) for f in fields]
        except ValueError:
            self.stats.malformed += 1
            return None
        if min(values) < 0 or max(values) >= SEQ_MODULUS:
            self.stats.malformed += 1
            return None
        seq = self._next_seq
        self._next_seq = (seq + 1) % SEQ_MODULUS
        self.stats.frames += 1
        return RawFrame(seq, np.array(values, dtype=np.uint16).reshape(N_ROWS, N_COLS))


class AutoDecoder:
    """Detects the framing from the first valid frame, then sticks to it.

    Until a frame is found both decoders see the bytes; afterwards only the
    one that produced it. ``stats`` is that decoder's counters (binary's
    until one is chosen).
    """

    def __init__(self) -> None:
        self._binary = BinaryDecoder()
        self._text = TextLineDecoder()
        self._chosen: WireDecoder | None = None

    @property
    def stats(self) -> WireStats:
        return (self._chosen or self._binary).stats

    @property
    def format(self) -> Literal["binary", "text"] | None:
        """The detected framing, or None before the first valid frame."""
        if self._chosen is None:
            return None
        return "binary" if self._chosen is self._binary else "text"

    def feed(self, data: bytes) -> list[RawFrame]:
        if self._chosen is not None:
            return self._chosen.feed(data)
        frames = self._binary.feed(data)
        if frames:
            self._chosen = self._binary
            return frames
        frames = self._text.feed(data)
        if frames:
            self._chosen = self._text
            logger.info("tactile wire format detected: text lines")
        return frames


_DECODERS: dict[str, type[BinaryDecoder] | type[TextLineDecoder] | type[AutoDecoder]] = {
    "binary": BinaryDecoder,
    "text": TextLineDecoder,
    "auto": AutoDecoder,
}


def make_decoder(fmt: str = "auto") -> WireDecoder:
    """Return a fresh decoder for ``fmt`` in {"binary", "text", "auto"}."""
    try:
        return _DECODERS[fmt]()
    except KeyError:
        raise ValueError(f"wire format {fmt!r} is not one of {sorted(_DECODERS)}") from None


def decode_all(data: bytes | Iterable[bytes], fmt: str = "auto") -> tuple[list[RawFrame], WireStats]:
    """Decode a whole byte string (or chunks) at once; for tools and tests."""
    decoder = make_decoder(fmt)
    chunks = [data] if isinstance(data, bytes | bytearray) else data
    frames = [f for chunk in chunks for f in decoder.feed(bytes(chunk))]
    return frames, decoder.stats
