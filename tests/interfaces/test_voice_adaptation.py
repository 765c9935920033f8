"""Speaker adaptation (MLLR in numpy): the model files, the features, the transform, and its effect (real decoder)."""

from __future__ import annotations

import csv
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from interfaces.types import Intent
from interfaces.voice.adaptation import AcousticModel, MllrTransform, estimate_mllr, stream_features

FIXTURES = Path(__file__).resolve().parents[2] / "tests" / "fixtures" / "voice"


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _hmm() -> Path:
    from pocketsphinx import get_model_path

    return Path(get_model_path()) / "en-us" / "en-us"


def test_the_transform_file_is_what_pocketsphinx_reads() -> None:
    a = np.stack([np.eye(13) * (1 + s) for s in range(3)])
    b = np.arange(39, dtype=float).reshape(3, 13) / 7
    text = MllrTransform.from_arrays(a, b).to_text().splitlines()
    assert text[:3] == ["1", "3", "13"] and len(text) == 2 + 3 * (1 + 13 + 1 + 1)
    assert text[3].split()[:2] == ["1.000000", "0.000000"] and text[16].split()[1] == f"{1 / 7:.6f}"
    assert text[17] == " ".join(["1.0"] * 13)  # variances unchanged
    with pytest.raises(ValueError, match=r"expected \(s, n, n\) and \(s, n\)"):
        MllrTransform.from_arrays(a[:, :12], b)
    with pytest.raises(ValueError, match="expected finite numbers"):
        MllrTransform.from_arrays(a * np.nan, b)


def test_the_streams_are_normalised_cepstra_and_their_deltas() -> None:
    t = np.arange(20, dtype=float)
    cepstra = np.stack([t * (k + 1) + 5 for k in range(13)], axis=1)  # a ramp in every coefficient
    c, d, dd = stream_features(cepstra)
    assert np.allclose(c.mean(axis=0), 0)  # batch mean normalisation
    assert np.allclose(d[2:-2, 0], 4.0) and np.allclose(d[2:-2, 12], 52.0)  # c[t+2] - c[t-2]
    assert np.allclose(dd[3:-3], 0.0)  # a ramp has no curvature
    assert d[0, 0] == 2.0  # edges repeat the first frame: c[2] - c[0]


def test_the_model_files_read_as_a_ptm_model() -> None:
    model = AcousticModel.load(_hmm())
    assert model.means.shape == model.variances.shape == (42, 3, 128, 13)
    assert model.weights.shape == (5126, 3, 128)
    assert np.allclose(model.weights.sum(axis=-1), 1.0)  # each senone's weights, dequantised
    assert np.median(model.weights.max(axis=-1)) > 8 / 128  # peaked, as trained weights are, not flat
    assert model.codebook["AA"] == 2 and model.codebook["SIL"] == 32 and len(model.codebook) == 42


def test_no_take_aligned_is_no_transform() -> None:
    class Unalignable:
        def set_align_text(self, text: str) -> None:
            raise RuntimeError(f"cannot align {text!r}")

    def make(logdir: str, mllr: str | None) -> Any:
        return Unalignable()

    assert estimate_mllr(AcousticModel.load(_hmm()), make, [(b"\0\0" * 16000, "stop")]) is None


# -- with the real decoder ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def recognizer() -> Any:
    from interfaces.voice import SphinxCommandRecognizer

    return SphinxCommandRecognizer()


def _takes(folder: Path, voice: str) -> list[tuple[Intent, bytes]]:
    from interfaces.voice import read_wav_pcm16

    return [(Intent(r["prompted"]), read_wav_pcm16(folder / "enrolment" / r["file"]))
            for r in _rows(folder / "enrolment" / "manifest.csv") if r["voice"] == voice]


def test_the_adapted_model_hears_a_voice_the_unadapted_one_misses(recognizer: Any, voice_heldout: Path) -> None:
    """en-us+Alicia, the held-out voice the unadapted model hears worst (7 of its 16 commands, BENCHMARKS.md)."""
    from interfaces.voice import read_wav_pcm16

    transform = recognizer.speaker_transform(_takes(voice_heldout, "en-us+Alicia"))
    assert transform is not None
    commands = [(r["expected"].replace("_", " "), read_wav_pcm16(voice_heldout / r["file"]))
                for r in _rows(voice_heldout / "manifest.csv") if r["voice"] == "en-us+Alicia" and r["expected"]]
    unadapted = sum(recognizer.measure_pcm(pcm).text == said for said, pcm in commands)
    adapted = sum(recognizer.measure_pcm(pcm, transform).text == said for said, pcm in commands)
    assert len(commands) == 16 and unadapted <= 8 and adapted >= 12, (unadapted, adapted)


def test_a_transform_that_hears_nothing_does_not_lose_what_the_unadapted_model_accepts(recognizer: Any) -> None:
    """The adapted model decides first; what it rejects is decided again on the unadapted model."""
    from interfaces.voice import SphinxCommandRecognizer, enrol_pcm, read_wav_pcm16

    enrolment = enrol_pcm(recognizer, _takes(FIXTURES, "en-029+m4"), adapt=False)
    deaf = MllrTransform.from_arrays(np.zeros((3, 13, 13)), np.full((3, 13), 50.0))  # every mean moved far off
    plain = SphinxCommandRecognizer(enrolment=enrolment)
    broken = SphinxCommandRecognizer(enrolment=replace(enrolment, mllr=deaf))
    files = [FIXTURES / r["file"] for r in _rows(FIXTURES / "manifest.csv") if r["voice"] == "en-029+m4"]
    assert [broken.measure_pcm(read_wav_pcm16(f), deaf).command for f in files[:4]] == [None] * 4
    assert [broken.recognize_file(f).command for f in files] == [plain.recognize_file(f).command for f in files]
    assert sum(c is not None for c in (plain.recognize_file(f).command for f in files)) >= 6


def test_an_enrolment_keeps_its_transform_through_json(recognizer: Any) -> None:
    import json

    from interfaces.voice import VoiceEnrolment, enrol_pcm

    enrolment = enrol_pcm(recognizer, _takes(FIXTURES, "en-us"))
    assert enrolment.mllr is not None and all(math.isfinite(x) for row in enrolment.mllr.matrices[0] for x in row)
    again = VoiceEnrolment.from_dict(json.loads(json.dumps(enrolment.to_dict())))
    assert again == enrolment and again.mllr == enrolment.mllr
    data = enrolment.to_dict()
    data["mllr"] = {"matrices": [[[1.0]]], "offsets": [[0.0]] * 2}
    with pytest.raises(ValueError, match=r"voice enrolment: MLLR transform of shapes"):
        VoiceEnrolment.from_dict(data)
