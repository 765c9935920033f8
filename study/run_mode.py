"""Real or dry run: which parts of a session are simulated, and no simulated part by accident.

A real session uses the real robot link, the real tactile sensor and a
person. Anything else is a dry run and must say so (``--dry-run``): its data
is marked ``dry_run`` and ``simulated`` in the participant row,
``session.json``, the calibration report and every ``trial_start``, and it
goes to a simulated study folder (default ``data/<study>-dry-run``), never
into a real one.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from study.errors import UsageError

__all__ = ["RunMode", "default_out", "domain_option", "run_mode"]

_SENSOR_HELP = "the tactile sensor's port, e.g. --sensor /dev/ttyACM0 or socket://host:port"


@dataclass(frozen=True, slots=True)
class RunMode:
    """What a session command was asked to run.

    Attributes
    ----------
    dry_run : bool
        ``--dry-run`` (or a simulated participant).
    sensor : str
        The sensor URL, or ``"sim"``.
    simulated_components : tuple of str
        Among "robot", "sensor", "participant": the simulated ones.
    """

    dry_run: bool
    sensor: str
    simulated_components: tuple[str, ...]

    @property
    def simulated(self) -> bool:
        """True for a dry run: every record of it is marked simulated."""
        return self.dry_run or bool(self.simulated_components)


def run_mode(*, dry_run: bool, robot: str | None, sensor: str | None, simulate_participant: bool = False) -> RunMode:
    """Check the options of a session (or calibration) and say what is simulated.

    Parameters
    ----------
    dry_run : bool
        ``--dry-run`` was given.
    robot : str or None
        ``--robot`` (None: no robot involved, as in ``tacnav calibrate``).
    sensor : str or None
        ``--sensor`` as given (None: not given).
    simulate_participant : bool
        ``--simulate-participant`` (a dry run by its nature).

    Raises
    ------
    UsageError
        If ``--sensor`` is missing from a real session, or a simulated part
        (``--robot sim``, ``--sensor sim``) is asked for without ``--dry-run``.
    """
    dry_run = dry_run or simulate_participant
    if sensor is None:
        if not dry_run:
            raise UsageError(f"--sensor is required: {_SENSOR_HELP} (a session without it is a dry run: add --dry-run)")
        sensor = "sim"
    parts = (("robot", robot == "sim"), ("sensor", sensor == "sim"), ("participant", simulate_participant))
    components = tuple(name for name, simulated in parts if simulated)
    if components and not dry_run:
        given = ", ".join(f"--{name} sim" for name in components)
        raise UsageError(
            f"{given}: a real session has no simulated part; add --dry-run to run it as a dry run "
            "(its data is then marked dry-run and simulated and kept out of the real study)"
        )
    return RunMode(dry_run, sensor, components)


def default_out(study_name: str, mode: RunMode) -> Path:
    """``data/<study>``, or ``data/<study>-dry-run`` for a dry run (a separate, simulated study)."""
    return Path("data") / (f"{study_name}-dry-run" if mode.simulated else study_name)


def domain_option(text: str) -> int:
    """``--domain``'s argparse type: a DDS domain id 0..232 (a bad one is a usage error, exit 2)."""
    import argparse

    from interfaces.stretch.dds_config import check_domain

    try:
        return check_domain(int(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer domain id 0..232") from None
