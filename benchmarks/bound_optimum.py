"""Benchmark: how far a better optimiser of §5 could take a study arm, on the arm's own data.

For every repetition of one arm of a grid study, at each of the given budgets, the
data the arm's learner was fitted to (``D_T ∪ D_L`` and the critiques) are refitted
from many starts: 24 full fits from random starts (three seeds of 8, none
screened) and one started at the teacher's true θ. The best optimum of the §5
objective among those and the arm's own fit is scored (ALGORITHM.md §8). Its mean
is what any optimiser of MLIRLDC could reach on the same data, whatever its
restarts; the data stay those of the arm's own path (a better fit earlier would
have asked other critiques).

    ./project run python benchmarks/bound_optimum.py                         # A5, the default IRLDC
    ./project run python benchmarks/bound_optimum.py --method "IRLDC, active critiques" --budgets 20,30,40,50

Prints, per budget: the arm's mean and share of runs at teacher level (≥ 0.98),
the bound's, and the runs that the bound lifts by more than 0.02.
"""

from __future__ import annotations

import argparse
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from tqdm import tqdm

STARTS = ((5000, 8), (5001, 8), (5002, 8))      # (seed, random starts) of the full refits


def recorded_run(task):
    """Run one grid task, recording each MLIRLDC fit of its IRLDC learner: ``(curve {critiques: normalised},
    [(pairs D_T ∪ D_L, their own weights, critiques, θ, FitResult, ε, β), ...])``."""
    from irldc_core.experiments import grid
    from irldc_core.framework import IRLDCLearner

    fitted = []
    update = IRLDCLearner.update

    def recording(self, demos, experience, critiques):
        update(self, demos, experience, critiques)
        pairs, weights = self.weighted_pairs(demos, experience)
        fitted.append((pairs, weights, critiques.copy(), self.theta.copy(), self.last_fit, self.epsilon, self.beta))
    IRLDCLearner.update = recording
    try:
        curve = {r.critiques: r.normalised for r in grid.run_grid_task(task)}
    finally:
        IRLDCLearner.update = update
    return curve, fitted


def bound_one(job):
    """(budget, arm's score, bound's score) for each budget of one repetition."""
    study, method, seed, reps, rep, budgets = job
    from irldc_core.experiments import STUDIES, grid
    from irldc_core.feedback import dc_weight_table
    from irldc_core.likelihood import fit_table

    task = [t for t in STUDIES[study].tasks(reps, seed, max(budgets)) if t.method == method][rep]
    curve, fitted = recorded_run(task)
    ctx = grid.grid_context(task.domain)
    mdp = ctx.world.mdp
    out = []
    for b in budgets:
        before = [f for f in fitted if len(f[2]) <= b]
        if not before:
            out.append((b, curve.get(b), curve.get(b)))
            continue
        pairs, weights, critiques, theta, fit, eps, beta = before[-1]
        C, _ = dc_weight_table(pairs, critiques, mdp.n_states, mdp.n_actions, eps, weights=weights)
        best = (fit.objective, theta)
        for start_seed, count in STARTS:
            r = fit_table(mdp, C, beta, restarts=count, seed=start_seed, screen_iter=0)
            best = max(best, (r.objective, r.theta), key=lambda c: c[0])
        r = fit_table(mdp, C, beta, ctx.world.true_theta, restarts=0)
        best = max(best, (r.objective, r.theta), key=lambda c: c[0])
        out.append((b, curve.get(b), float(ctx.scorer.normalised(best[1]))))
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--study", default="compare-a5")
    p.add_argument("--method", default="IRLDC", help="the arm (default: %(default)s)")
    p.add_argument("--reps", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--budgets", default="30,60,80,150", help="comma-separated critique budgets")
    p.add_argument("--jobs", type=int, default=2)
    args = p.parse_args(argv)
    budgets = [int(b) for b in args.budgets.split(",")]
    from irldc_core.experiments import STUDIES
    if args.study not in STUDIES:
        p.error(f"--study: unknown {args.study!r} (one of {', '.join(STUDIES)})")
    if not any(t.method == args.method for t in STUDIES[args.study].tasks(1, args.seed, max(budgets))):
        p.error(f"--method: {args.study} has no arm {args.method!r}")
    t0 = time.perf_counter()
    jobs = [(args.study, args.method, args.seed, args.reps, r, budgets) for r in range(args.reps)]
    with ProcessPoolExecutor(args.jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        rows = list(tqdm(pool.map(bound_one, jobs), total=len(jobs), unit="rep", desc="repetitions"))
    print(f"{args.study}, {args.method!r}, seed {args.seed}, {args.reps} repetitions "
          f"({time.perf_counter() - t0:.0f} s):")
    for i, b in enumerate(budgets):
        arm = np.array([r[i][1] for r in rows], dtype=float)
        bound = np.array([r[i][2] for r in rows], dtype=float)
        lifted = [k for k in range(len(rows)) if bound[k] > arm[k] + 0.02]
        print(f"  {b:4d} critiques: arm {arm.mean():.3f} ({int((arm >= 0.98).sum())} at teacher level), "
              f"best optimum of §5 {bound.mean():.3f} ({int((bound >= 0.98).sum())}); lifted > 0.02: {lifted}")


if __name__ == "__main__":
    main()
