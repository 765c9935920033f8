"""``tacnav session``: run (or resume) one participant's session, as the experimenter does."""

from __future__ import annotations

import argparse
from pathlib import Path

from study.commands.registration import add_info_argument

HELP = "run one participant's session: calibration, the conditions in counterbalanced order, questionnaires"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--protocol", type=Path, required=True, help="protocol file, e.g. protocols/pilot.toml")
    parser.add_argument("--participant", required=True, metavar="ID",
                        help="pseudonymous participant ID: 1-16 letters and digits, e.g. P01")
    parser.add_argument("--robot", choices=("sim", "dds", "ros2"), required=True, help="robot link")
    parser.add_argument("--sensor", default="sim", metavar="URL|sim",
                        help="tactile sensor port (/dev/ttyACM0, socket://host:port) or 'sim' (default)")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="study folder (default: data/<study name from the protocol>)")
    parser.add_argument("--resume", action="store_true",
                        help="continue this participant's interrupted session (the condition it was in restarts)")
    parser.add_argument("--simulate-participant", action="store_true",
                        help="a simulated participant does the session (needs --robot sim --sensor sim; no windows)")
    parser.add_argument("--pace", type=float, default=1.0, metavar="K",
                        help="with --simulate-participant: run K times faster than real time (0 = as fast as possible)")
    parser.add_argument("--seed", type=int, default=0, help="with --simulate-participant: its seed")
    parser.add_argument("--domain", type=int, default=None, help="DDS domain id for --robot dds")
    add_info_argument(parser)
    parser.add_argument("--fullscreen", action="store_true", help="participant screens fill the display")


def run(args: argparse.Namespace) -> int:
    import logging
    import sys

    from study.commands.registration import participant_info
    from study.errors import ParticipantError, ParticipantExistsError, UsageError
    from study.protocol import load_protocol
    from study.registry import StudyFolder
    from study.runner import run_participant
    from study.storage import validate_participant_id

    log = logging.getLogger("tacnav.session")
    protocol = load_protocol(args.protocol)
    pid = validate_participant_id(args.participant)
    out = args.out if args.out is not None else Path("data") / protocol.study.name
    simulated = bool(args.simulate_participant)
    if simulated and (args.robot != "sim" or args.sensor != "sim"):
        raise UsageError("--simulate-participant needs --robot sim and --sensor sim")
    study = StudyFolder.open_or_create(out, protocol, simulated=simulated)
    row = study.find(pid)
    if args.resume:
        if row is None:
            raise ParticipantError(f"participant {pid!r} has no session in {str(out)!r} to resume")
    else:
        if row is not None:
            raise ParticipantExistsError(
                f"participant {pid!r} already exists in {str(out)!r}: use --resume to continue, or a new ID"
            )
        row = study.register(pid, simulated=simulated, info=participant_info(
            protocol.participant_fields, args.info, ask=None if simulated or not sys.stdin.isatty() else input))
        n = len(study.participants())
        from study.counterbalance import participant_count_warning

        note = participant_count_warning(protocol.study.conditions, n)
        print(f"participant {pid}: order {', '.join(row.condition_order)} (participant #{n} of this study)")
        if note:
            print(f"note: {note}", file=sys.stderr)

    def on_stage(stage: str, condition: str | None) -> None:
        line = f"stage: {stage}" + (f" {condition}" if condition else "")
        print(line, flush=True)
        log.info("%s", line)

    if simulated:
        from study.participant_sim import SimulatedParticipant
        from study.sim_env import SimEnvironment

        person = SimulatedParticipant(row.order_index, args.seed)
        env = SimEnvironment(protocol, person, pace=args.pace or None)
    else:
        from study.live_env import LiveEnvironment

        env = LiveEnvironment(protocol, robot=args.robot, sensor=args.sensor, domain=args.domain,
                              fullscreen=args.fullscreen)
    model = run_participant(study, pid, env, resume=args.resume, on_stage=on_stage)
    print(f"session {pid}: {model.state}; data in {study.layout.sub(pid)}")
    return 0
