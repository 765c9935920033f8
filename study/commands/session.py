"""``tacnav session``: run (or resume) one participant's session, as the experimenter does.

In this order, so that nothing is registered for a session that cannot run:
the options (a real session has no simulated part), the protocol, the
participant ID, the study folder (read only: its protocol and real/simulated
kind, whether the ID exists), the preflight of every device the session will
use; only then the study folder is created, the participant registered (a
Latin-square row spent) and the session run.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from study.commands.registration import add_info_argument

HELP = "run one participant's session: calibration, the conditions in counterbalanced order, questionnaires"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from study.run_mode import domain_option

    parser.add_argument("--protocol", type=Path, required=True, help="protocol file, e.g. protocols/pilot.toml")
    parser.add_argument("--participant", required=True, metavar="ID",
                        help="pseudonymous participant ID: 1-16 letters and digits, e.g. P01")
    parser.add_argument("--robot", choices=("sim", "dds", "ros2"), required=True,
                        help="robot link (sim: the simulated robot, only with --dry-run)")
    parser.add_argument("--sensor", default=None, metavar="URL|sim",
                        help="tactile sensor port (/dev/ttyACM0, socket://host:port); required unless --dry-run "
                             "('sim', the simulated skin, only with --dry-run)")
    parser.add_argument("--dry-run", action="store_true",
                        help="a dry run: simulated parts allowed, everything recorded is marked dry-run and "
                             "simulated, in a simulated study folder (default data/<study>-dry-run)")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="study folder (default: data/<study name from the protocol>)")
    parser.add_argument("--resume", action="store_true",
                        help="continue this participant's interrupted session (the condition it was in restarts)")
    parser.add_argument("--simulate-participant", action="store_true",
                        help="a simulated participant does the session (a dry run): with --robot sim --sensor sim "
                             "all simulated, no windows; otherwise on the real path (its hand is tacnav fake-skin "
                             "on --sensor; it moves a virtual joystick, says voice commands as text, answers the "
                             "questionnaire on its window)")
    parser.add_argument("--experimenter", type=Path, default=None, metavar="FILE",
                        help="with --dry-run: a scripted experimenter (terminal answers, calibration and console "
                             "keys at trial times; format in study/dry_run.py and docs/running-a-session.md)")
    parser.add_argument("--prompt-cues", type=Path, default=None, metavar="FILE",
                        help="with --dry-run: write the calibration prompts and trial starts here for "
                             "tacnav fake-skin --follow-prompts FILE")
    parser.add_argument("--pace", type=float, default=1.0, metavar="K",
                        help="with --simulate-participant: run K times faster than real time (0 = as fast as possible)")
    parser.add_argument("--seed", type=int, default=0, help="with --simulate-participant: its seed")
    parser.add_argument("--domain", type=domain_option, default=None, help="DDS domain id for --robot dds")
    add_info_argument(parser)
    parser.add_argument("--fullscreen", action="store_true", help="participant screens fill the display")
    parser.add_argument("--lsl", action="store_true",
                        help="stream every trial to LabStreamingLayer (needs tacnav[lsl]; liblsl's own config: "
                             "LSLAPICFG or lsl_api.cfg, docs/lsl.md)")


def _preflight(args: argparse.Namespace, protocol: Any, mode: Any, out: Path, remaining: list[str],
               calibrated: bool, *, screens: bool) -> Any:
    """The preflight of the devices the rest of the session needs; PreflightError when one fails."""
    from study.errors import PreflightError
    from study.preflight import PreflightRequest, devices_for, run_preflight

    live = not args.simulate_participant  # a simulated participant needs no stick or microphone
    needs = devices_for(protocol, remaining, calibrated=calibrated)
    report = run_preflight(PreflightRequest(
        protocol=protocol, robot=args.robot, sensor=mode.sensor if needs["sensor"] else None, domain=args.domain,
        joystick=live and needs["joystick"], microphone=live and needs["microphone"], display=screens, out=out,
    ))
    print(report.table(), flush=True)
    if not report.ok:
        raise PreflightError(f"preflight failed, nothing was registered: {report.one_line()}", report)
    return report


def _scripted_parts(args: argparse.Namespace, mode: Any) -> dict[str, Any]:
    """The dry run's stand-ins asked for (experimenter script, cue file, participant), checked.

    Empty for a session without them. Each needs ``--dry-run``, so a real
    session never takes its keys from a script or writes cues.
    """
    from study.errors import UsageError

    given = [name for name, value in (("--experimenter", args.experimenter), ("--prompt-cues", args.prompt_cues))
             if value is not None]
    all_simulated = args.simulate_participant and args.robot == "sim" and mode.sensor == "sim"
    if given and not mode.dry_run:
        raise UsageError(f"{' and '.join(given)}: only for a dry run (add --dry-run; its data is marked dry-run)")
    if given and all_simulated:
        raise UsageError(f"{' and '.join(given)}: for a dry run on the real path; with --robot sim --sensor sim "
                         "--simulate-participant nothing is shown or typed")
    if not given and not (args.simulate_participant and not all_simulated):
        return {}
    from study.dry_run import ExperimenterScript

    experimenter = ExperimenterScript.load(args.experimenter) if args.experimenter is not None else None
    return {"experimenter": experimenter, "cues": args.prompt_cues}


def _register(study: Any, pid: str, protocol: Any, mode: Any, *, info: dict[str, str]) -> Any:
    """Register the participant with their fields (a Latin-square row is spent) and say which order it got."""
    import sys

    from study.counterbalance import participant_count_warning

    row = study.register(pid, simulated=mode.simulated, dry_run=mode.dry_run, info=info)
    n = len(study.participants())
    dry = " (DRY RUN: marked dry-run and simulated)" if mode.dry_run else ""
    print(f"participant {pid}: order {', '.join(row.condition_order)} (participant #{n} of this study){dry}")
    note = participant_count_warning(protocol.study.conditions, n)
    if note:
        print(f"note: {note}", file=sys.stderr)
    return row


def _environment(args: argparse.Namespace, protocol: Any, mode: Any, order_index: int, *, sim_env: bool,
                 scripted: dict[str, Any]) -> Any:
    """Everything simulated, the dry run's stand-ins on the real path, or the live environment."""
    if sim_env:
        from study.participant_sim import SimulatedParticipant
        from study.sim_env import SimEnvironment

        return SimEnvironment(protocol, SimulatedParticipant(order_index, args.seed), pace=args.pace or None,
                              dry_run=True)
    if scripted:
        from study.dry_run import DryRunEnvironment
        from study.participant_sim import SimulatedParticipant

        participant = SimulatedParticipant(order_index, args.seed) if args.simulate_participant else None
        return DryRunEnvironment(protocol, participant=participant, robot=args.robot, sensor=mode.sensor,
                                 domain=args.domain, fullscreen=args.fullscreen, dry_run=True, **scripted)
    from study.live_env import LiveEnvironment

    return LiveEnvironment(protocol, robot=args.robot, sensor=mode.sensor, domain=args.domain,
                           fullscreen=args.fullscreen, dry_run=mode.dry_run)


def _what_is_left(args: argparse.Namespace, protocol: Any, existing: Any, row: Any, pid: str,
                  out: Path) -> tuple[list[str], bool]:
    """(conditions left, calibrated) for ``pid``: all and False for a new participant, else what --resume reads.

    Raises before anything is registered: a resume without a session or of a
    withdrawn participant, a new session for an existing ID, a bad ``--info``.
    """
    from study.commands.registration import participant_info
    from study.errors import ParticipantError, ParticipantExistsError, ParticipantWithdrawnError
    from study.session import SessionModel

    if args.resume:
        if row is None or existing is None:
            raise ParticipantError(f"participant {pid!r} has no session in {str(out)!r} to resume")
        if not row.active:
            raise ParticipantWithdrawnError(
                f"participant {pid!r} withdrew ({row.withdrawn_wall}): their data is kept and their session is "
                "not continued"
            )
        model = SessionModel.read(existing.layout.session_json(pid))
        return model.remaining, model.calibrated
    if row is not None:
        raise ParticipantExistsError(
            f"participant {pid!r} already exists in {str(out)!r}: use --resume to continue, or a new ID"
        )
    participant_info(protocol.participant_fields, args.info, ask=None)  # a bad --info fails before the preflight
    return list(protocol.study.conditions), False


def run(args: argparse.Namespace) -> int:
    import logging
    import sys

    from study.commands.registration import participant_info
    from study.errors import UsageError
    from study.protocol import load_protocol
    from study.provenance import collect_provenance
    from study.registry import StudyFolder
    from study.run_mode import default_out, run_mode
    from study.runner import run_participant
    from study.storage import validate_participant_id

    log = logging.getLogger("tacnav.session")
    mode = run_mode(dry_run=args.dry_run, robot=args.robot, sensor=args.sensor,
                    simulate_participant=args.simulate_participant)
    protocol = load_protocol(args.protocol)
    pid = validate_participant_id(args.participant)
    out = args.out if args.out is not None else default_out(protocol.study.name, mode)
    scripted = _scripted_parts(args, mode)
    sim_env = args.simulate_participant and args.robot == "sim" and mode.sensor == "sim"
    if args.simulate_participant and not sim_env and mode.sensor == "sim":
        raise UsageError("--simulate-participant on the real path needs --sensor PORT (tacnav fake-skin); "
                         "with --sensor sim it needs --robot sim too")
    streams = None
    if args.lsl:  # before anything is registered: a missing pylsl costs no participant
        from study.lsl import lsl_streams

        streams = lsl_streams(protocol, simulated=mode.simulated)
    existing = StudyFolder.open_existing(out, protocol, simulated=mode.simulated)
    row = existing.find(pid) if existing is not None else None
    remaining, calibrated = _what_is_left(args, protocol, existing, row, pid, out)
    report = _preflight(args, protocol, mode, out, remaining, calibrated, screens=not sim_env)
    study = existing or StudyFolder.open_or_create(out, protocol, simulated=mode.simulated)
    if row is None:
        row = _register(study, pid, protocol, mode, info=participant_info(
            protocol.participant_fields, args.info, ask=None if mode.simulated or not sys.stdin.isatty() else input))

    def on_stage(stage: str, condition: str | None) -> None:
        line = f"stage: {stage}" + (f" {condition}" if condition else "")
        print(line, flush=True)
        log.info("%s", line)

    env = _environment(args, protocol, mode, row.order_index, sim_env=sim_env, scripted=scripted)
    provenance = collect_provenance(protocol=protocol, link=args.robot, sensor=mode.sensor, domain=args.domain,
                                    simulated_components=mode.simulated_components, dry_run=mode.dry_run,
                                    preflight=report)
    model = run_participant(study, pid, env, resume=args.resume, on_stage=on_stage, provenance=provenance,
                            streams=streams)
    print(f"session {pid}: {model.state}; data in {study.layout.sub(pid)}")
    return 0
