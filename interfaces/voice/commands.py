"""The four voice commands: their phrases, a transcript's command, and one recognition result.

The types every other voice module shares (the recogniser, the enrolment, the
controller), so none of them imports another for them.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from interfaces.types import Intent
from interfaces.voice.decision import TemplateMatch

__all__ = ["COMMAND_PHRASES", "Recognition", "parse_command"]

COMMAND_PHRASES: dict[str, Intent] = {
    "turn left": Intent.TURN_LEFT,
    "turn right": Intent.TURN_RIGHT,
    "speed up": Intent.SPEED_UP,
    "stop": Intent.STOP,
}


def parse_command(text: str | None) -> Intent | None:
    """The command a transcript states, or None.

    Case, punctuation and extra spaces are ignored; anything but exactly one of
    the four phrases (``"turn left"``, ``"turn right"``, ``"speed up"``,
    ``"stop"``) is no command.
    """
    if not text:
        return None
    words = re.sub(r"[^a-z ]+", " ", text.lower()).split()
    return COMMAND_PHRASES.get(" ".join(words))


@dataclass(frozen=True, slots=True)
class Recognition:
    """One utterance's recognition result.

    Attributes
    ----------
    text : str
        The grammar pass's hypothesis ('' when it found none).
    command : Intent or None
        The accepted command, or None when rejected.
    confidence : float
        Score margin per speech frame against the free phone loop (-inf when
        the grammar found nothing); None for engines that give none.
    phones : str
        The phone loop's transcript (for the log; '' for other engines).
    latency_s : float
        Wall time spent recognising, s.
    margin : float or None
        Lead of the grammar's best command over the runner-up command, per
        speech frame (inf when no other command is in the n-best list); None
        for engines that give none.
    runner_up : Intent or None
        The runner-up command of the n-best list (None: none, or another engine).
    template : TemplateMatch or None
        How the utterance compares with the participant's enrolment takes
        (None without an enrolment with templates).
    """

    text: str
    command: Intent | None
    confidence: float | None
    phones: str = ""
    latency_s: float = 0.0
    margin: float | None = None
    runner_up: Intent | None = None
    template: TemplateMatch | None = None
