"""One repetition of a grid-world study (paper §5.1; ALGORITHM.md §11).

:func:`run_grid_task` is what a worker process (local pool or Dask worker)
runs: it rebuilds everything from the task — domain, demonstrations, teacher,
learner — so a repetition's result depends only on its task, never on which
process ran it or in what order.

Random streams **(project rule)**: every stream comes from a
:class:`numpy.random.SeedSequence` keyed by names, not by position.
The demonstrations of a repetition are keyed by ``(seed, size, optimality,
error model, repetition)`` only, so every method and every study at point A5
starts from the same demonstrations (a paired comparison); the interaction (teacher errors,
exploration, extra optimal demonstrations) is keyed by
``(seed, study, method, point, repetition)``.
"""

from __future__ import annotations

import zlib
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from ..baselines import FilteringLearner, PolicyCombinationLearner, mlirl_extra_optimal
from ..domains.gridworld import GridWorld
from ..evaluation import Scorer
from ..feedback import DEMO_WEIGHT, ESTIMATE
from ..framework import IRLDCLearner, run_teaching
from ..likelihood import DEFAULT_RESTARTS, mlirl
from ..teachers import SimulatedTeacher, demonstrations, optimal_actions
from .curves import at_budgets

DEMO_STREAM = 0x44454D4F    # "DEMO": the spawn-key tag of demonstration streams


class Row(NamedTuple):
    """One line of a study's tidy CSV."""
    study: str
    method: str
    point: str
    repetition: int
    critiques: int          # critiques used
    extra_pairs: int        # extra optimal demonstration pairs (MLIRL baseline)
    score: float            # raw §8 expected-value score
    normalised: float       # (score − random) / (teacher − random)


class GridTask(NamedTuple):
    """Everything one repetition needs; small and picklable."""
    study: str
    method: str             # label in the CSV and the figures
    kind: str               # irldc | policy_combination | filtering | mlirl_extra | stage1
    point: str              # label in the CSV
    steps: int              # demonstration size (state-action steps)
    optimality: float       # demonstration optimality degree o
    repetition: int
    seed: int
    budgets: tuple          # critique (or extra-pair) budgets at which the curve is read
    options: tuple = ()     # sorted (name, value) pairs: epsilon, exploration, batch, stream, ...
    domain: str = "grid_10x10"
    error_model: str = "habitual"


def stable_key(text):
    """A 32-bit key of a name that is the same in every process (unlike ``hash``)."""
    return zlib.crc32(str(text).encode("utf-8"))


def demo_seed(task: GridTask):
    # Keyed by what the demonstrations are (size, optimality), not by the point's label:
    # A5 of a comparison and "100@60" of stage 1 are the same demonstrations.
    what = f"{task.steps}@{round(task.optimality * 100)}:{task.error_model}"
    return np.random.SeedSequence(task.seed, spawn_key=(DEMO_STREAM, stable_key(what), task.repetition))


def interaction_seed(task: GridTask):
    """The repetition's interaction stream, keyed by the arm's label, or by its option ``stream`` when it
    has one: arms with the same ``stream`` see the same teacher answers and exploration draws (a paired
    comparison; the unknown-error study pairs the oracle with the default learner)."""
    arm = dict(task.options).get("stream", task.method)
    return np.random.SeedSequence(task.seed, spawn_key=(stable_key(task.study), stable_key(arm),
                                                        stable_key(task.point), task.repetition))


class GridContext(NamedTuple):
    world: GridWorld
    scorer: Scorer
    optimal: np.ndarray     # (n, k) the teacher's optimal actions


@lru_cache(maxsize=4)
def grid_context(domain):
    """The domain, its scorer and optimal actions, built once per worker process."""
    world = GridWorld(domain)
    return GridContext(world, Scorer(world.mdp, world.true_theta), optimal_actions(world.mdp, world.true_theta))


def run_grid_task(task: GridTask):
    """The rows of one repetition: the curve read at ``task.budgets``."""
    ctx = grid_context(task.domain)
    opts = dict(task.options)
    demos = demonstrations(ctx.world, ctx.optimal, task.steps, task.optimality,
                           np.random.default_rng(demo_seed(task)), model=task.error_model).pairs
    teacher_seq, loop_seq, fit_seq = interaction_seed(task).spawn(3)
    fit = _fit_options(opts, fit_seq)
    if task.kind == "stage1":
        norm = np.array([ctx.scorer.normalised(mlirl(ctx.world.mdp, demos, opts.get("beta", 5.0), **fit).theta)
                         if len(demos) else ctx.scorer.normalised(np.zeros(ctx.world.mdp.n_features))])
        return _rows(task, ctx, [0], norm, extra=False)
    if task.kind == "mlirl_extra":
        return _rows(task, ctx, task.budgets, _extra_optimal_curve(task, ctx, demos, loop_seq, fit, opts),
                     extra=True)
    learner = _learner(task.kind, ctx.world.mdp, opts, fit)
    epsilon = float(opts.get("epsilon", 0.0))
    teacher = SimulatedTeacher(ctx.optimal, epsilon, rng=np.random.default_rng(teacher_seq))
    run = run_teaching(ctx.world, learner, teacher, demos, budget=max(task.budgets),
                       batch=int(opts.get("batch", 10)), batch_mode=opts.get("batch_mode", "steps"),
                       exploration=opts.get("exploration", "probabilistic"), scorer=ctx.scorer,
                       rng=np.random.default_rng(loop_seq), ask_threshold=float(opts.get("ask_threshold", 0.0)))
    crit, norm = run.curve()
    return _rows(task, ctx, task.budgets, at_budgets(crit, norm, task.budgets), extra=False)


def _fit_options(opts, fit_seq):
    """The fit's restarts (the core's default unless an arm says, e.g. 0 for the plain warm-started
    fit) and its seed, from the repetition's fit stream."""
    fit = {"restarts": int(opts.get("restarts", DEFAULT_RESTARTS)), "seed": int(fit_seq.generate_state(1)[0])}
    if "restart" in opts:
        fit["restart"] = opts["restart"]
    return fit


def _learner(kind, mdp, opts, fit):
    beta = float(opts.get("beta", 5.0))
    if kind == "irldc":
        # The learner estimates the teacher's feedback error (epsilon_mode "estimate", the default of
        # irldc_core.framework.IRLDCLearner); an arm with epsilon_mode "known" assumes the teacher's
        # true ε (§4) or its own assumed_epsilon.
        assumed = float(opts.get("assumed_epsilon", opts.get("epsilon", 0.0)))
        return IRLDCLearner(mdp, beta=beta, epsilon=assumed, epsilon_mode=opts.get("epsilon_mode", ESTIMATE),
                            enhance=bool(opts.get("enhance", True)),
                            use_experience=bool(opts.get("use_experience", True)),
                            demo_weight=float(opts.get("demo_weight", DEMO_WEIGHT)), **fit)
    if kind == "policy_combination":
        return PolicyCombinationLearner(mdp, beta=beta, consistency=float(opts.get("consistency", 0.95)))
    if kind == "filtering":
        return FilteringLearner(mdp, beta=beta, **fit)
    raise ValueError(f"method kind: unknown {kind!r}")


def _extra_optimal_curve(task, ctx, demos, seq, fit, opts):
    """MLIRL on ``D_T`` plus the first ``b`` pairs of one optimal demonstration stream, per budget b."""
    extra = demonstrations(ctx.world, ctx.optimal, max(task.budgets), 1.0, np.random.default_rng(seq),
                           model=task.error_model).pairs
    beta = float(opts.get("beta", 5.0))
    theta, out = None, []
    for b in task.budgets:
        theta = mlirl_extra_optimal(ctx.world.mdp, demos, extra[:b], beta, theta, **fit)
        out.append(ctx.scorer.normalised(theta))
    return np.array(out)


def _rows(task, ctx, budgets, norm, *, extra):
    base = ctx.scorer.baselines
    rows = []
    for b, value in zip(budgets, norm):
        raw = base.random + float(value) * (base.teacher - base.random)
        rows.append(Row(task.study, task.method, task.point, task.repetition, 0 if extra else int(b),
                        int(b) if extra else 0, raw, float(value)))
    return rows
