"""The restarts' screen on a coarsened map against the full-map screen it replaces (irldc_core.coarse).

    ./project run nice -n 10 python benchmarks/bench_coarse_screen.py [--sizes 35 50] [--cases 8]

For each map size and case (a random map, A5-style data of demonstrations and critiques from the
error-free teacher, and a warm start θ0 drawn far from the data's optimum so that the warm fit may
stick), the same restarted fit three ways:

* ``full``: the full-map screen (``coarse.COARSE_ABOVE`` raised above the map: the rule of the small maps);
* ``coarse``: the default on a large map, the screen on the coarsened map;
* ``reference``: every start fitted to the end on the full map (``screen_iter=0``): the best the starts reach.

A case is *stuck* when the reference beats the warm start's own optimum; a screen *escapes* when it
reaches the reference's objective (within 1e-6 relative). Prints per case the objectives and seconds,
then the escape counts and total seconds side by side.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from irldc_core import GridWorld, SimulatedTeacher, coarse
from irldc_core.feedback import dc_weight_table
from irldc_core.likelihood import fit_table
from irldc_core.teachers import demonstrations, optimal_actions

BETA = 5.0
SAME = 1e-6


def problem(size, case):
    g = GridWorld.random(size, size, seed=case)
    rng = np.random.default_rng(case)
    opt = optimal_actions(g.mdp, g.true_theta)
    demos = demonstrations(g, opt, 100, 0.6, rng).pairs
    teacher = SimulatedTeacher(opt, 0.0, rng=case)
    s = rng.integers(g.n_states, size=60)
    a = rng.integers(g.n_actions, size=60)
    crit = np.column_stack([s, a, [teacher.critique(x, y) for x, y in zip(s, a)]])
    C, _ = dc_weight_table(np.concatenate([demos, crit[:, :2]]), crit, g.n_states, g.n_actions, 0.0)
    theta0 = rng.normal(scale=1.0, size=g.mdp.n_features)
    return g, C, theta0


def timed(run):
    t0 = time.perf_counter()
    fit = run()
    return fit, time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[35, 50])
    ap.add_argument("--cases", type=int, default=8)
    args = ap.parse_args()
    print(f"{'map':>6} {'case':>4} {'warm':>10} {'reference':>10} {'full':>10} {'coarse':>10} "
          f"{'ref s':>7} {'full s':>7} {'coarse s':>8}")
    escaped = {"full": 0, "coarse": 0}
    seconds = {"reference": 0.0, "full": 0.0, "coarse": 0.0}
    stuck = 0
    for size in args.sizes:
        for case in range(args.cases):
            g, C, theta0 = problem(size, case)
            warm = fit_table(g.mdp, C, BETA, theta0, restarts=0)
            ref, t_ref = timed(lambda: fit_table(g.mdp, C, BETA, theta0, screen_iter=0))
            saved = coarse.COARSE_ABOVE
            coarse.COARSE_ABOVE = 10 ** 9
            try:
                full, t_full = timed(lambda: fit_table(g.mdp, C, BETA, theta0))
            finally:
                coarse.COARSE_ABOVE = saved
            small, t_small = timed(lambda: fit_table(g.mdp, C, BETA, theta0))
            seconds["reference"] += t_ref
            seconds["full"] += t_full
            seconds["coarse"] += t_small
            tol = SAME * max(1.0, abs(ref.objective))
            is_stuck = ref.objective > warm.objective + tol
            stuck += is_stuck
            for name, fit in (("full", full), ("coarse", small)):
                escaped[name] += is_stuck and fit.objective >= ref.objective - tol
            print(f"{size:>3}x{size:<2} {case:>4} {warm.objective:>10.4f} {ref.objective:>10.4f} {full.objective:>10.4f}"
                  f" {small.objective:>10.4f} {t_ref:>7.2f} {t_full:>7.2f} {t_small:>8.2f}{'  stuck' if is_stuck else ''}")
    print(f"\nstuck cases (the reference beats the warm optimum): {stuck}")
    print(f"escaped: full-map screen {escaped['full']}, coarse screen {escaped['coarse']}")
    print(f"seconds: reference {seconds['reference']:.1f}, full-map screen {seconds['full']:.1f}, "
          f"coarse screen {seconds['coarse']:.1f} ({seconds['full'] / max(seconds['coarse'], 1e-9):.1f}× faster)")


if __name__ == "__main__":
    main()
