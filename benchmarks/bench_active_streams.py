"""Benchmark: active critiques at A5 on other interaction streams (issue 28's target: teacher level by 30).

    ./project run python benchmarks/bench_active_streams.py [--seeds 0 1 2 3] [--reps 100] [--budget 60]
        [--epsilon-mode estimate|known]

Fig. 4a's arm "IRLDC, active critiques" (``irldc-experiment compare-a5 --method "IRLDC, active critiques"``
with ``--seed``: the same tasks, so the same numbers) on each base seed, with the learner's
``epsilon_mode`` (``estimate``, the default learner; ``known``, told ε = 0: the learner before
issue 28). Prints, per seed, the mean normalised score at 20, 30 and 40 critiques, where the mean
first reaches 0.98 and the runs at 0.98 by 30.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from irldc_core.experiments import STUDIES
from irldc_core.experiments.grid import run_grid_task
from irldc_core.experiments.paper import ACTIVE


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    p.add_argument("--reps", type=int, default=100)
    p.add_argument("--budget", type=int, default=60)
    p.add_argument("--epsilon-mode", choices=("estimate", "known"), default="estimate")
    args = p.parse_args(argv)
    print(f"active critiques at A5, {args.reps} repetitions per seed, epsilon_mode {args.epsilon_mode}\n")
    print("| seed | mean at 20 | 30 | 40 | mean ≥ 0.98 at | runs ≥ 0.98 at 30 | seconds |")
    print("|---|---|---|---|---|---|---|")
    for seed in args.seeds:
        t0 = time.perf_counter()
        tasks = [t for t in STUDIES["compare-a5"].tasks(args.reps, seed, args.budget) if t.method == ACTIVE]
        by = {}
        for task in tasks:
            task = task._replace(options=tuple(sorted(dict(task.options, epsilon_mode=args.epsilon_mode).items())))
            for row in run_grid_task(task):
                by.setdefault(row.critiques, []).append(row.normalised)
        budgets = sorted(by)
        means = {b: float(np.mean(by[b])) for b in budgets}
        reach = next((b for b in budgets if means[b] >= 0.98), None)
        print(f"| {seed} | {means[20]:.3f} | {means[30]:.3f} | {means[40]:.3f} | "
              f"{reach if reach is not None else 'not within %d' % args.budget} | "
              f"{int(np.sum(np.array(by[30]) >= 0.98))} | {time.perf_counter() - t0:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
