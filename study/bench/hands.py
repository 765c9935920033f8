"""The simulated hands the ``stream`` benchmark calibrates and drives.

``grip``
    The project's grip model (:class:`interfaces.tactile.skin.GripModel` with
    the default :data:`~interfaces.tactile.skin.DEFAULT_SKIN`), as the demo's
    simulated participants draw it. The responsive decoder's settings were
    chosen on this model (other participants than the benchmark's: study seed
    2000, participants 0 to 7).
``other-hand``
    A hand no decoder setting was tuned on: another layout of the contacts
    (turns are single presses at the fingertips or by the thumb instead of a
    twisting couple, stop is a squeeze of palm and fingers, speed up a thumb
    push), a noisier sensor (noise 0.08, crosstalk 0.12, tremor 5 %), a slower
    press (rise 0.3 s), more variable grips (rotation 2 rows, intent force
    log-sd 0.5), and a participant who reacts later to the calibration prompts
    (0.3 s instead of 0.15 s).

``third-hand``
    Written before any decoder figure on ``other-hand`` was final and not run
    until the responsive decoder's settings were frozen: the fingers wrap the
    other way round, speed up presses the palm's centre harder, stop hooks the
    fingertips at the far end, the turns press both ends unequally (the
    stronger end gives the direction); a quieter sensor (noise 0.05,
    crosstalk 0.05, tremor 2 %), a quick press (rise 0.15 s), smaller
    rotations (1 row) but more variable hold forces (log-sd 0.3 per patch),
    and a calibration reaction of 0.2 s.

All keep the grip model's structure (a constant hold plus the intent's
patches, :meth:`GripModel.stream`), so the decoder and the calibration run
unchanged; :func:`participant` returns a simulated participant carrying the
hand.

Two consequences of that structure, measured after the figures were final
and left as they are (BENCHMARKS.md, "Where the missed holds come from"):
each placement draws one force per patch slot, so on ``other-hand`` the
single-contact commands (both turns, speed up) are faint together in a
placement whose draw is low; on ``third-hand`` the two turns use the same
two slots, so in a placement where the weaker end is drawn the stronger,
the two turns swap presses.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from interfaces.tactile.skin import DEFAULT_SKIN, GripModel, SkinParams
from interfaces.tactile.skin_grip import own_patches
from interfaces.tactile.skin_params import Patch
from interfaces.types import Intent
from study.participant_sim import ParticipantModel, SimulatedParticipant

__all__ = ["HANDS", "TUNED_ON", "other_hand", "participant", "third_hand"]

#: Hand model names, in the order the benchmark reports them.
HANDS: tuple[str, ...] = ("grip", "other-hand", "third-hand")
#: The hand model the responsive decoder's settings were chosen on.
TUNED_ON = "grip"

_OTHER_SKIN = dataclasses.replace(
    DEFAULT_SKIN,
    noise_std=0.08,
    crosstalk=0.12,
    tremor_std=0.05,
    rise_time_s=0.3,
    grip_rotation_std_rows=2.0,
    trial_intent_force_log_std=0.5,
    participant_force_log_std=0.3,
)


def _other_layout() -> dict[Intent, tuple[Patch, ...]]:
    """Contacts per intent relative to the grip row; the first three are the constant hold."""
    hold = (
        Patch(0.0, 1.5, 0.6, 1.2, 1.0),  # palm
        Patch(3.0, 2.5, 0.3, 1.0, 1.4),  # fingers
        Patch(-2.0, 2.0, 0.3, 0.6, 0.6),  # thumb
    )
    f = 0.5
    return {
        Intent.NEUTRAL: hold,
        Intent.SPEED_UP: (*hold, Patch(-2.2, 2.6, f, 0.7, 0.8)),  # thumb pushes forward
        Intent.STOP: (*hold, Patch(2.5, 1.2, f, 0.9, 1.0), Patch(0.6, 0.6, f, 0.9, 0.9)),  # squeeze
        Intent.TURN_LEFT: (*hold, Patch(4.2, 0.3, f, 0.7, 0.6)),  # fingertips, near end
        Intent.TURN_RIGHT: (*hold, Patch(-1.3, 3.9, f, 0.7, 0.6)),  # thumb side, far end
    }


def other_hand(seed: int | np.random.Generator) -> GripModel:
    """A participant of the ``other-hand`` model: own grip angle, placement and forces."""
    return _drawn(np.random.default_rng(seed), _OTHER_SKIN, _other_layout())


def _drawn(rng: np.random.Generator, p: SkinParams, layout: dict[Intent, tuple[Patch, ...]]) -> GripModel:
    """A participant of a hand layout: own placement and forces (as GripModel.for_participant), then grip angle."""
    patches = own_patches(rng, p, layout)
    return GripModel(params=p, grip_row=float(rng.uniform(0.0, p.rows)), patches=patches)


_THIRD_SKIN = dataclasses.replace(
    DEFAULT_SKIN,
    noise_std=0.05,
    crosstalk=0.05,
    tremor_std=0.02,
    rise_time_s=0.15,
    grip_rotation_std_rows=1.0,
    trial_force_log_std=0.25,
    trial_patch_force_log_std=0.3,
    trial_intent_force_log_std=0.3,
    palm_pressure=0.4,
    finger_pressure=0.45,
    thumb_pressure=0.2,
    intent_pressure=0.4,
)


def _third_layout() -> dict[Intent, tuple[Patch, ...]]:
    """Contacts per intent relative to the grip row; the first three are the constant hold."""
    hold = (
        Patch(0.0, 2.0, 0.4, 0.9, 1.3),  # palm
        Patch(-3.0, 2.0, 0.45, 0.8, 1.5),  # fingers, wrapped the other way round
        Patch(2.0, 1.5, 0.2, 0.6, 0.6),  # thumb
    )
    f = 0.4
    return {
        Intent.NEUTRAL: hold,
        Intent.SPEED_UP: (*hold, Patch(0.0, 2.0, f, 0.7, 0.7)),  # press down with the palm's centre
        Intent.STOP: (*hold, Patch(-3.5, 4.0, f, 0.7, 0.8)),  # fingertips hook at the far end
        Intent.TURN_LEFT: (*hold, Patch(-1.5, 0.5, f, 0.8, 0.7), Patch(-1.5, 3.5, 0.5 * f, 0.8, 0.7)),
        Intent.TURN_RIGHT: (*hold, Patch(-1.5, 3.5, f, 0.8, 0.7), Patch(-1.5, 0.5, 0.5 * f, 0.8, 0.7)),
    }


def third_hand(seed: int | np.random.Generator) -> GripModel:
    """A participant of the ``third-hand`` model (kept out of all development; see the module docstring)."""
    return _drawn(np.random.default_rng(seed), _THIRD_SKIN, _third_layout())


def participant(hand: str, index: int, seed: int) -> SimulatedParticipant:
    """Simulated participant ``index`` of study ``seed`` with the ``hand`` model."""
    if hand == "grip":
        return SimulatedParticipant(index, seed)
    if hand == "other-hand":
        person = SimulatedParticipant(index, seed, ParticipantModel(calibration_reaction_s=0.3))
        person.grip = other_hand(np.random.default_rng([seed, index, 0x0717]))
        return person
    if hand == "third-hand":
        person = SimulatedParticipant(index, seed, ParticipantModel(calibration_reaction_s=0.2))
        person.grip = third_hand(np.random.default_rng([seed, index, 0x0313]))
        return person
    raise ValueError(f"hand model {hand!r} is not one of {list(HANDS)}")
