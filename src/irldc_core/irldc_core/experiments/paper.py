"""The simulated-navigation study of the paper (§5.1, Table 2; ALGORITHM.md §11) as data.

One :class:`GridStudy` per figure, registered under its sub-command name.
Methods (ALGORITHM.md §9): IRLDC, its ablations (no enhancement; no learner
experience), policy combination, demonstration filtering and standard MLIRL
with extra optimal demonstrations.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Callable, Optional, Tuple

import numpy as np

from ..points import ALL_A, ALL_B, parse_point
from . import plots
from .grid import GridTask, grid_context, run_grid_task
from .registry import Study, register
from .summary import MissingArm, area, below_everywhere, crossing_ratio, curve_summaries, find, mean_at

IRLDC = "IRLDC"
NO_ENHANCE = "IRLDC without enhancement"
NO_EXPERIENCE = "IRLDC without learner experience"
POLICY_COMBINATION = "policy combination"
FILTERING = "demonstration filtering"
MLIRL_EXTRA = "MLIRL + extra optimal demos"
PLAIN_FIT = "IRLDC, plain warm-started fit"
PAPER_WEIGHT = "IRLDC, demonstrations weighted as critiqued steps"   # the paper's weighting: demo_weight 1
RESTART_ALWAYS = "IRLDC, restarts at every fit"    # the default restarts only a fit that contradicts a critique
ACTIVE = "IRLDC, active critiques"
ESTIMATED = "IRLDC, ε estimated"     # the default learner: the teacher's feedback error estimated (issue 28)
KNOWN = "IRLDC, ε known"             # the oracle: the learner assumes the teacher's true ε


@dataclass(frozen=True)
class Arm:
    method: str             # label in CSV and figures
    kind: str               # see GridTask.kind
    options: tuple = ()     # sorted (name, value) pairs


def arm(method, kind, **options):
    return Arm(method, kind, tuple(sorted(options.items())))


# The IRLDC configuration of every study (see docs/RESULTS.md, "Setup").
IRLDC_OPTIONS = {"batch": 10, "batch_mode": "steps", "beta": 5.0}


def irldc(method=IRLDC, **options):
    return arm(method, "irldc", **{**IRLDC_OPTIONS, **options})


COMPARISON_ARMS = (
    irldc(),
    # the ablation of the core's restarted fits: every update only from the last θ (RESULTS.md, "levers")
    irldc(PLAIN_FIT, restarts=0),
    # the ablation of the demonstration weight (irldc_core.feedback.DEMO_WEIGHT): §5 as the paper weights it
    irldc(PAPER_WEIGHT, demo_weight=1.0),
    irldc(NO_ENHANCE, enhance=False),
    irldc(NO_EXPERIENCE, use_experience=False),
    arm(POLICY_COMBINATION, "policy_combination", batch=10, consistency=0.95),
    arm(FILTERING, "filtering", batch=10),
    arm(MLIRL_EXTRA, "mlirl_extra"),
)


# Active critiques (irldc_core.active, issue 15): the same learner acting where a critique teaches most.
ACTIVE_ARM = irldc(ACTIVE, exploration="active")
# ... asking only where the critique is worth 0.1 bit (budget mode, irldc_core.active.worth_asking).
ASK_THRESHOLD_BITS = 0.1
ASKING_ARM = irldc(f"IRLDC, active, asking ≥ {ASK_THRESHOLD_BITS} bit", exploration="active",
                   ask_threshold=ASK_THRESHOLD_BITS)


# A teacher who slips (issue 28): the simulated teacher flips critiques with probability ε, which the
# default learner does not know (irldc_core.feedback, "ε estimated"); the oracle is told it.
UNKNOWN_ERRORS = (0.0, 0.05, 0.1, 0.2, 0.3)


def error_label(method, epsilon):
    return f"{method}, true ε = {epsilon:g}"


# The oracle of each ε replays the default arm's interaction streams (option "stream", grid.interaction_seed): the
# same teacher answers and exploration draws, so the two arms are paired (issue 28: unpaired, the arms' own streams
# differed by more than the estimate did).
UNKNOWN_ERROR_ARMS = tuple(irldc(error_label(ESTIMATED, e), epsilon=e) for e in UNKNOWN_ERRORS) + tuple(
    irldc(error_label(KNOWN, e), epsilon=e, epsilon_mode="known", stream=error_label(ESTIMATED, e))
    for e in UNKNOWN_ERRORS)


def point(name):
    """``(label, steps, optimality)`` from ``A5``/``B2``/``C`` or ``"<steps>@<percent>"``."""
    m = re.fullmatch(r"(\d+)@(\d+)", name)
    if m:
        return name, int(m.group(1)), int(m.group(2)) / 100.0
    p = parse_point(name)
    return p.name, p.steps, p.optimality


@dataclass(frozen=True)
class GridStudy:
    name: str
    title: str
    figure: str
    arms: Tuple[Arm, ...]
    points: Tuple[str, ...]
    budget: int                     # critiques (or extra pairs) at the end of the curve; 0 = stage 1
    step: int = 10
    findings: Optional[Callable] = None
    plot: Optional[Callable] = None
    error_model: str = "habitual"
    notes: str = ""
    in_all: bool = True

    def budgets(self, max_budget=None):
        top = self.budget if max_budget is None else min(self.budget, max_budget)
        return tuple(range(0, top + 1, self.step)) if top > 0 else (0,)

    def tasks(self, reps, seed, max_budget=None):
        budgets = self.budgets(max_budget)
        out = []
        for a in self.arms:
            for name in self.points:
                label, steps, optimality = point(name)
                for rep in range(reps):
                    out.append(GridTask(self.name, a.method, a.kind, label, steps, optimality, rep, seed,
                                        budgets, a.options, error_model=self.error_model))
        return out

    def summarise(self, rows):
        world = grid_context("grid_10x10")
        curves = curve_summaries(rows)
        out = {"study": self.name, "title": self.title, "figure": self.figure, "notes": self.notes,
               "baselines": {"teacher": world.scorer.baselines.teacher, "random": world.scorer.baselines.random},
               "methods": {a.method: dict(a.options, kind=a.kind) for a in self.arms},
               "error_model": self.error_model, "curves": curves}
        if self.findings is not None:
            left_out = [a.method for a in self.arms if a.method not in {c["method"] for c in curves}]
            try:
                out["findings"] = self.findings(curves)
            except MissingArm as exc:
                if not left_out:            # a full run: an arm the findings name is a bug, not a choice
                    raise
                out["findings_skipped"] = (f"the claims need an arm this run left out ({exc}; left out: "
                                           + ", ".join(repr(m) for m in left_out) + ")")
        return out

    def draw(self, rows, summary, out_dir):
        stem = Path(out_dir) / self.name
        if self.plot is not None:
            return self.plot(self, summary, stem)
        return plots.curves_figure(stem, summary["curves"], title=f"{self.figure}: {self.title}",
                                   baselines=summary["baselines"])

    def study(self):
        return Study(self.name, self.title, self.figure, self.tasks, run_grid_task, self.summarise, self.draw,
                     in_all=self.in_all)


# --- findings, one per claim of ALGORITHM.md §11 ---------------------------------------------

def _reach(c):
    return {"teacher_level_at": c["teacher_level_at"], "runs_reaching": c["runs_reaching_teacher_level"],
            "median_first_reach": c["median_first_reach"], "final_mean": c["final_mean"],
            "final_std": c["final_std"], "repetitions": c["repetitions"]}


def comparison_findings(curves, point_name):
    ir, pc = find(curves, IRLDC), find(curves, POLICY_COMBINATION)
    out = {
        "stage1_mean": ir["start_mean"], "stage1_std": ir["start_std"],
        "methods": {c["method"]: _reach(c) for c in curves},
        "policy_combination_not_below_irldc_at": below_everywhere(pc, ir),
        "area": {c["method"]: area(c) for c in curves},
    }
    if point_name == "B2":
        out["eq15_ratio"] = crossing_ratio(ir, find(curves, MLIRL_EXTRA), (0.8, 0.85, 0.9, 0.95, 0.98))
    return out


def nonoptimal_findings(curves):
    c = find(curves, IRLDC, "C")
    budgets = [0, 50, 100, 200, c["budgets"][-1]]
    return {
        "mean_at": {k["point"]: {str(b): mean_at(k, b) for b in budgets} for k in curves},
        "reach": {k["point"]: _reach(k) for k in curves},
        # claim 3: points whose mean is below critiques-alone (C) at every budget > 0
        "below_feedback_only_everywhere": [k["point"] for k in curves
                                           if k["point"] != "C" and not below_everywhere(k, c)],
        "area": {k["point"]: area(k) for k in curves},
    }


def sparse_findings(curves):
    return {"reach": {k["point"]: _reach(k) for k in curves}, "area": {k["point"]: area(k) for k in curves}}


def feedback_only_findings(curves):
    # eq. 15 from scratch: critiques alone (IRLDC) against optimal pairs alone (MLIRL)
    out = {"eq15_ratio": crossing_ratio(find(curves, IRLDC), find(curves, MLIRL_EXTRA),
                                        (0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.98))}
    for k in curves:
        xs, m = np.asarray(k["budgets"]), np.asarray(k["mean"])
        # the gain of the mean curve over each third of the budget range ("slowly at first")
        edges = np.searchsorted(xs, np.linspace(0, xs[-1], 4))
        gains = [float(m[min(b, len(m) - 1)] - m[a]) for a, b in zip(edges[:-1], edges[1:])]
        out[k["method"]] = dict(_reach(k), gain_per_third=gains,
                                mean_at={str(b): mean_at(k, b) for b in (0, 50, 100, 200, 300, int(xs[-1]))})
    return out


def exploration_findings(curves):
    return {"methods": {k["method"]: dict(_reach(k), area=area(k)) for k in curves},
            "order_by_area": [k["method"] for k in sorted(curves, key=area)]}


def unknown_error_findings(curves):
    """Per true ε: where each arm's mean reaches teacher level, and the estimated arm's critiques to
    teacher level over the oracle's (issue 28's target: ≤ 1.25 at every ε ≤ 0.2)."""
    out = {}
    for e in UNKNOWN_ERRORS:
        est, known = find(curves, error_label(ESTIMATED, e)), find(curves, error_label(KNOWN, e))
        a, b = est["teacher_level_at"], known["teacher_level_at"]
        out[f"{e:g}"] = {"estimated": dict(_reach(est), area=area(est)), "known": dict(_reach(known), area=area(known)),
                         "ratio": (a / b if a is not None and b else None)}
    return {"by_error": out}


def error_findings(curves):
    out = {}
    for k in curves:
        m = np.asarray(k["mean"])
        out[k["method"]] = dict(_reach(k), area=area(k), rise=float(m[-1] - m[0]),
                                mean_at={str(b): mean_at(k, b) for b in (0, 50, 100, 200, int(k["budgets"][-1]))})
    return {"methods": out}


# --- figures beyond the default --------------------------------------------------------------

def _point_colors(curves):
    import matplotlib.pyplot as plt
    cmap = plt.get_cmap("viridis")
    colors = []
    for c in curves:
        _, steps, o = point(c["point"])
        colors.append("black" if steps == 0 else cmap(o if o < 1.0 else steps / 110.0))
    return colors


def plot_by_point(study, summary, stem):
    curves = summary["curves"]
    labels = []
    for c in curves:
        _, steps, o = point(c["point"])
        labels.append("C (no demonstrations)" if steps == 0 else f"{c['point']} ({steps} steps, {o:.0%})")
    return plots.curves_figure(stem, curves, title=f"{study.figure}: {study.title}", baselines=summary["baselines"],
                               labels=labels, colors=_point_colors(curves))


def plot_sparse(study, summary, stem):
    paths = plot_by_point(study, summary, stem)
    pts = [c for c in summary["curves"] if c["teacher_level_at"] is not None]
    paths += plots.needed_figure(Path(f"{stem}_needed"), [point(c["point"])[1] for c in pts],
                                 [c["teacher_level_at"] for c in pts],
                                 title="Fig. 6a: feedbacks IRLDC needs against demonstration size")
    return paths


def plot_comparison(study, summary, stem):
    return plots.curves_figure(stem, summary["curves"], title=f"{study.figure}: {study.title}",
                               xlabel=plots.PAIRS_AXIS, baselines=summary["baselines"])


def stage1_summarise(study, rows):
    out = GridStudy.summarise(study, rows)
    out["points"] = [{"point": c["point"], "steps": point(c["point"])[1], "optimality": point(c["point"])[2],
                      "mean": c["start_mean"], "std": c["start_std"], "repetitions": c["repetitions"]}
                     for c in out.pop("curves")]
    return out


def plot_stage1(study, summary, stem):
    return plots.stage1_figure(stem, summary["points"], baselines=summary["baselines"])


class Stage1Study(GridStudy):
    def summarise(self, rows):
        return stage1_summarise(self, rows)


OPTIMALITIES = tuple(range(20, 101, 10))
STAGE1_POINTS = tuple(f"{n}@{o}" for n in (20, 50, 100, 200) for o in OPTIMALITIES) + tuple(
    f"{10 * i}@100" for i in (1, 3, 4, 6, 7, 8, 9))

PAPER_STUDIES = (
    Stage1Study("stage1", "stage 1 (MLIRL on the demonstrations alone)", "Fig. 3",
                (arm("MLIRL (stage 1)", "stage1", beta=5.0),), STAGE1_POINTS, 0, plot=plot_stage1),
    GridStudy("compare-a5", "comparison at A5 (100 steps, 60 % optimal)", "Fig. 4a", COMPARISON_ARMS + (ACTIVE_ARM,),
              ("A5",), 300,
              findings=partial(comparison_findings, point_name="A5"), plot=plot_comparison),
    GridStudy("compare-b2", "comparison at B2 (20 optimal steps)", "Fig. 4b", COMPARISON_ARMS, ("B2",), 300,
              findings=partial(comparison_findings, point_name="B2"), plot=plot_comparison),
    GridStudy("nonoptimal", "IRLDC with non-optimal demonstrations", "Fig. 5", (irldc(),),
              ALL_A + ("B10", "C"), 300, findings=nonoptimal_findings, plot=plot_by_point),
    GridStudy("sparse", "IRLDC with sparse optimal demonstrations", "Fig. 6", (irldc(),),
              ALL_B + ("C",), 300, findings=sparse_findings, plot=plot_sparse),
    GridStudy("feedback-only", "learning from critiques alone (point C)", "Fig. 7",
              (irldc(), arm(POLICY_COMBINATION, "policy_combination", batch=10, consistency=0.95),
               arm(MLIRL_EXTRA, "mlirl_extra"), ACTIVE_ARM), ("C",), 600,
              findings=feedback_only_findings),
    GridStudy("exploration", "learner policy in stage 2 (A5)", "Fig. 8",
              tuple(irldc(f"IRLDC, {e}", exploration=e) for e in ("probabilistic", "greedy", "random", "active")),
              ("A5",), 300,
              findings=exploration_findings),
    GridStudy("feedback-error", "feedback error (A5)", "Fig. 9a",
              tuple(irldc(f"IRLDC, ε = {e}", epsilon=e, epsilon_mode="known") for e in (0.0, 0.1, 0.3, 0.5))
              + tuple(irldc(f"IRLDC, active, ε = {e}", epsilon=e, epsilon_mode="known", exploration="active")
                      for e in (0.1, 0.3)), ("A5",), 300,
              findings=error_findings, notes="ε = 0.3 is not in the paper's Table 2; added to show 'below 50 %'. "
                                             "The active arms (issue 15) act by irldc_core.active. The learner "
                                             "is told the teacher's ε (the unknown-error study estimates it)."),
    # Not a figure of the paper: the teacher's error unknown to the default learner (issue 28).
    GridStudy("unknown-error", "feedback error unknown to the learner (A5; not in the paper)", "-",
              UNKNOWN_ERROR_ARMS, ("A5",), 300, findings=unknown_error_findings,
              notes="The simulated teacher flips each critique with probability 'true ε'. 'ε estimated' is the "
                    "default learner (irldc_core.feedback); 'ε known' is told the true ε and replays the default "
                    "arm's interaction streams (paired).", in_all=False),
    # Not a figure of the paper: active critiques asked at every decision or only where they matter.
    GridStudy("active-budget", "active critiques, asked only where they matter (not in the paper)", "-",
              (ACTIVE_ARM, ASKING_ARM), ("A5", "C"), 100, findings=exploration_findings, in_all=False),
    # Not a figure of the paper: the levers tried to bring IRLDC at A5 to teacher level sooner.
    GridStudy("levers-a5", "IRLDC levers at A5 (not in the paper)", "-",
              (irldc(), irldc("IRLDC, batch 5", batch=5), irldc("IRLDC, β = 2", beta=2.0),
               irldc("IRLDC, assumed ε = 0.1", assumed_epsilon=0.1, epsilon_mode="known"),
               irldc(PLAIN_FIT, restarts=0), irldc(RESTART_ALWAYS, restart="always")), ("A5",), 200,
              findings=exploration_findings, in_all=False),
)

for _spec in PAPER_STUDIES:
    register(_spec.study())
