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


def one_repetition(rep, seed, mode, case):
    """``(score after stage 1, score after the one critique's update)`` of repetition ``rep``."""
    ctx = grid_context("grid_10x10")
    task = GridTask("one-slip", "IRLDC", "irldc", "A5", 100, 0.6, rep, seed, (0, 1))
    demos = demonstrations(ctx.world, ctx.optimal, 100, 0.6, np.random.default_rng(demo_seed(task))).pairs
    loop_seq, fit_seq = interaction_seed(task).spawn(2)
    rng = np.random.default_rng(loop_seq)
    learner = IRLDCLearner(ctx.world.mdp, epsilon=0.0, epsilon_mode=mode, restarts=DEFAULT_RESTARTS,
                           seed=int(fit_seq.generate_state(1)[0]))
    learner.start(demos)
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


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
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
    default = [results[(case, "estimate")] for case in ("first step", "worst state")]
    met = all(f.mean() <= 0.05 and f.max() <= 0.3 for f in default)
    print(f"\ntarget (default: mean fall ≤ 0.05, no run > 0.3, both cases): {'met' if met else 'missed'}")
    return 0 if met else 1


if __name__ == "__main__":
    raise SystemExit(main())
