"""The session runner's own helpers (the whole session runs in test_participants and the e2e tests)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from interfaces.errors import ModelFileError
from study.errors import CalibrationError
from study.runner import _load_calibration


def _saved(tmp_path: Path) -> dict[str, Path]:
    """Calibration files as a session saves them, the model a stand-in that is not a classifier."""
    paths = {name: tmp_path / f"sub-P01_{name}" for name in ("windows.npz", "report.json", "model.skops")}
    np.savez(paths["windows.npz"], X=np.zeros((2, 45, 11, 5), np.float32), y=np.array([0, 4]), t_start=np.zeros(2))
    paths["report.json"].write_text(json.dumps({"accuracy": 0.9}))
    paths["model.skops"].write_bytes(b"not a model")
    return {"windows": paths["windows.npz"], "report": paths["report.json"], "model": paths["model.skops"]}


@pytest.mark.parametrize(("broken", "content", "expected"), [
    ("windows", b"not a numpy archive", r"the \.npz of 'X', 'y' and 't_start'"),
    ("windows", None, r"the \.npz of 'X', 'y' and 't_start'"),  # an archive without the arrays
    ("report", b'{"accuracy": 0.9', "the JSON report"),  # cut short
])
def test_an_unreadable_calibration_file_is_one_line_naming_it(
    tmp_path: Path, broken: str, content: bytes | None, expected: str
) -> None:
    paths = _saved(tmp_path)
    if content is None:
        np.savez(paths[broken], other=np.zeros(1))
    else:
        paths[broken].write_bytes(content)
    with pytest.raises(CalibrationError, match=rf"calibration file '.*sub-P01_{broken}\.\w+' cannot be read .*"
                                               rf"expected {expected} that the calibration writes") as caught:
        _load_calibration(paths)
    assert "\n" not in str(caught.value)


def test_the_model_file_is_checked_after_the_windows_and_report(tmp_path: Path) -> None:
    with pytest.raises(ModelFileError, match=r"sub-P01_model\.skops' is not a Tac-Nav classifier file"):
        _load_calibration(_saved(tmp_path))
