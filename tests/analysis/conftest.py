"""Fixtures of the analysis tests: a small synthetic study folder (see synthetic_study.py)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from synthetic_study import write_study


@pytest.fixture(scope="session")
def study_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The fixture study, written once per test session (treat as read-only)."""
    return write_study(tmp_path_factory.mktemp("study") / "fixture-study")


@pytest.fixture
def fresh_study(study_dir: Path, tmp_path: Path) -> Path:
    """A copy of the fixture study of the test's own, free to damage."""
    return Path(shutil.copytree(study_dir, tmp_path / "study"))
