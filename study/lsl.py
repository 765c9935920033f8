"""``--lsl``: a trial's LabStreamingLayer outlets (``interfaces.lsl``), opened by the runner per condition."""

from __future__ import annotations

from interfaces.clock import Clock
from study.protocol import Protocol
from study.trial import StreamFactory, TrialStream

__all__ = ["lsl_streams"]


def lsl_streams(protocol: Protocol, *, simulated: bool) -> StreamFactory:
    """The factory of a study's LSL outlets: rates from the protocol, ids from the study and participant.

    A trial's outlets stay open, silent, after the trial (until the next
    trial opens its own, or the process ends), so a recorder receives
    everything up to the ``trial_end`` marker.

    Raises
    ------
    OptionalDependencyError
        Without pylsl (``pip install "tacnav[lsl]"``), before anything is recorded.
    """
    from interfaces.lsl import LslOutlets, StreamOwner, require_pylsl
    from interfaces.tactile.wire import NOMINAL_RATE_HZ
    from study.registry import tacnav_version

    require_pylsl()  # now, not at the first trial after a 7-minute calibration

    odometry_hz = float(protocol.section("robot").get("odometry_rate_hz", 30.0))
    software = f"tacnav {tacnav_version()}"

    previous: list[LslOutlets] = []

    def open_outlets(participant_id: str, condition: str, clock: Clock) -> TrialStream:
        while previous:  # the last trial's outlets lived on (silent) until now: its last samples got out
            previous.pop().release()
        owner = StreamOwner(protocol.study.name, participant_id, condition, simulated, software)
        outlets = LslOutlets(owner, clock.now(), tactile_rate_hz=NOMINAL_RATE_HZ,
                             control_rate_hz=protocol.study.control_rate_hz, odometry_rate_hz=odometry_hz)
        previous.append(outlets)
        return outlets

    return open_outlets
