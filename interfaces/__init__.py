"""Device-facing layer of Tac-Nav: tactile skin, joystick, voice and robot links.

Importing this package needs no robot, display, sound card or GPU: hardware and
middleware libraries are imported inside the modules that use them.
"""

from interfaces.clock import Clock, ManualClock, MonotonicClock
from interfaces.events import EventRecorder, EventSink, null_sink
from interfaces.types import (
    INTENT_LABELS,
    Controller,
    Intent,
    OdometrySample,
    Pose2D,
    RobotLink,
    RunstopLink,
    SimulatedLink,
    TactileFrame,
    TactileInput,
    TactileSource,
    Velocity,
)

__all__ = [
    "INTENT_LABELS",
    "Clock",
    "Controller",
    "EventRecorder",
    "EventSink",
    "Intent",
    "ManualClock",
    "MonotonicClock",
    "OdometrySample",
    "Pose2D",
    "RobotLink",
    "RunstopLink",
    "SimulatedLink",
    "TactileFrame",
    "TactileInput",
    "TactileSource",
    "Velocity",
    "null_sink",
]
