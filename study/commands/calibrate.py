"""``tacnav calibrate``: the calibration step of a participant's session on its own."""

from __future__ import annotations

import argparse
from pathlib import Path

from study.commands.registration import add_info_argument

HELP = "calibrate a participant (prompts, capture, CK-SVM training, accept/redo); the session resumes after it"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--participant", required=True, metavar="ID", help="pseudonymous participant ID, e.g. P01")
    parser.add_argument("--sensor", default="sim", metavar="URL|sim", help="tactile sensor port URL, or 'sim'")
    parser.add_argument("--protocol", type=Path, default=None, help="protocol file (default: protocols/pilot.toml)")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="study folder (default: data/<study name from the protocol>)")
    parser.add_argument("--simulate-participant", action="store_true",
                        help="a simulated participant follows the prompts (needs --sensor sim; no windows)")
    parser.add_argument("--seed", type=int, default=0, help="with --simulate-participant: its seed")
    add_info_argument(parser)
    parser.add_argument("--fullscreen", action="store_true", help="prompts fill the display")


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from study.commands.registration import participant_info
    from study.demo import DEFAULT_PROTOCOL
    from study.errors import ParticipantExistsError, UsageError
    from study.protocol import load_protocol
    from study.registry import StudyFolder
    from study.runner import run_participant
    from study.session import State
    from study.storage import validate_participant_id

    protocol = load_protocol(args.protocol or DEFAULT_PROTOCOL)
    pid = validate_participant_id(args.participant)
    out = args.out if args.out is not None else Path("data") / protocol.study.name
    simulated = bool(args.simulate_participant)
    if simulated and args.sensor != "sim":
        raise UsageError("--simulate-participant needs --sensor sim")
    study = StudyFolder.open_or_create(out, protocol, simulated=simulated)
    row = study.find(pid)
    resume = row is not None
    if row is None:
        row = study.register(pid, simulated=simulated, info=participant_info(
            protocol.participant_fields, args.info, ask=None if simulated or not sys.stdin.isatty() else input))
    elif study.layout.calib_file(pid, "report.json").exists():
        raise ParticipantExistsError(
            f"participant {pid!r} is already calibrated ({study.layout.calib_dir(pid)}); "
            "continue with tacnav session --resume"
        )
    if simulated:
        from study.participant_sim import SimulatedParticipant
        from study.sim_env import SimEnvironment

        env = SimEnvironment(protocol, SimulatedParticipant(row.order_index, args.seed))
    else:
        from study.live_env import LiveEnvironment

        env = LiveEnvironment(protocol, robot="sim", sensor=args.sensor, fullscreen=args.fullscreen)
    run_participant(study, pid, env, resume=resume and study.layout.session_json(pid).exists(),
                    until=State.BRIEFING)
    report = json.loads(study.layout.calib_file(pid, "report.json").read_text())
    print(f"calibration of {pid}: accuracy {100 * report['accuracy']:.1f} % ({report['accuracy_source']}) "
          f"({report['method']}, {report['n_windows']} windows); saved in {study.layout.calib_dir(pid)}")
    print(f"next: tacnav session --protocol {protocol.path} --participant {pid} --robot ... --resume")
    return 0
