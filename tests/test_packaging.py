"""The package as a lab installs it: a non-editable wheel, no torch, its protocols inside.

The wheel is built from a copy of the source tree (nothing is written into the
checkout) and installed into a folder of its own; the demo then runs from
another folder with ``torch`` unimportable, so it finds its default protocol
as package data and needs no torch.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from importlib.metadata import requires
from pathlib import Path

from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parents[1]
_SOURCES = ("pyproject.toml", "README.md", "study", "interfaces", "analysis", "protocols")


def _build_wheel(tmp_path: Path) -> Path:
    src = tmp_path / "src"
    src.mkdir()
    for name in _SOURCES:
        item = ROOT / name
        if item.is_dir():
            shutil.copytree(item, src / name, symlinks=True, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(item, src / name)
    out = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", str(out), str(src)],
        check=True, capture_output=True, text=True, timeout=600,
    )
    (wheel,) = out.glob("tacnav-*.whl")
    return wheel


def test_base_install_pulls_no_torch() -> None:
    base = [Requirement(r) for r in requires("tacnav") or []]
    plain = [r.name.lower() for r in base if r.marker is None or "extra" not in str(r.marker)]
    assert "numpy" in plain and "torch" not in plain
    cnn = [r.name.lower() for r in base if r.marker is not None and r.marker.evaluate({"extra": "cnn"})]
    assert "torch" in cnn


def test_wheel_runs_the_demo_from_any_folder_without_torch(tmp_path: Path) -> None:
    wheel = _build_wheel(tmp_path)
    names = zipfile.ZipFile(wheel).namelist()
    assert "study/protocols/pilot.toml" in names
    site = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target", str(site), str(wheel)],
        check=True, capture_output=True, text=True, timeout=600,
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    script = (
        "import sys\n"
        "class NoTorch:\n"  # `import torch` raises ImportError, as where it is not installed
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.partition('.')[0] == 'torch': raise ImportError('torch is not installed')\n"
        "sys.meta_path.insert(0, NoTorch())\n"
        "import study; print(study.__file__, flush=True)\n"
        "from study.cli import main\n"
        "sys.exit(main(['demo', '--participants', '1', '--jobs', '1', '--no-report', '--out', 'study']))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(site)}
    done = subprocess.run([sys.executable, "-c", script], cwd=elsewhere, env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.splitlines()[0].startswith(str(site))  # the installed copy, not the checkout
    desc = json.loads((elsewhere / "study" / "dataset_description.json").read_text())
    assert desc["protocol_file"] == "pilot.toml" and desc["simulated"] is True
    assert (elsewhere / "study" / "protocol.toml").read_bytes() == (ROOT / "protocols" / "pilot.toml").read_bytes()
    assert json.loads((elsewhere / "study" / "sub-S01" / "session.json").read_text())["state"] == "done"
