"""The screenshots in docs/img are what the screens draw now; tests never write into docs/img."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from study.ui.__main__ import main
from study.ui.doc_images import CONSOLE_SIZE, DOC_IMAGES, QUESTIONNAIRE_SIZE, save_doc_images

DOCS_IMG = Path(__file__).resolve().parents[3] / "docs" / "img"
REGENERATE = "python -m study.ui docs-images --out docs/img"


def _digests() -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(DOCS_IMG.glob("*.png"))}


def test_docs_images_match_what_the_screens_draw(display, protocol, tmp_path, png_pixels, assert_png_content) -> None:
    before = _digests()
    paths = save_doc_images(tmp_path / "img", protocol)
    assert [p.name for p in paths] == list(DOC_IMAGES) and all(p.parent == tmp_path / "img" for p in paths)
    assert set(DOC_IMAGES) <= set(before)  # every image the docs show is committed
    for path in paths:
        size = CONSOLE_SIZE if path.name == "console.png" else QUESTIONNAIRE_SIZE
        drawn = assert_png_content(path, size)
        committed = png_pixels(DOCS_IMG / path.name)
        assert committed.shape == drawn.shape, f"docs/img/{path.name} has another size; run {REGENERATE}"
        # Identical on this pygame build. The tolerance (0.05 % of the pixels off by more than 48 levels)
        # is for another build's anti-aliasing; one word more in a title already changes 0.18 %.
        differ = float(np.any(np.abs(drawn.astype(int) - committed.astype(int)) > 48, axis=2).mean())
        assert differ < 0.0005, f"docs/img/{path.name} is out of date ({differ:.2%} of pixels differ); run {REGENERATE}"
    assert _digests() == before  # nothing was written into the tracked images


def test_docs_images_command_needs_an_out_folder_and_writes_there(display, tmp_path, capsys) -> None:
    assert main(["docs-images", "--out", str(tmp_path / "img")]) == 0
    assert sorted(p.name for p in (tmp_path / "img").iterdir()) == sorted(DOC_IMAGES)
    assert f"wrote {tmp_path / 'img' / 'console.png'}" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="^2$"):  # a usage error
        main(["docs-images"])
    assert "docs-images needs --out DIR" in capsys.readouterr().err
