"""``python -m study.ui console`` plays a made-up trial on the (headless) display."""

from __future__ import annotations

from study.ui.__main__ import main


def test_console_preview_runs_and_saves_a_frame(display, tmp_path, capsys, assert_png_content) -> None:
    assert main(["console", "--frames", "10", "--screenshot", str(tmp_path / "preview.png")]) == 0
    assert "console: 10 frames, median" in capsys.readouterr().out
    assert_png_content(tmp_path / "preview.png", (1280, 800))
