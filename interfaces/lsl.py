"""LabStreamingLayer outlets of one trial: markers, tactile frames, commands, odometry.

The optional extra ``lsl`` (pylsl; its wheel carries liblsl). Four outlets per
trial, so a lab's LabRecorder records them beside its eye tracker, EMG or
video (``docs/lsl.md``):

=================  ========  ===========  ===============================  ===========================
name               type      channels     rate                             values
=================  ========  ===========  ===============================  ===========================
TacNav-Markers     Markers   1 string     irregular                        one JSON object per event
TacNav-Tactile     Tactile   55 float32   the sensor's nominal 50 Hz       taxels ``r<row>c<col>``
TacNav-Command     Control   2 float32    the control rate (20 Hz)         linear m/s, angular rad/s
TacNav-Odometry    Mocap     5 float32    the robot's odometry rate        x, y m, yaw rad, linear, angular
=================  ========  ===========  ===============================  ===========================

The source id of each names the study, the participant and the condition
(``tacnav/<study>/sub-<ID>/<condition>/<stream>``), and the stream's ``desc``
holds them too, with every channel's label, unit and type. Samples are stamped
``t + offset``: ``t`` on the trial clock (monotonic in a live session, simulated
time in the demo), ``offset`` the LSL clock minus the trial clock when the
outlets opened, which the trial's event log records (``lsl_clock``).

Network: liblsl resolves streams by multicast on the local network unless
configured. :func:`use_loopback_config` points liblsl at the shipped
``lsl_api.cfg`` (127.0.0.1 only); it must run before the first outlet of the process.
"""

from __future__ import annotations

import json
import logging
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from interfaces.errors import OptionalDependencyError
from interfaces.types import OdometrySample, Velocity

__all__ = [
    "LOOPBACK_CONFIG",
    "MARKER_KINDS",
    "STREAMS",
    "LslOutlets",
    "StreamOwner",
    "require_pylsl",
    "use_loopback_config",
]

log = logging.getLogger(__name__)

#: liblsl confined to 127.0.0.1 (tests, CI, the demo).
LOOPBACK_CONFIG = Path(__file__).resolve().with_name("lsl_api.cfg")
#: Event kinds sent as markers (the others are the streams, or too chatty).
MARKER_KINDS = frozenset({"trial_start", "trial_end", "phase", "intent", "voice_heard", "safety", "fault",
                          "collision", "near_miss", "lsl_clock"})
STREAMS = ("TacNav-Markers", "TacNav-Tactile", "TacNav-Command", "TacNav-Odometry")
_ROWS, _COLS = 11, 5


def use_loopback_config() -> Path:
    """Point liblsl at the loopback-only ``lsl_api.cfg`` (``LSLAPICFG``); call before the first outlet."""
    os.environ["LSLAPICFG"] = str(LOOPBACK_CONFIG)
    return LOOPBACK_CONFIG


def require_pylsl() -> Any:
    """The ``pylsl`` module.

    Raises
    ------
    OptionalDependencyError
        With the install command, when pylsl is not installed.
    """
    try:
        import pylsl
    except ImportError as exc:
        raise OptionalDependencyError(f'LabStreamingLayer needs pylsl: pip install "tacnav[lsl]" ({exc})') from exc
    return pylsl


@dataclass(frozen=True, slots=True)
class StreamOwner:
    """Who a trial's streams belong to (their source ids and ``desc``)."""

    study: str
    participant_id: str
    condition: str
    simulated: bool
    software: str = "tacnav"

    def source_id(self, stream: str) -> str:
        short = stream.removeprefix("TacNav-").lower()
        return f"tacnav/{self.study}/sub-{self.participant_id}/{self.condition}/{short}"


def _info(pylsl: Any, owner: StreamOwner, name: str, kind: str, channels: list[tuple[str, str, str]],
          rate_hz: float, fmt: int) -> Any:
    info = pylsl.StreamInfo(name, kind, len(channels), rate_hz, fmt, owner.source_id(name))
    desc = info.desc()
    desc.append_child_value("manufacturer", "Tac-Nav")
    desc.append_child_value("software", owner.software)
    desc.append_child_value("study", owner.study)
    desc.append_child_value("participant", f"sub-{owner.participant_id}")
    desc.append_child_value("condition", owner.condition)
    desc.append_child_value("simulated", str(owner.simulated).lower())
    chans = desc.append_child("channels")
    for label, unit, ch_type in channels:
        ch = chans.append_child("channel")
        ch.append_child_value("label", label)
        ch.append_child_value("unit", unit)
        ch.append_child_value("type", ch_type)
    return info


class LslOutlets:
    """The four outlets of one trial; also a :class:`study.trial.TrialStream`.

    Parameters
    ----------
    owner : StreamOwner
        Study, participant and condition (source ids, ``desc``).
    trial_now : float
        The trial clock's reading now, s: fixes the LSL offset.
    tactile_rate_hz, control_rate_hz, odometry_rate_hz : float
        Nominal rates of the tactile, command and odometry streams, Hz.

    Raises
    ------
    OptionalDependencyError
        Without pylsl.
    """

    def __init__(self, owner: StreamOwner, trial_now: float, *, tactile_rate_hz: float, control_rate_hz: float,
                 odometry_rate_hz: float) -> None:
        pylsl = require_pylsl()
        self.owner = owner
        taxels = [(f"r{r}c{c}", "a.u. (tared skin units)", "Tactile") for r in range(_ROWS) for c in range(_COLS)]
        specs = {
            "TacNav-Markers": ("Markers", [("event", "json", "Marker")], pylsl.IRREGULAR_RATE, pylsl.cf_string),
            "TacNav-Tactile": ("Tactile", taxels, tactile_rate_hz, pylsl.cf_float32),
            "TacNav-Command": ("Control", [("linear", "m/s", "Velocity"), ("angular", "rad/s", "AngularVelocity")],
                               control_rate_hz, pylsl.cf_float32),
            "TacNav-Odometry": ("Mocap", [("x", "m", "PositionX"), ("y", "m", "PositionY"),
                                          ("yaw", "rad", "OrientationZ"), ("linear", "m/s", "Velocity"),
                                          ("angular", "rad/s", "AngularVelocity")],
                                odometry_rate_hz, pylsl.cf_float32),
        }
        self._outlets = {name: pylsl.StreamOutlet(_info(pylsl, owner, name, kind, chans, rate, fmt))
                         for name, (kind, chans, rate, fmt) in specs.items()}
        lsl_now = pylsl.local_clock()
        self.offset_s = lsl_now - trial_now
        self.clock = {
            "lsl_minus_trial_s": self.offset_s,
            "lsl_minus_monotonic_s": lsl_now - time.monotonic(),
            "wall_minus_lsl_s": time.time() - lsl_now,
            "streams": {name: owner.source_id(name) for name in self._outlets},
        }
        self.closed = False
        log.info("LSL outlets open for sub-%s %s (offset %.6f s)", owner.participant_id, owner.condition, self.offset_s)

    # -- TrialStream ----------------------------------------------------------

    def opened_event(self) -> tuple[str, dict[str, Any]]:
        """The event that records the clock offsets: ``("lsl_clock", fields)``."""
        return "lsl_clock", dict(self.clock)

    def event(self, t: float, kind: str, fields: Mapping[str, Any]) -> None:
        """A marker for the kinds of :data:`MARKER_KINDS`: ``{"kind": ..., **fields}`` as JSON."""
        if kind in MARKER_KINDS and not self.closed:
            text = json.dumps({"kind": kind, **fields}, separators=(",", ":"), default=str)
            self._outlets["TacNav-Markers"].push_sample([text], t + self.offset_s)

    def tactile(self, t: float, taxels: NDArray[np.floating]) -> None:
        """One (11, 5) frame, row-major (channel ``r<row>c<col>`` is ``row * 5 + col``)."""
        if not self.closed:
            values = np.ascontiguousarray(taxels, dtype=np.float32).reshape(-1)
            self._outlets["TacNav-Tactile"].push_sample(values.tolist(), t + self.offset_s)

    def command(self, t: float, velocity: Velocity) -> None:
        """What left the safety gate on this tick."""
        if not self.closed:
            self._outlets["TacNav-Command"].push_sample([float(velocity.linear), float(velocity.angular)],
                                                        t + self.offset_s)

    def odometry(self, t: float, odom: OdometrySample) -> None:
        """A new odometry sample, in the odometry frame (as ``/odom``)."""
        if not self.closed:
            self._outlets["TacNav-Odometry"].push_sample(
                [float(odom.x), float(odom.y), float(odom.yaw), float(odom.linear), float(odom.angular)],
                t + self.offset_s)

    def close(self) -> None:
        """The trial is over: push nothing more. The outlets stay open until :meth:`release`.

        liblsl drops what is still queued for a consumer when its outlet is
        destroyed, so a trial's last samples (and its ``trial_end`` marker)
        would not reach LabRecorder if the outlets went at once.
        """
        self.closed = True

    def release(self) -> None:
        """Destroy the outlets (consumers see the streams end)."""
        self.closed = True
        self._outlets.clear()
