"""``irldc-experiment report``: the tables docs/RESULTS.md quotes, printed from the JSON summaries.

    irldc-experiment report --out out/paper            # every study found there, Markdown on stdout

Reads the ``<study>.json`` files a run wrote (never the CSVs, never a live
run), so the numbers a write-up quotes are the ones the run summarised:
mean ± std of the normalised score at fixed budgets, the share of runs that
reach teacher level (mean normalised ≥ 0.98, ALGORITHM.md §11), where the
mean first does, the median run's first budget there, and the eq. 15
critique-to-pair ratios where a study measures them.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

COLUMNS = (0, 20, 50, 100, 200, 300, 400, 600)


class ReportError(ValueError):
    """A summary file that cannot be read (names the file and the problem)."""


def _at(curve, budget):
    xs = np.asarray(curve["budgets"])
    i = max(int(np.searchsorted(xs, budget, side="right")) - 1, 0)
    return curve["mean"][i], curve["std"][i]


def _cell(mean, std):
    return f"{mean:.3f} ± {std:.3f}"


def _budget(x, top):
    return "not within %d" % top if x is None else f"{x:g}"


def curve_table(summary):
    """One row per curve: mean ± std at fixed budgets, and the teacher-level columns."""
    curves = summary["curves"]
    methods = list(dict.fromkeys(c["method"] for c in curves))
    points = list(dict.fromkeys(c["point"] for c in curves))
    top = max(c["budgets"][-1] for c in curves)
    cols = [b for b in COLUMNS if b <= top] + ([top] if top not in COLUMNS else [])
    unit = "extra pairs" if all(c["x"] == "extra_pairs" for c in curves) else "critiques"
    first = "method" if len(points) == 1 else "point" if len(methods) == 1 else "method at point"
    lines = [f"| {first} | " + " | ".join(map(str, cols)) + " | runs reaching 0.98 | mean ≥ 0.98 at | median run at |",
             "|---" * (len(cols) + 4) + "|"]
    for c in curves:
        label = c["method"] if first == "method" else c["point"] if first == "point" else f"{c['method']} at {c['point']}"
        if c["x"] == "extra_pairs" and unit == "critiques":
            label += " (x: extra optimal pairs)"
        cells = [_cell(*_at(c, b)) for b in cols]
        median = c["median_first_reach"]
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {c['runs_reaching_teacher_level']:.0%} | "
                     f"{_budget(c['teacher_level_at'], c['budgets'][-1])} | "
                     f"{'–' if median is None else f'{median:g}'} |")
    return lines


def ratio_table(rows):
    lines = ["| mean score | critiques | optimal pairs | ratio |", "|---|---|---|---|"]
    for r in rows:
        vals = [("–" if r[k] is None else f"{r[k]:.1f}") for k in ("critiques", "extra_pairs")]
        lines.append(f"| {r['level']:g} | {vals[0]} | {vals[1]} | "
                     f"{'–' if r['ratio'] is None else format(r['ratio'], '.2f')} |")
    return lines


def stage1_table(summary):
    pts = summary["points"]
    opts = sorted({p["optimality"] for p in pts})
    sizes = sorted({p["steps"] for p in pts})
    at = {(p["steps"], p["optimality"]): p for p in pts}
    lines = ["| steps | " + " | ".join(f"{o:.0%}" for o in opts) + " |", "|---" * (len(opts) + 1) + "|"]
    for n in sizes:
        cells = [_cell(at[n, o]["mean"], at[n, o]["std"]) if (n, o) in at else "" for o in opts]
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return lines


def study_report(path):
    path = Path(path)
    try:
        summary = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ReportError(f"{path}: cannot read: {getattr(exc, 'strerror', None) or exc}") from None
    if not isinstance(summary, dict) or "study" not in summary:
        raise ReportError(f"{path}: not a study summary (no 'study' key)")
    reps = summary.get("reps")
    head = [f"### {summary.get('figure', '-')}: {summary.get('title', summary['study'])}", "",
            f"`{summary.get('command', '?')}` — {reps} repetitions per method and point, "
            f"seed {summary.get('seed')}; normalised score (0 random policy, 1 teacher).", ""]
    if summary.get("methods_run"):      # a run of some arms (--method)
        head += ["Only these arms were run: " + ", ".join(summary["methods_run"]) + "."
                 + (f" Not summarised: {summary['findings_skipped']}." if summary.get("findings_skipped") else ""),
                 ""]
    if "points" in summary:
        body = stage1_table(summary)
    elif "curves" in summary:
        body = curve_table(summary)
    else:
        return head + ["(no table for this study's summary)"]
    findings = summary.get("findings") or {}
    ratios = findings.get("eq15_ratio")
    if ratios:
        body += ["", "Eq. 15: critiques over optimal pairs for the same mean score", ""] + ratio_table(ratios)
    return head + body


def report(out_dir, names=None):
    """Markdown for every ``<study>.json`` in ``out_dir`` (or only ``names``), in the registry's order."""
    from . import STUDIES
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise ReportError(f"{out_dir}: no such folder")
    wanted = list(names) if names else [n for n in STUDIES if (out_dir / f"{n}.json").is_file()]
    if not wanted:
        raise ReportError(f"{out_dir}: no study summaries (<study>.json) here")
    blocks = []
    for name in wanted:
        blocks.append("\n".join(study_report(out_dir / f"{name}.json")))
    return "\n\n".join(blocks) + "\n"
