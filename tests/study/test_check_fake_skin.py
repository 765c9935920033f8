"""``tacnav check --sensor`` against ``tacnav fake-skin``: the preflight reports the board's figures and faults."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]


def check(url: str, tmp_path: Path) -> tuple[int, dict[str, Any]]:
    proc = subprocess.run(
        [sys.executable, "-m", "study.cli", "check", "--protocol", str(ROOT / "protocols" / "pilot.toml"),
         "--robot", "sim", "--sensor", url, "--out", str(tmp_path), "--json"],
        capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL,
    )
    report = json.loads(proc.stdout)
    return proc.returncode, next(c for c in report["checks"] if c["name"] == "sensor")


def test_check_reports_a_clean_board_and_a_faulty_one(tmp_path: Path, fake_skin: Any) -> None:
    steady = tmp_path / "steady.txt"
    steady.write_text("0 neutral\n")
    clean = fake_skin("--script", str(steady), "--link", str(tmp_path / "clean"))
    code, good = check(clean.url, tmp_path)
    assert code == 0 and good["status"] == "pass", good  # pass: at least 90 % of the protocol's 45 Hz
    figures = good["figures"]
    assert (figures["crc_errors"], figures["seq_gaps"], figures["frames_lost"], figures["dead_taxels"]) == (0, 0, 0, [])
    clean.interrupt()

    faulty = fake_skin("--script", str(steady), "--listen", "127.0.0.1:0", "--crc-errors", "0.05",
                       "--drop-rate", "0.05", "--dead-taxels", "3,2", "7,4:short")
    code, bad = check(faulty.url, tmp_path)
    _, printed = faulty.interrupt()
    assert code == 4 and bad["status"] == "fail", bad
    figures = bad["figures"]
    assert figures["dead_taxels"] == [[3, 2], [7, 4]]  # open and short, found after the tare
    sent = re.search(r"(\d+) dropped, (\d+) with a bad CRC", printed)
    assert sent is not None, printed
    dropped, corrupted = int(sent.group(1)), int(sent.group(2))
    # The host saw what the board injected while it was attached (it discards what arrived before its tare).
    assert 0 < figures["crc_errors"] <= corrupted and 0 < figures["frames_lost"] <= dropped + corrupted
    assert "more than 1 %" in bad["summary"] and figures["frame_hz"] > 0
