"""``tacnav calibrate``: the calibration step of a participant's session on its own."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from study.commands.registration import add_info_argument

if TYPE_CHECKING:
    from study.runner import Environment

HELP = "calibrate a participant (prompts, capture, CK-SVM training, accept/redo); the session resumes after it"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--participant", required=True, metavar="ID", help="pseudonymous participant ID, e.g. P01")
    parser.add_argument("--sensor", default=None, metavar="URL|sim",
                        help="tactile sensor port URL; required unless --dry-run ('sim' only with --dry-run)")
    parser.add_argument("--dry-run", action="store_true",
                        help="a dry run: marked dry-run and simulated, in a simulated study folder")
    parser.add_argument("--protocol", type=Path, default=None, help="protocol file (default: protocols/pilot.toml)")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="study folder (default: data/<study name from the protocol>)")
    parser.add_argument("--simulate-participant", action="store_true",
                        help="a simulated participant follows the prompts (needs --sensor sim; no windows)")
    parser.add_argument("--seed", type=int, default=0, help="with --simulate-participant: its seed")
    add_info_argument(parser)
    parser.add_argument("--fullscreen", action="store_true", help="prompts fill the display")


def _environment(args: argparse.Namespace, protocol: Any, mode: Any, order_index: int) -> Environment:
    """The simulated participant's environment (``--simulate-participant``), else the live one without a robot."""
    if args.simulate_participant:
        from study.participant_sim import SimulatedParticipant
        from study.sim_env import SimEnvironment

        return SimEnvironment(protocol, SimulatedParticipant(order_index, args.seed), dry_run=True)
    from study.live_env import LiveEnvironment

    return LiveEnvironment(protocol, robot=None, sensor=mode.sensor, fullscreen=args.fullscreen, dry_run=mode.dry_run)


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from study.commands.registration import participant_info
    from study.demo import DEFAULT_PROTOCOL
    from study.errors import ParticipantExistsError, UsageError
    from study.protocol import load_protocol
    from study.registry import StudyFolder
    from study.run_mode import default_out, run_mode
    from study.runner import run_participant
    from study.session import State
    from study.storage import validate_participant_id

    protocol = load_protocol(args.protocol or DEFAULT_PROTOCOL)
    pid = validate_participant_id(args.participant)
    mode = run_mode(dry_run=args.dry_run, robot=None, sensor=args.sensor,
                    simulate_participant=args.simulate_participant)
    out = args.out if args.out is not None else default_out(protocol.study.name, mode)
    if args.simulate_participant and mode.sensor != "sim":
        raise UsageError("--simulate-participant needs --sensor sim")
    existing = StudyFolder.open_existing(out, protocol, simulated=mode.simulated)
    row = existing.find(pid) if existing is not None else None
    if existing is not None and row is not None and existing.layout.calib_file(pid, "report.json").exists():
        raise ParticipantExistsError(
            f"participant {pid!r} is already calibrated ({existing.layout.calib_dir(pid)}); "
            "continue with tacnav session --resume"
        )
    from study.errors import PreflightError
    from study.preflight import PreflightRequest, run_preflight
    from study.provenance import collect_provenance

    preflight = run_preflight(PreflightRequest(protocol=protocol, robot=None, sensor=mode.sensor,
                                               display=not args.simulate_participant, out=out))
    print(preflight.table(), flush=True)
    if not preflight.ok:
        raise PreflightError(f"preflight failed, nothing was registered: {preflight.one_line()}", preflight)
    study = existing or StudyFolder.open_or_create(out, protocol, simulated=mode.simulated)
    resume = row is not None
    if row is None:
        row = study.register(pid, simulated=mode.simulated, dry_run=mode.dry_run, info=participant_info(
            protocol.participant_fields, args.info, ask=None if mode.simulated or not sys.stdin.isatty() else input))
    env = _environment(args, protocol, mode, row.order_index)
    provenance = collect_provenance(protocol=protocol, link=None, sensor=mode.sensor, dry_run=mode.dry_run,
                                    simulated_components=mode.simulated_components, preflight=preflight)
    run_participant(study, pid, env, resume=resume and study.layout.session_json(pid).exists(),
                    until=State.BRIEFING, provenance=provenance)
    report = json.loads(study.layout.calib_file(pid, "report.json").read_text())
    print(f"calibration of {pid}: accuracy {100 * report['accuracy']:.1f} % ({report['accuracy_source']}) "
          f"({report['method']}, {report['n_windows']} windows); saved in {study.layout.calib_dir(pid)}")
    print(f"next: tacnav session --protocol {protocol.path} --participant {pid} --robot ... --resume")
    return 0
