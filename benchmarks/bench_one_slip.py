"""Benchmark: one wrong critique right after stage 1 (issue 28, "a person teaches it").

    ./project run python benchmarks/bench_one_slip.py [--reps 100] [--seed 0]

A person slips: one wrong key. At point A5 (100 demonstration steps, 60 % optimal, the
demonstrations of the grid studies' repetitions), each repetition fits stage 1 (MLIRL), then
gives the learner one critique that is wrong and refits (one MLIRLDC update, as the first batch
of stage 2 would), and reads the normalised score (ALGORITHM.md §8) before and after:

- **first step**: the learner takes its first action from a start state by its Boltzmann policy
  (§6) and the teacher's answer to it is flipped (§11's teacher with that one error);
- **worst state**: a wrong "good" for a non-optimal action at the state holding the most
  demonstration pairs (the incident of issue 28: a "good" that §5 spreads over every pair there).

Both for the default learner (ε estimated, :mod:`irldc_core.feedback`) and for ε = 0 known (the
learner before issue 28). Target: the mean falls by ≤ 0.05 and no run by more than 0.3. For scale, the
same first step answered *right* (``first step, right``): how much one update moves the score anyway.

Two more lines put the target in scale (``--perturb``, on by default):

- **how brittle stage 1 is**: for each repetition, the largest fall of the normalised score among 20
  random directions of ``θ`` at a distance ``r`` from its stage-1 fit (no critique at all). A run that
  falls by more than 0.3 at ``r`` cannot keep "no run by more than 0.3" under any update that moves
  ``θ`` by ``r`` in the wrong direction;
- ``--critique-weight W``: the first-step case again with the learner's critiqued pair weighing ``W``
  instead of 1 in §5 (the demonstrations keep ``DEMO_WEIGHT``): how far a lighter first critique goes.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from irldc_core.experiments.grid import GridTask, demo_seed, grid_context, interaction_seed
from irldc_core.framework import IRLDCLearner, choose_action
from irldc_core.likelihood import DEFAULT_RESTARTS
from irldc_core.teachers import demonstrations

MODES = (("ε estimated (default)", "estimate"), ("ε = 0 known", "known"))


class WeightedLearner(IRLDCLearner):
    """The default learner with its critiqued steps weighing ``critique_weight`` instead of 1 in §5."""

    def __init__(self, mdp, critique_weight, **options):
        super().__init__(mdp, **options)
        self.critique_weight = float(critique_weight)

    def weighted_pairs(self, demos, experience):
        pairs, weights = super().weighted_pairs(demos, experience)
        weights = weights.copy()
        weights[len(np.asarray(demos).reshape(-1, 2)):] = self.critique_weight
        return pairs, weights


def stage_one(rep, seed, mode, critique_weight=1.0):
    """``(context, demonstrations, exploration rng, learner after stage 1)`` of repetition ``rep``."""
    ctx = grid_context("grid_10x10")
    task = GridTask("one-slip", "IRLDC", "irldc", "A5", 100, 0.6, rep, seed, (0, 1))
    demos = demonstrations(ctx.world, ctx.optimal, 100, 0.6, np.random.default_rng(demo_seed(task))).pairs
    loop_seq, fit_seq = interaction_seed(task).spawn(2)
    rng = np.random.default_rng(loop_seq)
    learner = WeightedLearner(ctx.world.mdp, critique_weight, epsilon=0.0, epsilon_mode=mode,
                              restarts=DEFAULT_RESTARTS, seed=int(fit_seq.generate_state(1)[0]))
    learner.start(demos)
    return ctx, demos, rng, learner


def one_repetition(rep, seed, mode, case, critique_weight=1.0):
    """``(score after stage 1, score after the one critique's update)`` of repetition ``rep``."""
    ctx, demos, rng, learner = stage_one(rep, seed, mode, critique_weight)
    before = ctx.scorer.normalised_policy(learner.eval_policy())
    if case.startswith("first step"):
        s = ctx.world.sample_start(rng)
        a = choose_action(rng, "probabilistic", learner.act_policy()[s], None)
        f = (-1 if ctx.optimal[s, a] else 1) * (-1 if case == "first step, right" else 1)
    else:
        s = int(np.bincount(demos[:, 0]).argmax())
        a = int(rng.choice(np.flatnonzero(~ctx.optimal[s])))
        f = 1
    learner.update(demos, np.array([[s, a]]), np.array([[s, a, f]]))
    return before, ctx.scorer.normalised_policy(learner.eval_policy())


def largest_perturbed_fall(rep, seed, radius, draws=20):
    """The largest fall of the normalised score among ``draws`` random ``θ`` at ``radius`` from stage 1's."""
    ctx, _, _, learner = stage_one(rep, seed, "estimate")
    theta = learner.theta.copy()
    before = ctx.scorer.normalised_policy(learner.eval_policy())
    rng = np.random.default_rng([seed, rep, 7])
    falls = []
    for _ in range(draws):
        d = rng.normal(size=theta.shape)
        learner.theta = theta + d * (radius / np.linalg.norm(d))
        falls.append(before - ctx.scorer.normalised_policy(learner.eval_policy()))
    return max(falls)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--critique-weight", type=float, action="append", default=[],
                   help="also run the first-step case with the critiqued pair weighing this (repeatable)")
    p.add_argument("--no-perturb", dest="perturb", action="store_false",
                   help="skip the stage-1 brittleness lines")
    args = p.parse_args(argv)
    print(f"one wrong critique right after stage 1, A5, {args.reps} repetitions, seed {args.seed}\n")
    print("| case | learner | stage 1 mean | after the slip | mean fall | largest fall | runs falling > 0.3 |")
    print("|---|---|---|---|---|---|---|")
    results = {}
    for case in ("first step", "worst state", "first step, right"):
        for label, mode in MODES:
            t0 = time.perf_counter()
            pairs = np.array([one_repetition(r, args.seed, mode, case) for r in range(args.reps)])
            fall = pairs[:, 0] - pairs[:, 1]
            results[(case, mode)] = fall
            print(f"| {case} | {label} | {pairs[:, 0].mean():.3f} | {pairs[:, 1].mean():.3f} | {fall.mean():.3f} | "
                  f"{fall.max():.3f} | {int(np.sum(fall > 0.3))} | ({time.perf_counter() - t0:.0f} s)", flush=True)
    for weight in args.critique_weight:
        for case in ("first step", "first step, right"):
            t0 = time.perf_counter()
            pairs = np.array([one_repetition(r, args.seed, "estimate", case, weight) for r in range(args.reps)])
            fall = pairs[:, 0] - pairs[:, 1]
            print(f"| {case} | ε estimated, critique weighing {weight:g} | {pairs[:, 0].mean():.3f} | "
                  f"{pairs[:, 1].mean():.3f} | {fall.mean():.3f} | {fall.max():.3f} | {int(np.sum(fall > 0.3))} | "
                  f"({time.perf_counter() - t0:.0f} s)", flush=True)
    if args.perturb:
        print("\nhow brittle stage 1 is: the largest fall among 20 random θ at |Δθ| = r from the stage-1 fit\n")
        print("| r | runs with a fall > 0.3 | largest fall |")
        print("|---|---|---|")
        for radius in (0.005, 0.01, 0.02, 0.05):
            worst = np.array([largest_perturbed_fall(r, args.seed, radius) for r in range(args.reps)])
            print(f"| {radius:g} | {int(np.sum(worst > 0.3))} | {worst.max():.3f} |", flush=True)
    default = [results[(case, "estimate")] for case in ("first step", "worst state")]
    met = all(f.mean() <= 0.05 and f.max() <= 0.3 for f in default)
    print(f"\ntarget (default: mean fall ≤ 0.05, no run > 0.3, both cases): {'met' if met else 'missed'}")
    return 0 if met else 1


if __name__ == "__main__":
    raise SystemExit(main())
