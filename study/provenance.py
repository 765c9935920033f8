"""Where a session's data came from: software, machine, devices, protocol (``session.json``).

Each run of a session (the first, and each ``--resume``) appends one record to
``session.json``'s ``provenance`` list:

- ``tacnav_version``, ``git_commit`` (the checkout's ``HEAD``, ``+dirty`` when
  it has uncommitted changes, or ``"unknown"``, also for code installed
  inside another repository), ``python``, ``os``,
  ``dependencies`` (versions of the key packages, ``"not installed"``);
- ``link`` (``sim``, ``dds``, ``ros2``), ``dds_domain`` and ``dds_profile``
  (the Cyclone profile in force) for ``dds``;
- ``sensor`` (the URL or ``"sim"``) with ``sensor_preflight`` (the preflight's
  figures: frame rate, CRC and gap counts, dead taxels), ``joystick`` (the
  name the preflight saw), ``microphone`` (name and level);
- ``preflight``: every check's name, status and summary;
- ``protocol_sha256``, ``simulated_components``, ``dry_run``, ``started_wall``.
"""

from __future__ import annotations

import os
import platform
import subprocess
from collections.abc import Sequence
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from study.storage import wall_now

__all__ = ["KEY_DEPENDENCIES", "collect_provenance", "git_commit", "software"]

#: Distributions whose versions are recorded (the ones that shape the data).
KEY_DEPENDENCIES = (
    "numpy", "scipy", "scikit-learn", "pandas", "pyriemann", "skops", "torch", "rosbags", "mcap", "cyclonedds",
    "pyserial", "pygame", "SpeechRecognition", "pocketsphinx", "pingouin",
)

_ROOT = Path(__file__).resolve().parents[1]


def git_commit(root: Path = _ROOT) -> str:
    """The checkout's ``HEAD`` commit (``+dirty`` with uncommitted changes), or ``"unknown"``.

    Only a checkout whose top level is ``root`` counts: code installed inside
    some other repository (a site-packages under a project's ``.venv``) is
    ``"unknown"``, not that repository's commit.
    """
    try:
        top, head = subprocess.run(["git", "-C", str(root), "rev-parse", "--show-toplevel", "HEAD"],
                                   capture_output=True, text=True, timeout=5, check=True).stdout.split("\n")[:2]
        if Path(top).resolve() != Path(root).resolve():
            return "unknown"
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError, ValueError):  # ValueError: not the two lines asked for
        return "unknown"
    return f"{head}+dirty" if dirty else (head or "unknown")


def _version(name: str) -> str:
    try:
        return version(name)
    except PackageNotFoundError:
        return "not installed"


def software() -> dict[str, Any]:
    """The software and machine part of a provenance record."""
    return {
        "tacnav_version": _version("tacnav"),
        "git_commit": git_commit(),
        "python": platform.python_version(),
        "os": platform.platform(),
        "dependencies": {name: _version(name) for name in KEY_DEPENDENCIES},
    }


def collect_provenance(
    *,
    protocol: Any,
    link: str | None,
    sensor: str | None,
    simulated_components: Sequence[str],
    dry_run: bool,
    domain: int | None = None,
    preflight: Any = None,
) -> dict[str, Any]:
    """One provenance record for a run of a session.

    Parameters
    ----------
    protocol : study.protocol.Protocol
    link : str or None
        The robot link's name.
    sensor : str or None
        The tactile sensor URL, or "sim".
    simulated_components : sequence of str
        What is simulated ("robot", "sensor", "participant").
    dry_run : bool
    domain : int, optional
        The DDS domain asked for (default ``ROS_DOMAIN_ID``, else 0).
    preflight : study.preflight.PreflightReport, optional
        The run's preflight; its figures are recorded per device.
    """
    record: dict[str, Any] = {"started_wall": wall_now(), **software(), "link": link}
    if link == "dds":
        from interfaces.stretch.dds_config import describe_config, domain_from_env

        record["dds_domain"] = domain if domain is not None else domain_from_env()
        record["dds_profile"] = os.environ.get("CYCLONEDDS_URI", "")
        record["dds_profile_note"] = describe_config()
    checks = {} if preflight is None else {c.name: c for c in preflight.checks}

    def figures(name: str) -> dict[str, Any] | None:
        return dict(checks[name].figures) if name in checks else None

    record.update(
        sensor=sensor,
        sensor_preflight=figures("sensor"),
        robot_preflight=figures("robot"),
        joystick=(figures("joystick") or {}).get("name"),
        microphone=figures("microphone"),
        preflight=[{"name": c.name, "status": c.status, "summary": c.summary} for c in checks.values()],
        protocol_file=str(protocol.path),
        protocol_sha256=protocol.sha256,
        simulated_components=list(simulated_components),
        dry_run=bool(dry_run),
    )
    return record
