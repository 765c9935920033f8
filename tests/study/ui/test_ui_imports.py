"""Importing the screens needs no display: pygame and matplotlib load only when a window opens."""

from __future__ import annotations

import subprocess
import sys


def test_importing_the_ui_loads_neither_pygame_nor_matplotlib() -> None:
    code = (
        "import sys\n"
        "import study.ui, study.ui.draw, study.ui.ratings, study.ui.room_map\n"
        "import study.ui.questionnaire, study.ui.console, study.ui.calibration_screen\n"
        "print(sorted(m for m in ('pygame', 'matplotlib') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == "[]", out.stderr
