"""How the estimator's costs grow with the map: 10², 10³, 10⁴ and 10⁵ states, one run.

    ./project run nice -n 10 python benchmarks/bench_scaling.py [--sizes 10 32 100 316] [--repeats 3]

On the grid maps of ``bench_core.py`` (the shipped 10×10, else ``GridWorld.random(w, w, seed=1)``) and its
interactive problem (A5-style demonstrations, 200 critiques of the error-free teacher; the previous fit
on the first 190), per map:

* *warm update, plain*: the re-estimate after 10 more critiques, warm-started from the previous fit and
  its planning solution, one start (``restarts=0``);
* *warm update, default*: the same by :func:`irldc_core.mlirldc` with the product's defaults (the
  restarts run when the warm optimum contradicts the critiques; on a map above
  ``coarse.COARSE_ABOVE`` states they are found on the coarsened map);
* *cold solve*: one soft planning solve with its Jacobian from ``V = 0`` at the previous fit's θ (and,
  as a harder case, at the map's true θ, whose β·θ saturates the policy);
* *cold fit*: the fit from θ = 0 with no warm start and no restarts (what the previous fit cost).

Medians of ``--repeats`` (one run on the largest map), then the fitted exponent ``b`` of
``t ≈ a · n^b`` (least squares on log t against log n) for each column, and the load average.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from bench_core import BETA, interactive_problem, tables, world
from irldc_core.feedback import mlirldc
from irldc_core.likelihood import fit_table
from irldc_core.planning import soft_solve

COLUMNS = ("warm plain", "warm default", "cold solve", "cold solve θ*", "cold fit")


def median_seconds(run, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = run()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def measure(size, repeats):
    g = world(size)
    demos, crit = interactive_problem(g)
    t0 = time.perf_counter()
    prev = fit_table(g.mdp, tables(g, demos, crit[:-10]), BETA, restarts=0)
    cold_fit = time.perf_counter() - t0
    C = tables(g, demos, crit)
    pairs = np.concatenate([demos, crit[:, :2]])
    plain, _ = median_seconds(lambda: fit_table(g.mdp, C, BETA, prev.theta, warm=prev.solution, restarts=0),
                              repeats)
    default, fit = median_seconds(lambda: mlirldc(g.mdp, pairs, crit, BETA, 0.0, prev.theta, warm=prev.solution),
                                  repeats)
    cold, _ = median_seconds(lambda: soft_solve(g.mdp, prev.theta, BETA), repeats)
    hard, _ = median_seconds(lambda: soft_solve(g.mdp, g.true_theta, BETA), repeats)
    return g.n_states, {"warm plain": plain, "warm default": default, "cold solve": cold, "cold solve θ*": hard,
                        "cold fit": cold_fit}, fit


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 32, 100, 316])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"load average at the start: {os.getloadavg()[0]:.2f}")
    print(f"{'map':>8} {'states':>7} " + " ".join(f"{c + ' s':>15}" for c in COLUMNS) + "  restarts run, won")
    rows = []
    for size in args.sizes:
        repeats = 1 if size == max(args.sizes) and len(args.sizes) > 1 else args.repeats
        n, figures, fit = measure(size, repeats)
        rows.append((n, figures))
        print(f"{size}x{size:<4} {n:>7} " + " ".join(f"{figures[c]:>15.4f}" for c in COLUMNS)
              + f"  {fit.starts > 1}, {fit.best_start > 0}", flush=True)
        if len(rows) > 1:      # after every row: a run cut short still says what it measured
            summary(rows)
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")


def summary(rows):
    n = np.log([r[0] for r in rows])
    print(f"  fitted exponent b of t ≈ a·n^b over {len(rows)} maps: " + ", ".join(
        f"{c} {np.polyfit(n, np.log([r[1][c] for r in rows]), 1)[0]:.2f}" for c in COLUMNS))
    first, last = rows[0], rows[-1]
    print(f"  ratio largest/smallest ({last[0]} / {first[0]} states): " + ", ".join(
        f"{c} {last[1][c] / first[1][c]:.0f}×" for c in COLUMNS), flush=True)


if __name__ == "__main__":
    main()
