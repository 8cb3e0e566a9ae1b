"""The highway driving study (paper §5.2, Table 3; ALGORITHM.md §12).

``irldc-experiment highway``: both driving styles, several demonstration sets,
a few critique budgets, 5 runs. As in the paper:

* the learner perceives every demonstration with 30 % error (an action is
  replaced by a random other one — :func:`~irldc_core.domains.highway.perceive`),
  on top of the demonstration set's own non-optimality;
* the teacher gives negative critiques only (a simulated teacher that knows
  the style's designed θ and says "bad" to every non-optimal decision);
* the score's "true" reward is a proxy: MLIRL on the teacher's optimal
  demonstrations (:data:`PROXY_STEPS` steps, without perception error). Every
  learned θ is also scored against the style's designed θ.

A contrast arm (not in the paper) runs the same learner with a teacher who
says "good" as well as "bad" on two of the demonstration sets: it isolates
what the negative-only protocol costs.

Each repetition writes tidy :class:`~irldc_core.experiments.grid.Row`\\ s:
``point`` is ``"<style>/<demo set>"``; ``method`` is ``IRLDC`` (negative
critiques, normalised against the proxy, the paper's measure),
``IRLDC, good and bad critiques`` (the contrast), each also ``... vs designed θ``;
the proxy's own score against the designed θ is the row ``MLIRL, teacher's optimal demos``.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np

from ..domains.highway import HighwayWorld, perceive
from ..evaluation import Scorer
from ..feedback import DEMO_WEIGHT
from ..framework import IRLDCLearner, run_teaching
from ..likelihood import mlirl
from ..teachers import SimulatedTeacher, demonstrations, optimal_actions
from .grid import DEMO_STREAM, Row, stable_key
from .registry import Study, register

STUDY = "highway"
STYLES = ("style1", "style2")
# name -> (steps, optimality degree of the teacher's habitual errors, ALGORITHM.md §11)
DEMO_SETS = {"D20": (20, 1.0), "D100": (100, 1.0), "D100@70%": (100, 0.7), "none": (0, 1.0)}
PERCEPTION_ERROR = 0.3
PROXY_STEPS = 500
BUDGETS = tuple(range(0, 201, 10))
TABLE_BUDGETS = (0, 25, 50, 100, 200)
BATCH = 10                  # interaction steps per MLIRLDC update (Algorithm 1's N)
BETA = 5.0
REPS = 5                    # the paper's Table 3 averages 5 runs
CONTRAST_SETS = ("D20", "D100@70%")
# The demonstration weight (irldc_core.feedback.DEMO_WEIGHT) against a teacher who only says "bad": the
# paper's weighting, 1. A "bad" names no action: §5 splits its pair over the k − 1 others, and at ¼ those
# split pairs outweigh the demonstrations and pull θ toward the uniform policy sooner (docs/RESULTS.md,
# "Highway driving": style 1 from D100, 0.916 against 0.992 after 100 "bad"s). With good and bad
# critiques (the contrast arm) the default ¼ stays.
NEGATIVE_ONLY_DEMO_WEIGHT = 1.0
IRLDC, BOTH_SIGNS, REFERENCE = "IRLDC", "IRLDC, good and bad critiques", "MLIRL, teacher's optimal demos"
VS_DESIGNED = " vs designed θ"
DESIGNED = IRLDC + VS_DESIGNED
PROXY_STREAM = 0x50524F58   # "PROX"


class HighwayTask(NamedTuple):
    style: str
    demo_set: str           # a key of DEMO_SETS, or "optimal" for the reference task
    repetition: int
    seed: int
    budgets: tuple
    negative_only: bool = True  # the paper's protocol; False: the contrast arm
    perception_error: float = PERCEPTION_ERROR
    batch: int = BATCH
    beta: float = BETA
    domain: str = "highway"


class StyleContext(NamedTuple):
    world: HighwayWorld
    optimal: np.ndarray     # (n, k) the teacher's optimal actions under the designed θ
    designed: Scorer


@lru_cache(maxsize=4)
def style_context(domain, style):
    """The world with ``style`` as its true θ, its optimal actions and scorer, once per process."""
    world = HighwayWorld(domain, style=style)
    return StyleContext(world, optimal_actions(world.mdp, world.true_theta), Scorer(world.mdp, world.true_theta))


def _seed(task, *tags):
    return np.random.SeedSequence(task.seed, spawn_key=tuple(stable_key(t) for t in tags) + (task.repetition,))


def proxy_theta(ctx, task):
    """The paper's stand-in for the teacher's reward: MLIRL on its optimal demonstrations (§5.2)."""
    rng = np.random.default_rng(_seed(task, PROXY_STREAM, task.style))
    demos = demonstrations(ctx.world, ctx.optimal, PROXY_STEPS, 1.0, rng).pairs
    return mlirl(ctx.world.mdp, demos, task.beta).theta


def perceived_demos(ctx, task):
    """The demonstration set of ``task`` as the learner perceives it (30 % error by default)."""
    steps, optimality = DEMO_SETS[task.demo_set]
    rng = np.random.default_rng(_seed(task, DEMO_STREAM, task.style, task.demo_set))
    demos = demonstrations(ctx.world, ctx.optimal, steps, optimality, rng).pairs
    return perceive(demos, task.perception_error, ctx.world.n_actions, rng)


def run_highway_task(task: HighwayTask):
    """The rows of one repetition (see the module docstring)."""
    ctx = style_context(task.domain, task.style)
    mdp = ctx.world.mdp
    proxy = Scorer(mdp, proxy_theta(ctx, task))
    if task.demo_set == "optimal":
        norm = ctx.designed.normalised(proxy.theta_true)
        return [Row(STUDY, REFERENCE, f"{task.style}/optimal", task.repetition, 0, 0,
                    ctx.designed.raw(proxy.theta_true), norm)]
    demos = perceived_demos(ctx, task)
    method = IRLDC if task.negative_only else BOTH_SIGNS
    teacher_seq, loop_seq = _seed(task, STUDY, method, task.style, task.demo_set).spawn(2)
    teacher = SimulatedTeacher(ctx.optimal, 0.0, negative_only=task.negative_only,
                               rng=np.random.default_rng(teacher_seq))
    learner = IRLDCLearner(mdp, beta=task.beta,
                           demo_weight=NEGATIVE_ONLY_DEMO_WEIGHT if task.negative_only else DEMO_WEIGHT)
    run = run_teaching(ctx.world, learner, teacher, demos, budget=max(task.budgets),
                       batch=task.batch, rng=np.random.default_rng(loop_seq))
    crit = np.array([r.critiques for r in run.records])
    idx = np.searchsorted(crit, np.asarray(task.budgets), side="right") - 1
    rows = []
    point = f"{task.style}/{task.demo_set}"
    for b, i in zip(task.budgets, idx):
        theta = run.records[i].theta
        rows.append(Row(STUDY, method, point, task.repetition, int(b), 0, proxy.raw(theta), proxy.normalised(theta)))
        rows.append(Row(STUDY, method + VS_DESIGNED, point, task.repetition, int(b), 0, ctx.designed.raw(theta),
                        ctx.designed.normalised(theta)))
    return rows


def tasks(reps, seed, max_budget=None, *, styles=STYLES, demo_sets=tuple(DEMO_SETS), contrast_sets=CONTRAST_SETS):
    """One task per style, demonstration set and repetition, the contrast arm and the reference."""
    budgets = tuple(b for b in BUDGETS if max_budget is None or b <= max_budget) or (0,)
    out = []
    for style in styles:
        for rep in range(reps):
            out.append(HighwayTask(style, "optimal", rep, seed, (0,)))
            out.extend(HighwayTask(style, name, rep, seed, budgets) for name in demo_sets)
            out.extend(HighwayTask(style, name, rep, seed, budgets, negative_only=False) for name in contrast_sets)
    return out


def summarise(rows):
    """Curve summaries plus Table 3: mean ± std at :data:`TABLE_BUDGETS`, per style, set and arm."""
    from .summary import curve_summaries

    curves = curve_summaries(rows)
    by_key = {(c["method"], c["point"]): c for c in curves}
    table = []
    for c in curves:
        if c["method"] not in (IRLDC, BOTH_SIGNS, REFERENCE):
            continue
        style, demo_set = c["point"].split("/", 1)
        reference = c["method"] == REFERENCE
        designed = c if reference else by_key[(c["method"] + VS_DESIGNED, c["point"])]
        budgets = (0,) if reference else [b for b in TABLE_BUDGETS if b <= c["budgets"][-1]]
        for b in budgets:
            i = int(np.searchsorted(c["budgets"], b, side="right")) - 1
            table.append({"style": style, "demonstrations": demo_set, "critiques": b, "method": c["method"],
                          "proxy_mean": 1.0 if reference else c["mean"][i],
                          "proxy_std": 0.0 if reference else c["std"][i],
                          "designed_mean": designed["mean"][i], "designed_std": designed["std"][i]})
    order = {name: i for i, name in enumerate(("optimal",) + tuple(DEMO_SETS))}
    arm_order = {REFERENCE: 0, IRLDC: 1, BOTH_SIGNS: 2}
    table.sort(key=lambda e: (e["style"], order[e["demonstrations"]], arm_order[e["method"]], e["critiques"]))
    findings = {}
    for style in sorted({e["style"] for e in table}):
        for arm in (IRLDC, BOTH_SIGNS):
            for demo_set in DEMO_SETS:
                c = by_key.get((arm, f"{style}/{demo_set}"))
                if c is None:
                    continue
                best = int(np.argmax(c["mean"]))
                findings[f"{style}/{demo_set}/{arm}"] = {
                    "stage1": c["mean"][0], "best": c["mean"][best], "best_at": c["budgets"][best],
                    "final": c["mean"][-1], "final_at": c["budgets"][-1]}
    return {"study": STUDY, "paper": "§5.2, Table 3", "perception_error": PERCEPTION_ERROR,
            "proxy_steps": PROXY_STEPS, "batch": BATCH, "beta": BETA,
            "demo_sets": {k: {"steps": s, "optimality": o} for k, (s, o) in DEMO_SETS.items()},
            "contrast_sets": list(CONTRAST_SETS), "table3": table, "findings": findings, "curves": curves}


def plot(rows, summary, out_dir):
    """One figure per style: the learning curves against the proxy (left) and the designed θ (right);
    solid lines are the paper's protocol (negative critiques), dashed the good-and-bad contrast."""
    from pathlib import Path

    from .plots import FEEDBACK_AXIS, SCORE_AXIS, _pyplot, save

    plt = _pyplot()
    cmap = plt.get_cmap("tab10")
    color = {name: cmap(i) for i, name in enumerate(DEMO_SETS)}
    paths = []
    for style in sorted({c["point"].split("/")[0] for c in summary["curves"]}):
        fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.4), sharey=True)
        for ax, suffix, title in ((axes[0], "", "against the proxy (MLIRL on optimal demos)"),
                                  (axes[1], VS_DESIGNED, "against the designed θ")):
            for arm, ls, tag in ((IRLDC, "-", "bad only"), (BOTH_SIGNS, "--", "good and bad")):
                for c in summary["curves"]:
                    if c["method"] != arm + suffix or not c["point"].startswith(style + "/"):
                        continue
                    demo_set = c["point"].split("/", 1)[1]
                    x, m, s = (np.asarray(c[k]) for k in ("budgets", "mean", "std"))
                    ax.plot(x, m, color=color[demo_set], ls=ls, lw=1.8, label=f"{demo_set}, {tag}")
                    if arm == IRLDC:
                        ax.fill_between(x, m - s, m + s, color=color[demo_set], alpha=0.12, lw=0)
            ax.axhline(1.0, color="black", ls=":", lw=1.2, label="teacher policy")
            ref = [c for c in summary["curves"] if c["method"] == REFERENCE and c["point"] == f"{style}/optimal"]
            if suffix and ref:
                ax.axhline(ref[0]["mean"][0], color="tab:red", ls="-.", lw=1.0, label="MLIRL, optimal demos")
            ax.set_title(f"highway {style}: {title}", fontsize=9.5)
            ax.set_xlabel(FEEDBACK_AXIS)
            ax.grid(alpha=0.3)
            ax.set_ylim(-0.2, 1.05)
        axes[0].set_ylabel(SCORE_AXIS)
        fig.suptitle(f"Table 3, {style}: IRLDC from demonstrations perceived with 30 % error, then critiques",
                     fontsize=10)
        axes[1].legend(loc="lower right", fontsize=7, ncol=2)
        fig.tight_layout()
        paths += save(fig, Path(out_dir) / f"highway_{style}")
    table = Path(out_dir) / "highway_table3.md"
    table.write_text("\n".join(markdown_table(summary)) + "\n")
    return paths + [table]


def markdown_table(summary):
    """Table 3 as Markdown lines (for docs/RESULTS.md)."""
    lines = ["| style | demonstrations (perceived with 30 % error) | critiques | number | "
             "normalised score vs proxy | vs designed θ |", "|---|---|---|---:|---:|---:|"]
    sets = summary["demo_sets"]
    for e in summary["table3"]:
        if e["method"] == REFERENCE:
            what, kind = f"MLIRL on {summary['proxy_steps']} optimal steps, no error (the proxy)", "–"
        else:
            s = sets[e["demonstrations"]]
            what = ("none" if s["steps"] == 0 else
                    f"{e['demonstrations']}: {s['steps']} steps at {round(100 * s['optimality'])} %")
            kind = "bad only" if e["method"] == IRLDC else "good and bad (contrast)"
        lines.append(f"| {e['style']} | {what} | {kind} | {e['critiques']} | "
                     f"{e['proxy_mean']:.3f} ± {e['proxy_std']:.3f} | {e['designed_mean']:.3f} ± {e['designed_std']:.3f} |")
    return lines


HIGHWAY_STUDY = register(Study(
    STUDY, "highway driving: two styles, negative critiques, 30 % perception error (use --reps 5)",
    "Table 3", tasks, run_highway_task, summarise, plot, in_all=False))
