"""``tacnav export bids``: a study folder as a BIDS dataset the official validator accepts.

Reads only the study's files (like the rest of ``analysis/``) and writes a new
folder; the study folder is never changed. Layout (BIDS 1.10, motion):

```
OUT/
  dataset_description.json   Name (SIMULATED when it is), BIDSVersion, DatasetType raw, GeneratedBy
  README.md                  what the dataset is, how it maps to the study folder
  participants.tsv/.json     every column of the study's participants.tsv, described
  task-navigation_events.json, task-navigation_tracksys-odom_channels.json   shared sidecars
  phenotype/ratings.tsv/.json    the questionnaire, one row per participant, every item described
  sub-<ID>/sub-<ID>_scans.tsv    each run's file and its acquisition time
  sub-<ID>/motion/sub-<ID>_task-navigation_acq-<condition>_{tracksys-odom_motion.tsv,
      tracksys-odom_channels.tsv, tracksys-odom_motion.json, events.tsv}
  sourcedata/tacnav/          the study folder as recorded (bags, calibration windows and models,
                              event logs, trajectories, session files), byte for byte
```

Runs that did not finish stay in ``sourcedata/`` only (the README lists them).
A withdrawn participant (``tacnav participant withdraw``) is left out of the
dataset altogether: no row in ``participants.tsv``, no ``sub-<ID>/``, nothing
of theirs in ``sourcedata/``; their data stays in the study folder.
"""

from __future__ import annotations

import json
import logging
import shutil
import subprocess
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import pandas as pd

from analysis.bids_motion import TASK, TRACKSYS, channels_sidecar, events_sidecar, run_files, run_stems
from analysis.loading import Study, StudyDataError, load_study
from analysis.ratings import rating_items

__all__ = ["BIDS_VERSION", "BidsExport", "export_bids"]

log = logging.getLogger(__name__)

BIDS_VERSION = "1.10.0"
_SOURCE = Path("sourcedata") / "tacnav"

#: Descriptions of the columns tacnav itself writes to participants.tsv.
_PARTICIPANT_COLUMNS: dict[str, dict[str, Any]] = {
    "participant_id": {"Description": "pseudonymous participant ID (sub-<letters and digits>)"},
    "order_index": {"Description": "enrolment order, from 0: the row of the balanced Latin square"},
    "condition_order": {"Description": "the order the conditions were run in, comma-separated"},
    "simulated": {"Description": "whether the participant was simulated (tacnav demo or a dry run)",
                  "Levels": {"true": "simulated: synthetic data, not evidence about a person",
                             "false": "a real participant"}},
}


@dataclass(frozen=True)
class BidsExport:
    """What :func:`export_bids` wrote."""

    root: Path
    simulated: bool
    participants: int
    runs: int
    skipped_runs: tuple[str, ...]
    withdrawn: tuple[str, ...] = ()


def tacnav_provenance() -> tuple[str, str]:
    """This tacnav's version and git commit ("unknown" outside a git checkout)."""
    try:
        ver = version("tacnav")
    except PackageNotFoundError:  # pragma: no cover - a bare checkout
        ver = "unknown"
    here = Path(__file__).resolve().parent
    try:
        done = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10, check=False)
    except OSError:
        return ver, "unknown"
    commit = done.stdout.strip()
    if done.returncode != 0 or len(commit) != 40:
        return ver, "unknown"
    status = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
                            capture_output=True, text=True, timeout=10, check=False)
    return ver, commit + (" with uncommitted changes" if status.stdout.strip() else "")


def _write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")


def _write_json(path: Path, value: Any) -> None:
    _write(path, json.dumps(value, indent=2, ensure_ascii=False) + "\n")


def _description(study: Study) -> dict[str, Any]:
    name = str(study.description.get("name", study.root.name))
    ver, commit = tacnav_provenance()
    kind = "SIMULATED data (synthetic participants: not evidence about people)" if study.simulated else "recorded data"
    return {
        "Name": f"{name} (SIMULATED)" if study.simulated else name,
        "BIDSVersion": BIDS_VERSION,
        "DatasetType": "raw",
        "GeneratedBy": [
            {"Name": "tacnav", "Version": ver,
             "Description": f"tacnav export bids, git commit {commit}: {kind} of the study folder "
                            f"{study.root.name!r} (kept as recorded in sourcedata/tacnav)"},
            {"Name": "tacnav", "Version": str(study.description.get("tacnav_version", "unknown")),
             "Description": f"recorded the sessions: protocol {study.description.get('protocol_file')!r}, "
                            f"sha256 {study.protocol_sha256}"},
        ],
    }


def _participants(study: Study) -> tuple[str, dict[str, Any]]:
    """participants.tsv passed through (every column, as written) and its sidecar."""
    path = study.root / "participants.tsv"
    frame = pd.read_csv(path, sep="\t", dtype=str, keep_default_na=False)
    frame = frame[frame["participant_id"].isin(study.participant_ids)]  # withdrawn participants left out
    own_path = study.root / "participants.json"
    own: dict[str, Any] = json.loads(own_path.read_text(encoding="utf-8")) if own_path.exists() else {}
    sidecar: dict[str, Any] = {}
    for column in frame.columns:
        described = own.get(column) or _PARTICIPANT_COLUMNS.get(column)
        sidecar[column] = dict(described or {"Description": f"{column}: recorded with the participant "
                                                            "(no description in the study folder)"})
        levels = sidecar[column].get("Levels")
        if isinstance(levels, dict):  # a value the levels do not list is an error for the validator
            present = set(frame[column]) - {"", "n/a"}
            sidecar[column]["Levels"] = {**{v: levels[v] for v in sorted(present & set(levels))},
                                         **{v: f"{v} (as recorded)" for v in sorted(present - set(levels))}}
    frame = frame.replace("", "n/a")
    return frame.to_csv(sep="\t", index=False, lineterminator="\n"), sidecar


def _phenotype(study: Study, conditions: list[str]) -> tuple[str, dict[str, Any]]:
    """phenotype/ratings.tsv (one row per participant, raw values) and its sidecar."""
    q = study.protocol["questionnaire"]
    low, high = q["scale"]
    anchors = q.get("anchors", ["Very low", "Very high"])
    items = rating_items(study.protocol)
    texts = {str(i["key"]): str(i.get("text", i["key"])) for i in q["items"]}
    ratings = study.ratings
    wide = pd.DataFrame({"participant_id": study.participant_ids})
    sidecar: dict[str, Any] = {
        "MeasurementToolMetadata": {
            "Description": (f"NASA-TLX items and intuitiveness, rated on {low}..{high} ({anchors[0]} .. "
                            f"{anchors[1]}) after each condition; raw values as rated. Items marked inverted "
                            f"are higher-is-worse: the report scores them {low + high} - x. From the protocol's "
                            "[questionnaire] (sourcedata/tacnav/protocol.toml).")
        },
        "participant_id": {"Description": "pseudonymous participant ID"},
    }
    for item in items:
        for condition in conditions:
            column = f"{item.key}_{condition}"
            rows = ratings[(ratings["item"] == item.key) & (ratings["condition"] == condition)]
            values = dict(zip(rows["participant_id"], rows["value"], strict=True))
            wide[column] = [values.get(pid, "n/a") for pid in wide["participant_id"]]
            way = ("inverted: higher is worse" if item.inverted else "not inverted: higher is better")
            sidecar[column] = {
                "LongName": f"{item.label} ({condition})",
                "Description": f"{texts.get(item.key, item.label)} Rated after the {condition} condition, "
                               f"{low} = {anchors[0]}, {high} = {anchors[1]}; {way}.",
                "Minimum": low,
                "Maximum": high,
            }
    return wide.to_csv(sep="\t", index=False, lineterminator="\n"), sidecar


def _readme(study: Study, skipped: list[str]) -> str:
    banner = ("**SIMULATED DATA.** The participants of this dataset are simulated (`tacnav demo`): their behaviour "
              "and answers come from a synthetic model whose condition differences were put in. Nothing here is "
              "evidence about people or about the interfaces.\n\n" if study.simulated else "")
    lines = [
        f"# {study.description.get('name', study.root.name)}\n",
        banner,
        str(study.protocol["study"].get("description", "")) + "\n",
        "Exported from a Tac-Nav study folder by `tacnav export bids`. Each participant steered a Hello Robot "
        "Stretch 3 through the navigation task (start, narrow passage, table, pick up a bottle, return) once per "
        f"condition ({', '.join(study.conditions)}). Per run (`task-{TASK}_acq-<condition>`): the robot's "
        f"trajectory as motion data of tracking system `{TRACKSYS}` (pose in the room frame, measured and "
        "commanded velocities, one row per 20 Hz control tick) and the event log as `_events.tsv`. The ratings "
        "are in `phenotype/ratings.tsv`.\n",
        "`sourcedata/tacnav/` is the study folder as recorded: ROS 2 bags (MCAP) with odometry, commands, "
        "intents and tactile frames; calibration windows, trained models and reports; event logs; the protocol. "
        "`tacnav analyze sourcedata/tacnav` rebuilds the report from it.\n",
    ]
    if skipped:
        lines.append("Runs that did not finish are only in sourcedata: " + ", ".join(skipped) + ".\n")
    return "\n".join(line for line in lines if line)


def _copy_source(study: Study, out: Path) -> None:
    """The study folder byte for byte, without derivatives/ and without the withdrawn participants."""
    target = out / _SOURCE
    withdrawn = list(study.withdrawn["participant_id"])
    shutil.copytree(study.root, target, ignore=shutil.ignore_patterns("derivatives", *withdrawn))
    if withdrawn:  # their rows go too; the other rows stay as written
        lines = (study.root / "participants.tsv").read_text(encoding="utf-8").splitlines(keepends=True)
        kept = [line for line in lines if line.split("\t", 1)[0] not in withdrawn]
        (target / "participants.tsv").write_text("".join(kept), encoding="utf-8")


def export_bids(study_dir: str | Path, out_dir: str | Path) -> BidsExport:
    """Write the BIDS dataset of the study in ``study_dir`` into ``out_dir``.

    Raises
    ------
    FileExistsError
        If ``out_dir`` exists and is not empty (nothing is overwritten).
    StudyDataError
        If the study folder cannot be read.
    """
    study = load_study(study_dir)
    out = Path(out_dir)
    if out.exists() and any(out.iterdir()):
        raise FileExistsError(f"{str(out)!r} already exists and is not empty: choose a new folder for the export")
    if out.resolve().is_relative_to(study.root.resolve()):
        raise StudyDataError(f"{str(out)!r} is inside the study folder {str(study.root)!r}: export elsewhere")
    out.mkdir(parents=True, exist_ok=True)
    conditions = list(study.conditions)
    rate = float(study.protocol["study"].get("control_rate_hz", 20.0))
    task_description = str(study.protocol["study"].get("description", "")) or "Tac-Nav navigation task"
    recorded_by = str(study.description.get("tacnav_version", "unknown"))
    n_runs, skipped = 0, []
    kinds: set[str] = set()
    for pid in study.participant_ids:
        scans = []
        for condition in conditions:
            run = study.run(pid, condition)
            if run is None or not run.finished or run.trajectory is None or run.trajectory.empty:
                if run is not None:
                    skipped.append(f"{pid} {condition}")
                continue
            for name, text in run_files(run, rate_hz=rate, simulated=study.simulated, task_description=task_description,
                                        software_version=recorded_by).items():
                _write(out / pid / "motion" / name, text)
            kinds.update(str(e.get("kind")) for e in run.events)
            start = next((e for e in run.events if e.get("kind") == "trial_start"), run.events[0])
            scans.append((f"motion/{run_stems(pid, condition)[0]}_motion.tsv", start.get("t_wall", "n/a")))
            n_runs += 1
        if scans:
            _write(out / pid / f"{pid}_scans.tsv",
                   "filename\tacq_time\n" + "".join(f"{f}\t{t}\n" for f, t in scans))
    _write_json(out / "dataset_description.json", _description(study))
    _write(out / "README.md", _readme(study, skipped))
    tsv, sidecar = _participants(study)
    _write(out / "participants.tsv", tsv)
    _write_json(out / "participants.json", sidecar)
    tsv, sidecar = _phenotype(study, conditions)
    _write(out / "phenotype" / "ratings.tsv", tsv)
    _write_json(out / "phenotype" / "ratings.json", sidecar)
    _write_json(out / f"task-{TASK}_events.json", events_sidecar(kinds))
    _write_json(out / f"task-{TASK}_tracksys-{TRACKSYS}_channels.json", channels_sidecar())
    _copy_source(study, out)
    log.info("BIDS dataset of %s written to %s (%d runs)", study.root, out, n_runs)
    return BidsExport(out, study.simulated, len(study.participant_ids), n_runs, tuple(skipped),
                      tuple(study.withdrawn["participant_id"]))
