"""Benchmark: the cost of active critiques (irldc_core.active, issue 15) on the 10×10 grid.

    ./project run python benchmarks/bench_active.py [--repeats 30] [--study-reps 3]

1. **Per update** (after every MLIRLDC fit): the Laplace posterior (2m gradient
   evaluations), the draws' optimal sets (batched policy iteration) and the
   query table (information gain, steering) — the :class:`QueryTable` build.
2. **Per action**: choosing one action in the current state, (a) with no new
   critique since the table (a row lookup and an argmax) and (b) right after a
   critique (the draws reweighted, the table recomputed, then the lookup) —
   what the teaching loop does before every step. Target: median ≤ 20 ms.
3. With ``--study-reps N``: wall seconds of N repetitions of the exploration
   study's probabilistic and active arms (A5, 300 critiques, one process), the
   ratio the study's run time follows.
4. **With feedback error** (step 6 of ``irldc_core.active``: doubting a critique
   that decides a state, on only when ε > 0): the table build after a fit with
   and without the doubts (``leverage=None``), interleaved, on the data of every
   update of one repetition of the feedback-error study's active ε = 0.1 arm
   (repetition 60, seed 0, 150 critiques: the run whose collapse step 6 fixed, at the paper's
   weighting of the demonstrations, ``demo_weight`` 1, where that collapse happens).

The teaching states are A5 demonstrations plus 0, 30 and 100 critiques of the
error-free teacher, fitted as the learner would fit them.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from irldc_core import GridWorld, SimulatedTeacher, active
from irldc_core.feedback import dc_weight_table
from irldc_core.framework import choose_action
from irldc_core.likelihood import fit_table
from irldc_core.planning import hard_q
from irldc_core.teachers import demonstrations, optimal_actions

BETA = 5.0


def teaching_state(g, opt, n_critiques, seed=0):
    rng = np.random.default_rng(seed)
    demos = demonstrations(g, opt, 100, 0.6, rng).pairs
    teacher = SimulatedTeacher(opt, 0.0, rng=seed)
    s = rng.integers(g.n_states, size=n_critiques)
    a = rng.integers(g.n_actions, size=n_critiques)
    crit = np.column_stack([s, a, [teacher.critique(x, y) for x, y in zip(s, a)]]).reshape(-1, 3).astype(np.int64)
    pairs = np.concatenate([demos, crit[:, :2]])
    C, _ = dc_weight_table(pairs, crit, g.n_states, g.n_actions, 0.0)
    return C, fit_table(g.mdp, C, BETA), teacher


def median_ms(times):
    return 1e3 * float(np.median(times)), 1e3 * float(np.percentile(times, 95))


def bench_tables(g, opt, repeats):
    print(f"{'critiques':>9} | {'build ms (median / p95)':>24} | {'hessian':>8} | {'draws':>8} | "
          f"{'choose, lookup':>15} | {'choose after a critique':>24}")
    worst = 0.0
    for n_crit in (0, 30, 100):
        C, fit, teacher = teaching_state(g, opt, n_crit)
        build, hess, sets = [], [], []
        start = hard_q(g.mdp, g.mdp.reward(fit.theta))[1]
        for r in range(repeats):
            t0 = time.perf_counter()
            q = active.query_table(g.mdp, C, BETA, fit.theta, warm=fit.solution, rng=r)
            build.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            active.negative_hessian(g.mdp, C, BETA, fit.theta, warm=fit.solution)
            hess.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            active.optimal_sets(g.mdp, q.thetas, start=start)
            sets.append(time.perf_counter() - t0)
        rng = np.random.default_rng(1)
        pi = fit.solution.pi
        lookup, after = [], []
        pending = []
        for step in range(10 * repeats):
            if step % 10 == 0:                  # a fresh table every batch of 10, as in the studies
                q = active.query_table(g.mdp, C, BETA, fit.theta, warm=fit.solution, rng=step)
                pending = []
            s = int(rng.integers(g.n_states))
            t0 = time.perf_counter()
            a = choose_action(rng, "active", pi[s], q.observe(pending)[s])
            lookup.append(time.perf_counter() - t0)
            pending.append((s, a, teacher.critique(s, a)))
            t0 = time.perf_counter()
            a = choose_action(rng, "active", pi[s], q.observe(pending)[s])
            after.append(time.perf_counter() - t0)
        b, h, d, lk, af = (median_ms(x) for x in (build, hess, sets, lookup, after))
        worst = max(worst, af[0])
        print(f"{n_crit:>9} | {b[0]:>11.1f} / {b[1]:>10.1f} | {h[0]:>8.1f} | {d[0]:>8.1f} | "
              f"{lk[0]:>15.3f} | {af[0]:>11.2f} / {af[1]:>10.2f}")
    print(f"choosing one action: median ≤ {worst:.2f} ms after a critique (target ≤ 20 ms)")


def bench_study(reps):
    from irldc_core.experiments import STUDIES
    from irldc_core.experiments.grid import run_grid_task

    tasks = STUDIES["exploration"].tasks(reps, 0)
    for method in ("IRLDC, probabilistic", "IRLDC, active"):
        chosen = [t for t in tasks if t.method == method]
        t0 = time.perf_counter()
        for t in chosen:
            run_grid_task(t)
        print(f"{method}: {(time.perf_counter() - t0) / len(chosen):.2f} s per repetition (A5, 300 critiques)")


def bench_doubts(repeats):
    from bound_optimum import recorded_run          # this folder's: each fit of a study run, recorded
    from irldc_core.experiments import STUDIES
    from irldc_core.experiments.grid import grid_context

    # the run whose collapse step 6 undoes (test_active.py), at the paper's weighting where it happens
    task = [t for t in STUDIES["feedback-error"].tasks(61, 0, 150) if t.method == "IRLDC, active, ε = 0.1"][60]
    task = task._replace(options=tuple(sorted(dict(task.options, demo_weight=1.0).items())))
    states = [(pairs, weights, crit, theta, fit) for pairs, weights, crit, theta, fit, _, _ in recorded_run(task)[1]]
    mdp = grid_context(task.domain).world.mdp
    with_d, without, doubted = [], [], []
    for r in range(max(1, repeats // 10)):
        for pairs, weights, crit, theta, fit in states:
            if not len(crit):
                continue
            for leverage, out in ((active.LEVERAGE, with_d), (None, without)):
                t0 = time.perf_counter()
                q = active.for_data(mdp, pairs, crit, BETA, theta, epsilon=0.1, warm=fit.solution, rng=r,
                                    leverage=leverage, weights=weights)
                out.append(time.perf_counter() - t0)
                if leverage is not None and r == 0:
                    doubted.append(0 if q.doubt is None else len(q.doubt.states))
    w, wo = median_ms(with_d), median_ms(without)
    print(f"feedback error ε = 0.1, {len(doubted)} updates of one active run (up to 150 critiques), "
          f"table build after a fit: with step 6 {w[0]:.1f} / {w[1]:.1f} ms (median / p95), "
          f"without {wo[0]:.1f} / {wo[1]:.1f} ms, ratio {w[0] / wo[0]:.2f}; "
          f"states doubted per update: mean {np.mean(doubted):.2f}, at most {max(doubted)}")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=30)
    p.add_argument("--study-reps", type=int, default=0)
    p.add_argument("--no-doubts", action="store_true", help="skip section 4 (feedback error, step 6)")
    args = p.parse_args(argv)
    g = GridWorld()
    opt = optimal_actions(g.mdp, g.true_theta)
    active.query_table(g.mdp, teaching_state(g, opt, 0)[0], BETA, np.zeros(g.mdp.n_features))   # warm-up
    bench_tables(g, opt, args.repeats)
    if not args.no_doubts:
        bench_doubts(args.repeats)
    if args.study_reps:
        bench_study(args.study_reps)


if __name__ == "__main__":
    main()
