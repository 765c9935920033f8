"""Test-wide setup: headless SDL, and DDS and LabStreamingLayer on loopback only.

These variables are set before any test module imports pygame, cyclonedds or
pylsl: every DDS participant a test creates (in this process or in a subprocess
that inherits the environment) uses the project's loopback profile, and every
LSL outlet and resolver the project's ``lsl_api.cfg`` (127.0.0.1 only).
"""

from __future__ import annotations

import os
import queue
import re
import selectors
import signal
import subprocess
import sys
import threading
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


@pytest.fixture(scope="session")
def voice_heldout(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The voice held-out set (tests/fixtures/voice/make_sets.py heldout), made once per session (read-only).

    It is generated rather than committed (12 MB of WAVs); espeak-ng renders it.
    """
    import shutil

    if shutil.which("espeak-ng") is None:
        pytest.skip("espeak-ng is not installed (apt-get install -y espeak-ng): it makes the voice held-out set")
    out = tmp_path_factory.mktemp("voice") / "heldout"
    script = Path(__file__).resolve().parent / "fixtures" / "voice" / "make_sets.py"
    subprocess.run([sys.executable, str(script), "heldout", str(out)], check=True, capture_output=True)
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


def _kill_all(procs: list[subprocess.Popen[str]]) -> None:
    """End the stand-ins a test started (those still running) and close their pipes."""
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=10)
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()


@pytest.fixture
def fake_stretch(dds_domain: int) -> Iterator[Callable[..., subprocess.Popen[str]]]:
    """Factory: ``fake_stretch(*args)`` starts a stand-in on this run's domain; all are killed after."""
    procs: list[subprocess.Popen[str]] = []

    def start(*extra: str, timeout: float = 20.0) -> subprocess.Popen[str]:
        proc = start_fake_stretch(dds_domain, *extra, timeout=timeout)
        procs.append(proc)
        return proc

    yield start
    _kill_all(procs)


_FAKE_SKIN_READY = re.compile(r"^fake-skin: ready on (\S+) \(")


class FakeSkinProcess:
    """A running ``tacnav fake-skin``: ``url`` is the port it printed; :meth:`next_line` what it printed after."""

    def __init__(self, proc: subprocess.Popen[str], timeout: float) -> None:
        self.proc = proc
        self._lines: queue.Queue[str] = queue.Queue()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        try:
            line = self.next_line(timeout)
        except AssertionError:
            line = ""
        match = _FAKE_SKIN_READY.match(line)
        if match is None:
            proc.kill()
            raise AssertionError(f"fake-skin did not start: {line!r} {proc.communicate(timeout=10)}")
        self.url = match.group(1)

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self._lines.put(line)

    def next_line(self, timeout: float = 10.0) -> str:
        """The next line it prints (waiting at most ``timeout`` s)."""
        try:
            return self._lines.get(timeout=timeout)
        except queue.Empty:
            raise AssertionError(f"fake-skin printed nothing within {timeout} s") from None

    def interrupt(self) -> tuple[int, str]:
        """Ctrl-C; the exit code and the rest of its output."""
        self.proc.send_signal(signal.SIGINT)
        return self.wait()

    def wait(self, timeout: float = 20.0) -> tuple[int, str]:
        """Wait for it to end: the exit code and the rest of its output."""
        self.proc.wait(timeout=timeout)
        self._reader.join(timeout=10)
        rest = []
        while not self._lines.empty():
            rest.append(self._lines.get())
        return self.proc.returncode, "".join(rest)


@pytest.fixture
def fake_skin() -> Iterator[Callable[..., FakeSkinProcess]]:
    """Factory: ``fake_skin(*args, stdin=...)`` starts ``tacnav fake-skin`` and waits for its port; killed after."""
    procs: list[subprocess.Popen[str]] = []

    def start(*args: str, stdin: int | None = subprocess.DEVNULL, timeout: float = 30.0) -> FakeSkinProcess:
        proc = subprocess.Popen([sys.executable, "-m", "study.cli", "fake-skin", *args], stdin=stdin,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        procs.append(proc)
        return FakeSkinProcess(proc, timeout)

    yield start
    _kill_all(procs)
