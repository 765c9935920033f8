"""Test-wide setup: headless SDL, and DDS on loopback only.

These variables are set before any test module imports pygame or cyclonedds:
every DDS participant a test creates (in this process or in a subprocess that
inherits the environment) uses the project's loopback profile.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

_PROFILE = Path(__file__).resolve().parents[1] / "interfaces" / "stretch" / "cyclonedds-loopback.xml"

os.environ["SDL_VIDEODRIVER"] = "dummy"
os.environ["SDL_AUDIODRIVER"] = "dummy"
os.environ["SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS"] = "1"  # joysticks read with a (dummy) window open
os.environ["PYGAME_HIDE_SUPPORT_PROMPT"] = "1"
os.environ["CYCLONEDDS_URI"] = _PROFILE.as_uri()
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture
def dds_domain() -> int:
    """A DDS domain id of this test run's own (loopback profile already set).

    Derived from the process id so parallel runs on one machine do not meet.
    """
    return 100 + os.getpid() % 100
