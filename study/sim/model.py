"""Every number of the simulated participant's behaviour model (see :mod:`study.participant_sim`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["ParticipantModel", "wrap_angle"]


@dataclass(frozen=True, slots=True)
class ParticipantModel:
    """Parameters of the simulated participant (units in the names)."""

    reaction_median_s: float = 0.45
    reaction_log_sd: float = 0.25
    decision_period_s: float = 0.2
    turn_start_rad: float = 0.20
    turn_end_rad: float = 0.06
    turn_in_place_rad: float = 0.70
    stopped_speed: float = 0.01  # m/s: "the robot has stopped"
    arrive_fraction: float = 0.6  # stop when within this fraction of the target radius
    tactile_rate_hz: float = 50.0
    voice_turn_start_rad: float = math.radians(8.5)  # just over half of a 15 deg voice turn
    utterance_s: float = 1.2
    voice_reject_p: float = 0.08
    voice_confuse_p: float = 0.02
    calibration_reaction_s: float = 0.15
    adapt_after_s: float = 2.0
    steer_full_rad: float = 0.5  # joystick: full sideways deflection from this bearing error
    wall_contact_m: float = 0.03  # "touching": footprint this close to a wall or obstacle
    wall_clear_m: float = 0.08  # recovered: at least this clear ...
    wall_ahead_m: float = 0.15  # ... with a step this long straight ahead still clear
    wall_probe_rad: float = 0.15  # the turn tried each way to see which side gains clearance
    rating_noise_sd: float = 0.8
    rating_bias_sd: float = 0.6


def wrap_angle(a: float) -> float:
    """``a`` wrapped to [-pi, pi), rad."""
    return (a + math.pi) % (2 * math.pi) - math.pi
