"""Saving and loading classifiers: round trip, and refusal of tampered or foreign files."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
import skops.io as sio
from sklearn.preprocessing import FunctionTransformer

from interfaces.errors import ModelFileError
from interfaces.tactile import persistence
from interfaces.tactile.factory import make_intent_classifier
from interfaces.tactile.persistence import load_classifier, save_classifier
from interfaces.tactile.skin import paper_dataset


@pytest.fixture(scope="module")
def data() -> tuple[np.ndarray, np.ndarray]:
    return paper_dataset(0)


@pytest.fixture(scope="module")
def ck_svm(data: tuple[np.ndarray, np.ndarray]):  # type: ignore[no-untyped-def]
    X, y = data
    return make_intent_classifier("ck-svm", random_state=0).fit(X[::2], y[::2])


def _with_header(payload: bytes) -> bytes:
    """What an attacker who knows the format can write: a valid header over any payload."""
    buffer = io.BytesIO(payload)
    with zipfile.ZipFile(buffer, "a") as archive:
        archive.comment = json.dumps(
            {"format": "tacnav-classifier", "version": 1, "sha256": persistence._digest(archive)}
        ).encode()
    return buffer.getvalue()


@pytest.mark.parametrize("method", ["ck-svm", "rbf-svm"])
def test_round_trip(method: str, data: tuple[np.ndarray, np.ndarray], tmp_path: Path) -> None:
    X, y = data
    model = make_intent_classifier(method, random_state=0).fit(X[::2], y[::2])
    path = save_classifier(model, tmp_path / "sub-P01_calib-model.skops")
    loaded = load_classifier(path)
    np.testing.assert_array_equal(loaded.predict(X[1::2]), model.predict(X[1::2]))
    np.testing.assert_allclose(loaded.decision_function(X[1::2]), model.decision_function(X[1::2]))


@pytest.mark.parametrize("method", ["mlp", "mdcm"])
def test_round_trip_of_the_baselines(method: str, data: tuple[np.ndarray, np.ndarray], tmp_path: Path) -> None:
    from threadpoolctl import threadpool_limits

    X, y = data
    with threadpool_limits(1):  # small matrices: threads only contend
        model = make_intent_classifier(method, random_state=0).fit(X[::4], y[::4])
        loaded = load_classifier(save_classifier(model, tmp_path / f"{method}.skops"))
        np.testing.assert_array_equal(loaded.predict(X[1::4]), model.predict(X[1::4]))


def test_never_overwrites(ck_svm, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    path = save_classifier(ck_svm, tmp_path / "m.skops")
    with pytest.raises(FileExistsError, match=r"m\.skops' exists; not overwriting it"):
        save_classifier(ck_svm, path)
    assert [p.name for p in tmp_path.iterdir()] == ["m.skops"]  # no temporary left behind


def test_flipped_byte_is_refused(ck_svm, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    path = save_classifier(ck_svm, tmp_path / "m.skops")
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 3] ^= 0xFF
    path.write_bytes(bytes(raw))
    with pytest.raises(ModelFileError, match=r"m\.skops' (is damaged|was changed after it was saved|is not a Tac-Nav)"):
        load_classifier(path)


def test_edited_member_is_refused(ck_svm, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    path = save_classifier(ck_svm, tmp_path / "m.skops")
    with zipfile.ZipFile(path) as src:
        comment = src.comment
        members = {name: src.read(name) for name in src.namelist()}
    members["schema.json"] = members["schema.json"].replace(b'"C"', b'"D"', 1)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as dst:
        for name, content in members.items():
            dst.writestr(name, content)
        dst.comment = comment
    path.write_bytes(buffer.getvalue())
    with pytest.raises(ModelFileError, match=r"was changed after it was saved \(checksum mismatch\)"):
        load_classifier(path)


def test_foreign_files_are_refused(tmp_path: Path) -> None:
    not_zip = tmp_path / "pickle.skops"
    not_zip.write_bytes(b"\x80\x04\x95 a pickle, say")
    with pytest.raises(ModelFileError, match=r"pickle\.skops' is not a Tac-Nav classifier file \(not a zip archive\)"):
        load_classifier(not_zip)
    plain = tmp_path / "other.skops"
    plain.write_bytes(sio.dumps({"a": 1}))  # a valid skops file, but not ours
    with pytest.raises(ModelFileError, match=r"no 'tacnav-classifier' header"):
        load_classifier(plain)


def test_foreign_type_is_refused_even_with_a_valid_header(tmp_path: Path) -> None:
    hostile = tmp_path / "hostile.skops"
    hostile.write_bytes(_with_header(sio.dumps(FunctionTransformer(func=eval))))
    with pytest.raises(
        ModelFileError, match=r"hostile\.skops' holds types outside the allow-list: \['builtins\.eval'\]"
    ):
        load_classifier(hostile)


def test_saving_a_foreign_type_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ModelFileError, match=r"model of type 'FunctionTransformer' holds types outside the allow-list"):
        save_classifier(FunctionTransformer(func=eval), tmp_path / "x.skops")
    assert not (tmp_path / "x.skops").exists()
