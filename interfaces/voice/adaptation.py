"""Speaker adaptation of the acoustic model from the enrolment takes: a global MLLR mean transform, in numpy.

pocketsphinx decodes with a transform of every Gaussian mean, ``mu' = A mu +
b`` per feature stream, read from an ``-mllr`` file. Such a transform, fitted
to one speaker's enrolment takes, moves the model towards their voice; it is
the largest lift measured on the voices the fixed model hears worst
(``BENCHMARKS.md``). sphinxtrain estimates it with ``bw`` and ``mllr_solve``;
this module does the same from the pocketsphinx wheel alone:

1. each take is force-aligned to its prompted phrase (pocketsphinx's state
   alignment: a senone and its base phone per 10 ms frame), and its cepstra
   are read back (pocketsphinx's ``mfclogdir``);
2. the features the model scores (``1s_c_d_dd``: 13 cepstra after batch
   mean normalisation, their deltas over +-2 frames and delta-deltas; three
   streams of 13) are computed from the cepstra;
3. each frame's posterior over the 128 Gaussians of its phone's codebook
   (the senone's mixture weights times the Gaussian densities, per stream)
   gives each Gaussian its occupancy and observation sums;
4. each row of each stream's ``[A b]`` is the weighted least-squares
   solution of mean-only MLLR with diagonal covariances (one regression class).

Steps 1-4 are repeated :data:`ITERATIONS` times, each alignment made with the
previous transform. A take that cannot be aligned is left out; with no take
aligned there is no transform.
"""

from __future__ import annotations

import os
import struct
import tempfile
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["ITERATIONS", "AcousticModel", "MllrTransform", "estimate_mllr", "stream_features"]

#: Alignment-estimation rounds (chosen on the development set).
ITERATIONS = 2
_STREAM = 13  # cepstra per stream; the model has three streams (cepstra, deltas, delta-deltas)
_VARIANCE_FLOOR = 1e-3


@dataclass(frozen=True, slots=True)
class MllrTransform:
    """One speaker's mean transform: per stream ``mu' = A mu + b``.

    Attributes
    ----------
    matrices : tuple of tuple of tuple of float
        Per stream, ``A`` (13 x 13).
    offsets : tuple of tuple of float
        Per stream, ``b`` (13).
    """

    matrices: tuple[tuple[tuple[float, ...], ...], ...]
    offsets: tuple[tuple[float, ...], ...]

    @classmethod
    def from_arrays(cls, a: np.ndarray, b: np.ndarray) -> MllrTransform:
        """From arrays of shape (streams, 13, 13) and (streams, 13); rounded to 6 decimals, as the file holds them."""
        a, b = np.round(np.asarray(a, dtype=np.float64), 6), np.round(np.asarray(b, dtype=np.float64), 6)
        if a.ndim != 3 or a.shape[1:] != (a.shape[2], a.shape[2]) or b.shape != a.shape[:2]:
            raise ValueError(f"MLLR transform of shapes {a.shape} and {b.shape}: expected (s, n, n) and (s, n)")
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            raise ValueError("MLLR transform: expected finite numbers")
        return cls(tuple(tuple(tuple(float(x) for x in row) for row in m) for m in a),
                   tuple(tuple(float(x) for x in v) for v in b))

    def to_text(self) -> str:
        """pocketsphinx's ``-mllr`` file: classes, streams, then per stream its length, A's rows, b, variance scale."""
        lines = ["1", str(len(self.matrices))]
        for a, b in zip(self.matrices, self.offsets, strict=True):
            lines.append(str(len(b)))
            lines += [" ".join(f"{x:.6f}" for x in row) for row in a]
            lines.append(" ".join(f"{x:.6f}" for x in b))
            lines.append(" ".join("1.0" for _ in b))
        return "\n".join(lines) + "\n"


def _s3(path: Path) -> tuple[str, bytes]:
    """A sphinx binary parameter file's byte order and its data after the header."""
    raw = path.read_bytes()
    end = raw.index(b"endhdr\n") + len(b"endhdr\n")
    order = "<" if struct.unpack("<i", raw[end:end + 4])[0] == 0x11223344 else ">"
    return order, raw[end + 4:]


def _gaussians(path: Path) -> np.ndarray:
    """Means or variances: (codebooks, streams, densities, 13)."""
    order, data = _s3(path)
    n_cb, n_stream, n_density = struct.unpack(order + "3i", data[:12])
    veclen = struct.unpack(order + f"{n_stream}i", data[12:12 + 4 * n_stream])
    if set(veclen) != {_STREAM}:
        raise ValueError(f"{str(path)!r}: streams of {veclen}: expected streams of {_STREAM}")
    start = 16 + 4 * n_stream
    count = struct.unpack(order + "i", data[start - 4:start])[0]
    values = np.frombuffer(data[start:start + 4 * count], dtype=order + "f4").astype(np.float64)
    return values.reshape(n_cb, n_stream, n_density, _STREAM)


def _sendump(path: Path, n_stream: int, n_density: int) -> np.ndarray:
    """The senones' mixture weights from pocketsphinx's quantised ``sendump``: (senones, streams, densities)."""
    raw = path.read_bytes()
    order = "<" if struct.unpack("<I", raw[:4])[0] < 65536 else ">"
    offset, header = 0, {}
    while True:  # length-prefixed strings (title, then key value lines), ended by an empty one
        n = struct.unpack(order + "I", raw[offset:offset + 4])[0]
        text, offset = raw[offset + 4:offset + 4 + n], offset + 4 + n
        if n == 0:
            break
        parts = text.rstrip(b"\0").decode().split()
        if len(parts) == 2:
            header[parts[0]] = parts[1]
    if int(header.get("cluster_count", 0)) != 0:
        raise ValueError(f"{str(path)!r}: a clustered sendump is not supported")
    n_rows, n_senones = struct.unpack(order + "2I", raw[offset:offset + 8])
    if n_rows != n_density:
        raise ValueError(f"{str(path)!r}: {n_rows} densities: expected {n_density}")
    shift = int(header.get("mixw_shift", 10))
    q = np.frombuffer(raw[offset + 8:offset + 8 + n_stream * n_density * n_senones], dtype=np.uint8)
    log_w = -(q.astype(np.int64) << shift).astype(np.float64) * np.log(1.0001)
    weights: np.ndarray = np.exp(log_w.reshape(n_stream, n_density, n_senones).transpose(2, 0, 1))
    weights /= weights.sum(axis=-1, keepdims=True)  # the quantisation truncates: about 0.95 in all
    return weights


def _ciphones(path: Path) -> list[str]:
    """The base phones of a binary ``mdef``, in the order of the codebooks."""
    raw = path.read_bytes()
    if raw[:4] != b"BMDF":
        raise ValueError(f"{str(path)!r} is not a binary model definition (BMDF)")
    order = "<" if struct.unpack("<i", raw[4:8])[0] < 65536 else ">"
    desc = struct.unpack(order + "i", raw[8:12])[0]
    offset = 12 + desc
    n_ci = struct.unpack(order + "i", raw[offset:offset + 4])[0]
    names = raw[offset + 40:].split(b"\0", n_ci)[:n_ci]
    return [n.decode() for n in names]


@dataclass(frozen=True)
class AcousticModel:
    """What the estimation needs of a pocketsphinx PTM model: Gaussians, mixture weights, phones.

    Attributes
    ----------
    means, variances : ndarray of shape (codebooks, 3, 128, 13)
        Per base phone's codebook, stream and density.
    weights : ndarray of shape (senones, 3, 128)
        Each senone's mixture weights over its codebook.
    codebook : dict of str to int
        Base phone -> codebook index.
    """

    means: np.ndarray
    variances: np.ndarray
    weights: np.ndarray
    codebook: dict[str, int]

    @classmethod
    def load(cls, hmm: str | os.PathLike[str]) -> AcousticModel:
        """Read the model folder (``means``, ``variances``, ``sendump``, ``mdef``); cached per folder."""
        return _load(str(Path(hmm).resolve()))


@lru_cache(maxsize=2)
def _load(hmm: str) -> AcousticModel:
    root = Path(hmm)
    means, variances = _gaussians(root / "means"), _gaussians(root / "variances")
    phones = _ciphones(root / "mdef")
    if means.shape != variances.shape or means.shape[0] != len(phones):
        raise ValueError(f"{hmm!r}: means {means.shape}, variances {variances.shape}, {len(phones)} phones: "
                         "expected one codebook per base phone (a PTM model)")
    weights = _sendump(root / "sendump", means.shape[1], means.shape[2])
    return AcousticModel(means, variances, weights, {p: i for i, p in enumerate(phones)})


def stream_features(cepstra: np.ndarray) -> np.ndarray:
    """The three streams pocketsphinx scores (``1s_c_d_dd``, batch CMN) from cepstra of shape (frames, 13).

    Returns shape (3, frames, 13): the mean-normalised cepstra, their deltas
    ``c[t+2] - c[t-2]`` and delta-deltas ``d[t+1] - d[t-1]`` (edges repeated).
    """
    c = cepstra - cepstra.mean(axis=0)
    p = np.pad(c, ((3, 3), (0, 0)), mode="edge")
    n = len(c)
    delta = p[5:5 + n] - p[1:1 + n]
    delta2 = (p[6:6 + n] - p[2:2 + n]) - (p[4:4 + n] - p[0:n])
    return np.stack([c, delta, delta2])


def _read_mfc(path: Path) -> np.ndarray:
    raw = path.read_bytes()
    order = "<" if struct.unpack("<i", raw[:4])[0] * 4 + 4 == len(raw) else ">"
    n = struct.unpack(order + "i", raw[:4])[0]
    return np.frombuffer(raw[4:4 + 4 * n], dtype=order + "f4").astype(np.float64).reshape(-1, _STREAM)


#: ``make_aligner(mfclogdir, mllr_file_or_None)`` -> a pocketsphinx Decoder for alignment.
AlignerFactory = Callable[[str, str | None], Any]


def _align(make_aligner: AlignerFactory, pcm: bytes, text: str, mllr: MllrTransform | None,
           ) -> tuple[list[tuple[int, str]], np.ndarray] | None:
    """(senone, base phone) per frame and the cepstra of one take aligned to ``text`` (None: no alignment)."""
    with tempfile.TemporaryDirectory(prefix="tacnav-mllr-") as tmp:
        mllr_file = None
        if mllr is not None:
            mllr_file = os.path.join(tmp, "mllr")
            Path(mllr_file).write_text(mllr.to_text())
        logdir = os.path.join(tmp, "cep")
        os.mkdir(logdir)
        decoder = make_aligner(logdir, mllr_file)
        try:
            decoder.set_align_text(text)
            for second in (False, True):  # word alignment, then the states
                if second:
                    decoder.set_alignment()
                decoder.start_utt()
                decoder.process_raw(pcm, False, True)
                decoder.end_utt()
            states = [(int(state.name), phone.name) for word in decoder.get_alignment() or () for phone in word
                      for state in phone for _ in range(state.duration)]
        except RuntimeError:  # the take does not align to its phrase
            return None
        files = sorted(Path(logdir).glob("*.mfc"))
        return (states, _read_mfc(files[-1])) if files and states else None


def _accumulate(model: AcousticModel, aligned: Iterable[tuple[list[tuple[int, str]], np.ndarray]],
                ) -> tuple[np.ndarray, np.ndarray]:
    """Occupancy (codebooks, 3, 128) and observation sums (codebooks, 3, 128, 13) of every Gaussian."""
    occupancy = np.zeros(model.means.shape[:3])
    observed = np.zeros(model.means.shape)
    variances = np.maximum(model.variances, _VARIANCE_FLOOR)
    dead: np.ndarray = np.asarray((model.variances <= 0).any(axis=-1))  # unused densities
    log_norm = np.sum(np.log(2 * np.pi * variances), axis=-1)
    for states, cepstra in aligned:
        feats = stream_features(cepstra)
        for t, (senone, phone) in enumerate(states[: feats.shape[1]]):
            cb = model.codebook[phone]
            o = feats[:, t, None, :]  # (3, 1, 13)
            ll = -0.5 * (log_norm[cb] + np.sum((o - model.means[cb]) ** 2 / variances[cb], axis=-1))
            ll = np.where(dead[cb], -np.inf, ll + np.log(np.maximum(model.weights[senone], 1e-30)))
            post = np.exp(ll - ll.max(axis=-1, keepdims=True))
            post /= post.sum(axis=-1, keepdims=True)
            occupancy[cb] += post
            observed[cb] += post[..., None] * o
    return occupancy, observed


def _solve(model: AcousticModel, occupancy: np.ndarray, observed: np.ndarray) -> MllrTransform:
    """Each stream's ``[A b]``, row by row (mean-only MLLR, diagonal covariances, one class)."""
    variances = np.maximum(model.variances, _VARIANCE_FLOOR)
    n_stream = model.means.shape[1]
    a, b = np.zeros((n_stream, _STREAM, _STREAM)), np.zeros((n_stream, _STREAM))
    for f in range(n_stream):
        mu = model.means[:, f]  # (codebooks, densities, 13)
        xi = np.concatenate([mu, np.ones(mu.shape[:2] + (1,))], axis=-1)
        for i in range(_STREAM):
            g = np.einsum("cm,cmj,cmk->jk", occupancy[:, f] / variances[:, f, :, i], xi, xi)
            k = np.einsum("cm,cmj->j", observed[:, f, :, i] / variances[:, f, :, i], xi)
            w = np.linalg.lstsq(g, k, rcond=None)[0]
            a[f, i], b[f, i] = w[:_STREAM], w[_STREAM]
    return MllrTransform.from_arrays(a, b)


def estimate_mllr(model: AcousticModel, make_aligner: AlignerFactory, takes: Sequence[tuple[bytes, str]],
                  iterations: int = ITERATIONS) -> MllrTransform | None:
    """A speaker's MLLR transform from their takes (conditioned 16 kHz PCM, prompted phrase).

    Returns None when no take could be aligned to its phrase.
    """
    transform = None
    for _ in range(iterations):
        aligned = [a for pcm, text in takes if (a := _align(make_aligner, pcm, text, transform)) is not None]
        if not aligned:
            return None
        transform = _solve(model, *_accumulate(model, aligned))
    return transform
