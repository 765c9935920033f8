"""Render an :class:`analysis.report.Analysis` as one self-contained HTML page.

Figures are embedded as base64 PNG; no external files, fonts or scripts. The
first screen says whether the data is simulated or real, how many
participants there are and the protocol file's sha256 (and whether it matches
the one the study recorded).
"""

from __future__ import annotations

import base64
import html
import math
import platform
from collections import Counter
from collections.abc import Mapping, Sequence
from importlib import metadata
from typing import TYPE_CHECKING, Any

import pandas as pd

from analysis.plots import CONDITION_LABELS
from analysis.ratings import rating_items
from analysis.statistics import NOT_COMPUTABLE, FriedmanResult, WilcoxonResult, min_holm_p
from analysis.task_metrics import METRICS

if TYPE_CHECKING:
    from analysis.loading import Study
    from analysis.results import Analysis, FigureFile

__all__ = ["render_report"]

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0;color:#222;line-height:1.4}
main{max-width:1100px;margin:0 auto;padding:0 1.2em 3em}
.banner{padding:1em 1.2em;border-bottom:4px solid}.banner>div{max-width:1100px;margin:0 auto}
.banner.simulated{background:#fff3e0;border-color:#ef6c00}
.banner.real{background:#e8f5e9;border-color:#2e7d32}
.badge{display:inline-block;font-weight:700;font-size:1.3em;padding:.15em .6em;border-radius:.3em;color:#fff}
.simulated .badge{background:#ef6c00}.real .badge{background:#2e7d32}
.banner h1{margin:.3em 0 .4em;font-size:1.5em}
.facts{display:grid;grid-template-columns:max-content 1fr;gap:.2em 1em;margin:0}
.facts dt{font-weight:600}.facts dd{margin:0}
code{font-size:.9em;word-break:break-all}
.ok{color:#2e7d32;font-weight:600}.bad{color:#c62828;font-weight:700}
.caveat{border-left:4px solid #c62828;background:#fdecea;padding:.5em .8em;margin:.8em 0}
.notes{border-left:4px solid #ef6c00;background:#fff8e1;padding:.4em .8em}
table{border-collapse:collapse;margin:.5em 0 1em;font-size:.85em}
th,td{border:1px solid #ccc;padding:.2em .5em;text-align:right}
th{background:#f3f3f3}td:first-child,th:first-child{text-align:left}
table.tests td:last-child,table.tests th:last-child{text-align:left}
figure{margin:1em 0}figure img{max-width:100%;max-height:80vh;border:1px solid #ddd}
figcaption{font-size:.9em;color:#555}
details{margin:.5em 0 1em}pre{white-space:pre-wrap;margin:0}summary{cursor:pointer;font-weight:600}
.wide{overflow-x:auto}.wide table{font-size:.78em}.integrity td{text-align:left}
h2{border-bottom:1px solid #ddd;padding-bottom:.2em;margin-top:1.6em}
"""


def _e(value: object) -> str:
    return html.escape(str(value))


def _cond(condition: str) -> str:
    return CONDITION_LABELS.get(condition, condition)


def _num(value: object, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "\N{EN DASH}"
    if isinstance(value, float):
        text = f"{value:.{digits}f}"
        return text[1:] if text.startswith("-") and not text.strip("-0.") else text  # no "-0.00"
    return str(value)


def _p(value: float) -> str:
    if value is None or math.isnan(value):
        return "\N{EN DASH}"
    return f"{value:.4f}" if value >= 0.0001 else f"{value:.2e}"


def _table(frame: pd.DataFrame, classes: str | None = None) -> str:
    return str(frame.to_html(index=False, escape=True, na_rep="\N{EN DASH}", border=0, classes=classes))


def _figure(fig: FigureFile) -> str:
    data = base64.b64encode(fig.png).decode("ascii")
    files = ", ".join(p.name for p in fig.paths)
    return (f'<figure><img alt="{_e(fig.title)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{_e(fig.title)} (figures/{_e(files)})</figcaption></figure>")


def _mean_std(mean: float, std: float, n: int, digits: int = 2) -> str:
    """``"6.00 \N{PLUS-MINUS SIGN} 1.41 (n=2)"``; without an SD for one value, ``"no data"`` for none."""
    if n == 0:
        return "no data (n=0)"
    if n == 1:
        return f"{_num(mean, digits)} (n=1, no SD)"
    return f"{_num(mean, digits)} \N{PLUS-MINUS SIGN} {_num(std, digits)} (n={n})"


def _mean_std_table(
    summary: pd.DataFrame, row_key: str, row_label: Sequence[str], conditions: Sequence[str]
) -> pd.DataFrame:
    rows = []
    for key, label in zip(dict.fromkeys(summary[row_key]), row_label, strict=True):
        row = {"": label}
        for c in conditions:
            s = summary[(summary[row_key] == key) & (summary["condition"] == c)].iloc[0]
            row[_cond(c)] = _mean_std(s["mean"], s["std"], int(s["n"]))
        rows.append(row)
    return pd.DataFrame(rows)


def _with_notes(rows: list[dict[str, object]], results: Sequence[FriedmanResult | WilcoxonResult]) -> pd.DataFrame:
    """The rows, plus a ``note`` column saying why a test is not computable (when any is not)."""
    frame = pd.DataFrame(rows)
    if any(not r.computable for r in results):
        frame["note"] = [r.note for r in results]
    return frame


def _friedman_table(results: Sequence[FriedmanResult], labels: dict[str, str]) -> pd.DataFrame:
    return _with_notes([{
        "metric": labels.get(r.metric, r.metric), "n": r.n,
        "Friedman \N{GREEK SMALL LETTER CHI}\N{SUPERSCRIPT TWO}": _num(r.statistic, 3), "df": r.df,
        "p (\N{GREEK SMALL LETTER CHI}\N{SUPERSCRIPT TWO})": _p(r.p_asymptotic),
        "p (exact)": _p(r.p_exact) + ("" if r.p_method in ("exact", "none") else " (Monte Carlo)"),
        "Kendall's W": _num(r.kendall_w, 3),
    } for r in results], results)


def _wilcoxon_table(results: Sequence[WilcoxonResult], labels: dict[str, str]) -> pd.DataFrame:
    return _with_notes([{
        "metric": labels.get(r.metric, r.metric), "pair (a vs b)": f"{_cond(r.a)} vs {_cond(r.b)}",
        "n (non-zero)": f"{r.n} ({r.n_nonzero})", "W": _num(r.statistic, 1),
        "p (exact)": _p(r.p_exact), "p (Holm)": _p(r.p_holm),
        "rank-biserial r": _num(r.rank_biserial, 3), "median a \N{MINUS SIGN} b": _num(r.median_difference),
    } for r in results], results)


def _tests_table(results: Sequence[FriedmanResult] | Sequence[WilcoxonResult], table: pd.DataFrame, what: str) -> str:
    """The table of a family of tests; when none is computable, say why in one line and fold the table."""
    classes = "tests" if "note" in table else None  # the note column reads left-aligned
    if not results or any(r.computable for r in results):
        return _table(table, classes)
    reasons = Counter(r.note.removeprefix(NOT_COMPUTABLE) for r in results)
    why = "; ".join(f"{count} of {len(results)}: {_e(reason)}" for reason, count in reasons.items())
    return (f'<p class="notes"><strong>No {what} can be computed</strong>: {why}. The descriptive statistics '
            f"above and the per-participant values below are all there is to read.</p>"
            f"<details><summary>The {what} table (every row not computable)</summary>"
            f"{_table(table, classes)}</details>")


def _participants(n: int) -> str:
    return f"{n} participant" if n == 1 else f"{n} participants"


def _n_needed(pairs: int, alpha: float = 0.05) -> int:
    """Fewest participants for which some Holm-adjusted Wilcoxon p can be below ``alpha``."""
    n = 1
    while min_holm_p(n, pairs) >= alpha:
        n += 1
    return n


def _caveat(result: Analysis) -> str:
    n = result.n_complete
    k = len(result.conditions)
    pairs = k * (k - 1) // 2
    floor = result.min_holm_p
    if n < 2:
        who = "no participant" if n == 0 else "only 1 participant"
        return (f'<p class="caveat"><strong>{who.capitalize()} has complete within-subject data</strong> (ratings '
                f"in all {k} conditions): no within-subject test can be computed, and this report shows "
                f"descriptive statistics only. At least {_n_needed(pairs)} participants (with no tied pairs) are "
                f"needed for any pairwise Wilcoxon test to reach p &lt; 0.05 after Holm's correction over "
                f"{pairs} pairs.</p>")
    if floor > 0.05:
        verdict = (f"<strong>no pairwise Wilcoxon test can reach p &lt; 0.05 after Holm's correction over "
                   f"{pairs} pairs</strong>: the smallest p any pair can have is 2 / 2<sup>{n}</sup> = "
                   f"{_p(2 / 2**n)}, which Holm multiplies by {pairs}, giving {_p(floor)}. A pairwise difference "
                   f"that is not significant here says nothing about whether the conditions differ; "
                   f"at least {_n_needed(pairs)} participants (with no tied pairs) are needed for any pair "
                   f"to reach 0.05.")
    else:
        verdict = (f"the smallest Holm-adjusted p any pair can reach is {pairs} \N{MULTIPLICATION SIGN} "
                   f"2 / 2<sup>{n}</sup> = {_p(floor)}, so significance at 0.05 is possible.")
    return (f'<p class="caveat">With <strong>n = {n}</strong> participants (complete within-subject data), '
            f"{verdict} Tied pairs (zero differences) are dropped, which raises the smallest reachable p further.</p>")


def _section_caveat(result: Analysis, wilcoxons: Sequence[WilcoxonResult]) -> str:
    """The caveat beside a block of tests, unless none of its pairwise tests is computable (said there)."""
    return _caveat(result) if any(r.computable for r in wilcoxons) else ""


def _withdrawn_note(study: Study, analysed: int) -> str:
    """ "in participants.tsv", or how many of them are analysed when some withdrew."""
    n = len(study.withdrawn)
    return f"analysed of {analysed + n} in participants.tsv ({n} withdrawn, left out)" if n else "in participants.tsv"


def _first_screen(result: Analysis) -> str:
    study = result.study
    d = study.description
    kind = "simulated" if study.simulated else "real"
    badge = "SIMULATED DATA" if study.simulated else "REAL DATA"
    n = len(study.participant_ids)
    finished = sum(r.finished for r in study.runs)
    expected = n * len(result.conditions)
    if study.protocol_hash_matches:
        hash_line = (f"<code>{_e(study.protocol_sha256)}</code> <span class=\"ok\">\N{CHECK MARK} matches "
                     f"dataset_description.json</span>")
    else:
        hash_line = (f"<code>{_e(study.protocol_sha256)}</code> (protocol.toml) <span class=\"bad\">\N{BALLOT X} "
                     f"MISMATCH: dataset_description.json records <code>{_e(study.recorded_sha256)}</code>"
                     f"</span>")
    mixed = ""
    flags = {bool(d.get("simulated", False))} | set(study.participants["simulated"]) | set(study.ratings["simulated"])
    if len(flags) > 1:
        mixed = ' <span class="bad">(mixed: some files say simulated, others real)</span>'
    if study.dry_run_ids:
        mixed += (f' <span class="bad">DRY RUN: {len(study.dry_run_ids)} participant(s) '
                  f"({_e(', '.join(study.dry_run_ids))}) from tacnav session --dry-run</span>")
    facts = [
        ("Data", ("simulated: produced by the simulated participant and robot, not by people" if study.simulated
                  else "real: recorded from participants") + mixed),
        ("Participants", f"<strong>{n}</strong> {_withdrawn_note(study, n)}; "
                         f"{result.n_complete} rated all {len(result.conditions)} conditions; "
                         f"{finished} of {expected} runs complete"),
        ("Conditions", ", ".join(_e(_cond(c)) for c in result.conditions)),
        ("Protocol sha256", hash_line),
        ("Protocol file", _e(d.get("protocol_file", "?"))),
        ("Study", f"{_e(d.get('name', study.root.name))}, created {_e(d.get('created_wall', '?'))}, "
                  f"tacnav {_e(d.get('tacnav_version', '?'))}"),
        ("Report", f"generated {_e(result.generated)} from <code>{_e(study.root)}</code>"),
    ]
    rows = "".join(f"<dt>{k}</dt><dd>{v}</dd>" for k, v in facts)
    integrity = _integrity(result)
    notes = ""
    if study.notes:
        notes = '<div class="notes"><strong>Notes on the data:</strong><ul>' + "".join(
            f"<li>{_e(n)}</li>" for n in study.notes) + "</ul></div>"
    return (f'<header class="banner {kind}"><div><span class="badge">{badge}</span>'
            f"<h1>Tac-Nav study report</h1><dl class=\"facts\">{rows}</dl>{integrity}</div></header><main>{notes}"
            f"{_caveat(result)}")


def _integrity(result: Analysis) -> str:
    """The data-integrity facts per participant (tables/data_integrity.csv), on the first screen."""
    table = result.tables.get("data_integrity")
    if table is None or table.empty:
        return ""
    shown = table.rename(columns={
        "participant_id": "participant", "data": "data", "simulated_parts": "simulated parts",
        "preflight": "preflight", "faults": "faults", "estops": "e-stops", "resumes": "resumes",
        "restarted": "restarted conditions",
    })
    return ('<h2 class="integrity">Data integrity per participant</h2><div class="wide integrity">'
            f"{_table(shown)}</div>")


def _ratings_per_participant(result: Analysis, items: Sequence[Any], weighted: pd.DataFrame | None) -> pd.DataFrame:
    """One row per participant and condition: each raw rating (-> inverted score), the raw and weighted TLX."""
    scored = result.tables["ratings_per_participant"].set_index(["participant_id", "condition", "item"])
    tlx = result.tables["raw_tlx_per_participant"].set_index(["participant_id", "condition"])["raw_tlx"]
    rows = []
    for pid in result.study.participant_ids:
        for c in result.conditions:
            if (pid, c) not in tlx.index:
                continue
            row = {"participant": pid, "condition": _cond(c)}
            for i in items:
                key = (pid, c, i.key)
                if key not in scored.index:
                    row[i.display] = "\N{EN DASH}"
                elif i.inverted:
                    arrow = "\N{NO-BREAK SPACE}\N{RIGHTWARDS ARROW}\N{NO-BREAK SPACE}"  # "60 -> 40" on one line
                    row[i.display] = f"{scored.loc[key, 'value']}{arrow}{scored.loc[key, 'score']:.0f}"
                else:
                    row[i.display] = f"{scored.loc[key, 'value']}"
            row["raw TLX"] = _num(tlx[(pid, c)])
            if weighted is not None:
                row["weighted TLX"] = _num(weighted["weighted_tlx"].get((pid, c)))
            rows.append(row)
    return pd.DataFrame(rows)


def _ratings_section(result: Analysis, figures: dict[str, FigureFile]) -> str:
    study = result.study
    items = rating_items(study.protocol)
    labels = {i.key: i.display for i in items} | {
        "raw_tlx": "Raw TLX (workload, lower = less load)",
        "weighted_tlx": "Weighted TLX (workload, lower = less load)",
    }
    low, high = study.protocol["questionnaire"]["scale"]
    summary = _mean_std_table(result.tables["ratings_summary"], "item", [i.display for i in items], result.conditions)
    weighted_table = result.tables.get("weighted_tlx_per_participant")
    weighted = None if weighted_table is None else weighted_table.set_index(["participant_id", "condition"])
    per = _ratings_per_participant(result, items, weighted)
    inverted = ", ".join(i.label for i in items if i.inverted)
    return (
        "<h2>Questionnaire ratings</h2>"
        + (_figure(figures["ratings"]) if "ratings" in figures else "")
        + ("<p>The bars are the paper's Fig. 5 (right). Below, every participant's own scores: with a handful "
           "of participants a mean can hide that they disagree.</p>" + _figure(figures["ratings_participants"])
           if "ratings_participants" in figures else "")
        + f"<p>Scores are oriented so that higher is better: items marked \N{DAGGER} ({_e(inverted)}) are "
          f"inverted as {low + high} \N{MINUS SIGN} x on the {low}..{high} scale (which items, from the protocol's "
          "<code>[questionnaire]</code>). Mean \N{PLUS-MINUS SIGN} sample standard deviation (n \N{MINUS SIGN} 1).</p>"
        + _table(summary)
        + "<h3>Within-subject tests</h3><p>Friedman test per metric (tie-corrected \N{GREEK SMALL LETTER CHI}"
          "\N{SUPERSCRIPT TWO}; exact p from all within-participant relabellings), Kendall's W.</p>"
        + _tests_table(result.friedman["ratings"], _friedman_table(result.friedman["ratings"], labels),
                       "Friedman test")
        + _section_caveat(result, result.wilcoxon["ratings"])
        + "<p>Pairwise Wilcoxon signed-rank tests (exact p from all sign flips; zero differences dropped), "
          "Holm-corrected within each metric; matched-pairs rank-biserial correlation (positive: a scores higher).</p>"
        + _tests_table(result.wilcoxon["ratings"], _wilcoxon_table(result.wilcoxon["ratings"], labels),
                       "Wilcoxon test")
        + "<h3>Per participant</h3><p>Raw rating as given; for \N{DAGGER} items raw \N{RIGHTWARDS ARROW} "
          f"inverted score. {_tlx_note(study.protocol, weighted is not None)}</p>"
        + _table(per)
        + (_weights_table(weighted_table) if weighted_table is not None else "")
        + "<p>Tables: tables/ratings_per_participant.csv, ratings_summary.csv, raw_tlx_per_participant.csv, "
        + ("weighted_tlx_per_participant.csv, " if weighted is not None else "")
        + "ratings_friedman.csv, ratings_wilcoxon.csv.</p>"
    )


def _tlx_note(protocol: Mapping[str, Any], weighted: bool) -> str:
    from analysis.tlx import tlx_items

    subscales = tlx_items(protocol)
    low, high = protocol["questionnaire"]["scale"]
    inverted = {i["key"]: bool(i.get("inverted", False)) for i in protocol["questionnaire"]["items"]}
    reversed_ = [k for k in subscales if not inverted.get(k, False)]
    text = (f"Raw TLX = mean of the {len(subscales)} TLX subscales ({_e(', '.join(subscales))}) as workload "
            "(higher = more load)")
    if reversed_:
        text += (f"; {_e(', '.join(reversed_))} (worded so that higher is better) enters as "
                 f"{low + high} \N{MINUS SIGN} x")
    text += "."
    if weighted:
        text += (" Weighted TLX = \N{GREEK CAPITAL LETTER SIGMA} w<sub>i</sub> x<sub>i</sub> / "
                 "\N{GREEK CAPITAL LETTER SIGMA} w<sub>i</sub>, w<sub>i</sub> = how often the participant "
                 "picked that subscale in the "
                 f"{len(subscales) * (len(subscales) - 1) // 2} pairwise comparisons after rating the condition.")
    return text


def _weights_table(weighted: pd.DataFrame) -> str:
    frame = weighted.copy()
    frame["condition"] = frame["condition"].map(_cond)
    frame["weighted_tlx"] = frame["weighted_tlx"].map(_num)
    frame = frame.rename(columns=lambda c: c.removeprefix("w_") if c.startswith("w_") else c)
    return ("<details><summary>TLX weights per participant and condition (times each subscale was picked)"
            "</summary>" + _table(frame.rename(columns={"participant_id": "participant"})) + "</details>")


def _task_section(result: Analysis, figures: dict[str, FigureFile]) -> str:
    summary = result.tables["task_metrics_summary"]
    labels = {k: f"{m.label} ({m.unit})" for k, m in METRICS.items()}
    table = _mean_std_table(summary, "metric", list(labels.values()), result.conditions)
    runs = result.tables["task_metrics_per_run"].copy()
    runs["condition"] = runs["condition"].map(_cond)
    runs["source"] = ["bag" if str(v).endswith(("_bag", "_bag-recovered")) else "csv" for v in runs["source"]]
    for col in runs.columns:
        if runs[col].dtype.kind == "f":
            digits = 3 if col == "min_clearance_m" else 2
            runs[col] = runs[col].map(lambda v, digits=digits: _num(v, digits))
    short = {k: f"{m.label} ({m.unit})" for k, m in METRICS.items()} | {
        "participant_id": "participant", "end_reason": "end", "n_collision_events": "collisions logged",
        "n_near_miss_events": "near misses logged"}
    runs = runs.rename(columns=short)
    return (
        "<h2>Task metrics</h2>"
        "<p>From each run's bag (<code>/odom</code>, <code>/stretch/cmd_vel</code>) and event log; collisions and "
        "near misses from the room model (footprint clearance at every odometry pose). Definitions: docs/analysis.md. "
        "Mean \N{PLUS-MINUS SIGN} standard deviation over the runs that finished.</p>"
        + _table(table)
        + (_figure(figures["task_metrics"]) if "task_metrics" in figures else "")
        + "<h3>Within-subject tests</h3>"
        + _tests_table(result.friedman["task"], _friedman_table(result.friedman["task"], labels), "Friedman test")
        + _section_caveat(result, result.wilcoxon["task"])
        + _tests_table(result.wilcoxon["task"], _wilcoxon_table(result.wilcoxon["task"], labels), "Wilcoxon test")
        + "<h3>Trajectories</h3>"
        + (_figure(figures["trajectories"]) if "trajectories" in figures else "")
        + "<details open><summary>Per run (tables/task_metrics_per_run.csv; source: bag, or the trajectory "
          "CSV when the bag was unreadable)</summary><div class=\"wide\">" + _table(runs) + "</div></details>"
    )


def _order_section(result: Analysis) -> str:
    """Order (position) effects: the metrics by run position, the Friedman test, the design's balance."""
    from analysis.order_effects import position_label

    items = {i.key: i.display for i in rating_items(result.study.protocol)}
    labels = items | {"raw_tlx": "Raw TLX", "weighted_tlx": "Weighted TLX"} | {
        k: f"{m.label} ({m.unit})" for k, m in METRICS.items()}
    summary = result.tables["position_summary"]
    k = len(result.conditions)
    rows = []
    for metric in dict.fromkeys(summary["metric"]):
        row = {"metric": labels.get(metric, metric)}
        for pos in range(1, k + 1):
            s = summary[(summary["metric"] == metric) & (summary["position"] == pos)].iloc[0]
            row[position_label(pos)] = f"{_num(s['mean'])} \N{PLUS-MINUS SIGN} {_num(s['std'])}"
        rows.append(row)
    balance = result.tables["position_balance"].copy()
    balance["condition"] = balance["condition"].map(_cond)
    counts = balance.drop(columns="condition").to_numpy()
    balanced = bool(counts.size) and counts.min() == counts.max()
    verdict = ("Every condition ran equally often in every position, so a position effect adds variance but "
               "does not bias the comparison of conditions." if balanced else
               "<strong>The design is not balanced</strong> (the number of participants is not a multiple of the "
               "Latin square's rows, or some withdrew): a position effect can bias the comparison of conditions.")
    return (
        "<h2>Order (position) effects</h2>"
        "<p>The same metrics grouped by the run position instead of the condition (1st, 2nd, 3rd run of each "
        "participant, from <code>participants.tsv</code> condition_order), with the within-subject Friedman test "
        "across positions: learning or fatigue over the session, whatever the interface. " + verdict + "</p>"
        + _table(balance.rename(columns={"condition": "runs per position"}))
        + _table(pd.DataFrame(rows))
        + _table(_friedman_table(result.position_friedman, labels))
        + "<p>Tables: tables/position_summary.csv, position_friedman.csv, position_balance.csv.</p>"
    )


def _timelines_section(result: Analysis, figures: dict[str, FigureFile]) -> str:
    shots = [f for name, f in figures.items() if name.startswith("timelines/")]
    if not shots:
        return ""
    body = "".join(f"<details><summary>{_e(f.name.removeprefix('timelines/'))}</summary>{_figure(f)}</details>"
                   for f in shots)
    return (
        f"<h2>Per-run timelines</h2><details><summary>One figure per participant ({len(shots)}): speed, intents, "
        "phases, e-stops and faults over time</summary><p>Each run in the participant's run order, two panels: "
        "linear speed (m/s) and yaw rate (rad/s), commanded (what left the safety gate, blue) and measured "
        "(odometry, orange). Along the top of the speed panel the emitted intents (tactile: coloured spans, turn "
        "left blue, turn right orange, speed up green, stop vermilion; voice: a tick per recognised command); "
        "phases dashed grey, e-stops and other safety stops red, faults dotted black. From each run's "
        f"trajectory table and event log (figures/timelines/).</p>{body}</details>"
    )


def _paper_reference(method: str) -> str:
    from analysis.evaluation import PAPER_TABLE_I

    ref = PAPER_TABLE_I.get("real-world", {}).get(method)
    return "" if ref is None else f"; the paper reports {ref[0]:.4f} \N{PLUS-MINUS SIGN} {ref[1]:.4f}"


def _excluded(excluded: dict[str, str]) -> str:
    if not excluded:
        return ""
    items = "".join(f"<li>{_e(pid)}: {_e(reason)}</li>" for pid, reason in excluded.items())
    return (f'<div class="notes"><strong>Not evaluated offline</strong> (their calibration windows):'
            f"<ul>{items}</ul></div>")


def _classification_section(result: Analysis, figures: dict[str, FigureFile]) -> str:
    c = result.classification
    if c is None:
        return "<h2>Intent classification</h2><p>No calibration reports in this study.</p>"
    per = c.per_participant.copy()
    extra = ""
    if "calibration_accuracy" in per:
        cv = per["calibration_accuracy"].dropna()
        if cv.size:
            protocol = result.study.protocol
            split = protocol.get("calibration", {}).get("split", "nested-cv")
            if protocol.get("conditions", {}).get("tactile", {}).get("model") == "responsive":
                how = "by grouped cross-validation of the responsive model's hold classifier (split not used)"
            elif split == "paper":
                how = "on the 20 % of windows held out of the paper's 80/20 split"
            else:
                how = "by cross-validation of the whole training"
            spread = float(cv.std(ddof=1)) if cv.size > 1 else float("nan")
            extra = (f" At calibration time the study measured "
                     f"{_mean_std(float(cv.mean()), spread, int(cv.size), 4)} "
                     f"{how} (calibration_accuracy, from the calibration reports).")
        per["calibration_accuracy"] = per["calibration_accuracy"].map(lambda v: _num(float(v), 4))
    per["accuracy"] = per["accuracy"].map(lambda v: f"{v:.4f}")
    return (
        "<h2>Intent classification</h2>"
        f"<p>{_e(c.method)} accuracy per participant (source: {_e(c.source)}): mean "
        f"<strong>{_mean_std(c.mean_accuracy, c.std_accuracy, len(per), 4)}</strong> over "
        f"{_participants(len(per))} (the real-world row of the paper's Table I when the data is real"
        f"{_paper_reference(c.method)}).{extra}</p>"
        + _table(per)
        + _excluded(c.excluded)
        + (_figure(figures["confusion"]) if "confusion" in figures else "")
        + "<p>Tables: tables/classification_per_participant.csv, classification_confusion.csv.</p>"
    )


def _interviews(result: Analysis) -> str:
    notes = result.study.interviews
    if not notes:
        return ""
    items = "".join(f"<dt>{_e(pid)}</dt><dd><pre>{_e(text.strip())}</pre></dd>" for pid, text in notes.items())
    return ("<h2>Interview notes</h2><details><summary>The experimenter's notes per participant "
            f"(sub-&lt;ID&gt;_interview.txt, {len(notes)} file{'' if len(notes) == 1 else 's'})</summary>"
            f"<dl>{items}</dl></details>")


def _provenance(result: Analysis) -> str:
    versions = []
    for pkg in ("tacnav", "numpy", "scipy", "pandas", "pingouin", "matplotlib", "rosbags"):
        try:
            versions.append(f"{pkg} {metadata.version(pkg)}")
        except metadata.PackageNotFoundError:
            continue
    files = ", ".join(f"tables/{name}.csv" for name in result.tables)
    return (
        "<h2>Provenance</h2>"
        f"<p>Read only from <code>{_e(result.study.root)}</code>: dataset_description.json, protocol.toml, "
        "participants.tsv, each condition's events JSONL, bag and trajectory CSV, ratings TSV (and TLX comparisons), "
        "and the "
        "calibration reports.</p>"
        f"<p>Tables written: {_e(files)}.</p>"
        f"<p>Python {_e(platform.python_version())}; {_e(', '.join(versions))}.</p>"
    )


def render_report(result: Analysis, figures: Sequence[FigureFile]) -> str:
    """The whole report as an HTML string."""
    by_name = {f.name: f for f in figures}
    body = (
        _first_screen(result)
        + _ratings_section(result, by_name)
        + _task_section(result, by_name)
        + _order_section(result)
        + _classification_section(result, by_name)
        + _timelines_section(result, by_name)
        + _interviews(result)
        + _provenance(result)
        + "</main>"
    )
    kind = "simulated" if result.study.simulated else "real"
    return (f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width,initial-scale=1\">"
            f"<title>Tac-Nav report ({kind}, n={len(result.study.participant_ids)})</title>"
            f"<style>{_CSS}</style></head><body>{body}</body></html>\n")
