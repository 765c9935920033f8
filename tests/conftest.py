"""Test-wide setup: headless SDL, and DDS and LabStreamingLayer on loopback only.

These variables are set before any test module imports pygame, cyclonedds or
pylsl: every DDS participant a test creates (in this process or in a subprocess
that inherits the environment) uses the project's loopback profile, and every
LSL outlet and resolver the project's ``lsl_api.cfg`` (127.0.0.1 only).
"""

from __future__ import annotations

import os
import selectors
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

_PROFILE = Path(__file__).resolve().parents[1] / "interfaces" / "stretch" / "cyclonedds-loopback.xml"
_LSL_CONFIG = Path(__file__).resolve().parents[1] / "interfaces" / "lsl_api.cfg"

os.environ["SDL_VIDEODRIVER"] = "dummy"
os.environ["SDL_AUDIODRIVER"] = "dummy"
os.environ["SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS"] = "1"  # joysticks read with a (dummy) window open
os.environ["PYGAME_HIDE_SUPPORT_PROMPT"] = "1"
os.environ["CYCLONEDDS_URI"] = _PROFILE.as_uri()
os.environ["LSLAPICFG"] = str(_LSL_CONFIG)  # liblsl on 127.0.0.1 only, before any test makes an outlet
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def demo_study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``tacnav demo --participants 6 --seed 3 --lsl`` run once per test session (treat as read-only).

    With ``--lsl`` every trial also opens its LabStreamingLayer outlets (on
    127.0.0.1, nobody listening), so the demo's data is checked with them on.
    """
    from study.cli import main

    out = tmp_path_factory.mktemp("demo") / "study"
    assert main(["demo", "--participants", "6", "--seed", "3", "--lsl", "--out", str(out)]) == 0
    return out


@pytest.fixture
def dds_domain() -> int:
    """A DDS domain id of this test run's own (loopback profile already set).

    Derived from the process id so parallel runs on one machine do not meet.
    """
    return 100 + os.getpid() % 100


def start_fake_stretch(domain: int, *extra: str, timeout: float = 20.0) -> subprocess.Popen[str]:
    """Start ``tacnav fake-stretch`` on ``domain`` and wait (bounded) for its ready line."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "study.cli", "fake-stretch", "--domain", str(domain), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ),  # carries CYCLONEDDS_URI (loopback profile) from tests/conftest.py
    )
    assert proc.stdout is not None
    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        if not sel.select(timeout):
            proc.kill()
            raise AssertionError(f"fake-stretch printed nothing within {timeout} s")
    line = proc.stdout.readline()
    if "ready" not in line:
        proc.kill()
        raise AssertionError(f"fake-stretch did not start: {line!r} {proc.stderr.read() if proc.stderr else ''}")
    return proc


@pytest.fixture
def fake_stretch(dds_domain: int) -> Iterator[Callable[..., subprocess.Popen[str]]]:
    """Factory: ``fake_stretch(*args)`` starts a stand-in on this run's domain; all are killed after."""
    procs: list[subprocess.Popen[str]] = []

    def start(*extra: str, timeout: float = 20.0) -> subprocess.Popen[str]:
        proc = start_fake_stretch(dds_domain, *extra, timeout=timeout)
        procs.append(proc)
        return proc

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=10)
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()
