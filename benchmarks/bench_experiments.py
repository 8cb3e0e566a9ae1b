"""Benchmark: wall time of ``irldc-experiment all`` at --jobs 1 and --jobs 2 (run by hand, not a test).

    ./project run python benchmarks/bench_experiments.py --reps 5
    ./project run python benchmarks/bench_experiments.py --reps 100 --jobs 2     # the full paper run

Prints, per worker count, the wall time, the repetitions run (one repetition =
one method at one point of one study) and repetitions per second. Outputs are
not written; the numbers are the ones docs/RESULTS.md quotes.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

from irldc_core.experiments import STUDIES
from irldc_core.experiments.execution import open_executor, run_studies


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=5, help="repetitions per method and point (default: %(default)s)")
    p.add_argument("--jobs", type=int, nargs="+", default=[1, 2], help="worker counts to time (default: 1 2)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--studies", nargs="+", default=None, help="default: every study of 'all'")
    args = p.parse_args()
    studies = [STUDIES[n] for n in args.studies] if args.studies else [s for s in STUDIES.values() if s.in_all]
    n_tasks = sum(len(s.tasks(args.reps, args.seed)) for s in studies)
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}; "
          f"studies: {', '.join(s.name for s in studies)}; {args.reps} reps → {n_tasks} repetitions")
    print(f"{'jobs':>4}  {'wall s':>9}  {'reps/s':>7}")
    for jobs in args.jobs:
        t0 = time.perf_counter()
        with open_executor(jobs) as executor:
            run_studies(studies, reps=args.reps, seed=args.seed, executor=executor, show_progress=False)
        wall = time.perf_counter() - t0
        print(f"{jobs:>4}  {wall:>9.1f}  {n_tasks / wall:>7.2f}", flush=True)


if __name__ == "__main__":
    main()
