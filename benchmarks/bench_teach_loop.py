"""Benchmark: irldc-teach's learning curve through the graph's loop and estimator (issue 30) against the
simulated loop it replaced (:func:`irldc_core.framework.run_teaching` with :class:`IRLDCLearner`, as
irldc-teach ran until 81b0321), on the same seeds, side by side.

    ./project run python benchmarks/bench_teach_loop.py [--seeds 20] [--first-seed 0] [--point A5]
        [--exploration probabilistic] [--epsilon 0]

Per arm: the mean normalised score at 0, 10, 20, 30, 50, 100 and 300 critiques, the mean critiques until
0.98 is first reached (the budget when never), and the wall seconds of all seeds.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from irldc_core import GridWorld
from irldc_core.cli import teach
from irldc_core.estimator import DEFAULTS, parameters
from irldc_core.evaluation import Scorer
from irldc_core.framework import IRLDCLearner, run_teaching
from irldc_core.points import parse_point
from irldc_core.teachers import SimulatedTeacher, demonstrations, optimal_actions
from irldc_core.teaching.local import open_local_session

MARKS = (0, 10, 20, 30, 50, 100, 300)


class _Bar:
    n = 0

    def update(self, k):
        self.n += k


def curves(arm, world, seed, point, budget, exploration, epsilon, folder):
    """``(critiques, scores)`` of one run of ``arm`` ("before" or "graph"), as irldc-teach seeds it."""
    scorer = Scorer(world.mdp, world.true_theta)
    optimal = optimal_actions(world.mdp, world.true_theta)
    rng = np.random.default_rng(seed)
    demos = demonstrations(world, optimal, point.steps, point.optimality, rng)
    teacher = SimulatedTeacher(optimal, epsilon, rng=rng.integers(2**32))
    if arm == "before":
        learner = IRLDCLearner(world.mdp, beta=DEFAULTS["beta"], epsilon=epsilon, demo_weight=DEFAULTS["demo_weight"])
        run = run_teaching(world, learner, teacher, demos.pairs, budget=budget, batch=DEFAULTS["batch"],
                           exploration=exploration, scorer=scorer, rng=rng.integers(2**32))
        return run.curve()
    session = open_local_session(world, parameters({"epsilon": epsilon}), folder, "bench")
    records = teach(world, session, demos.pairs, teacher, budget, exploration, rng, scorer, _Bar())
    return np.array([r[0] for r in records]), np.array([r[1] for r in records])


def at(crit, score, c):
    """The score of the last update with at most ``c`` critiques."""
    return score[np.searchsorted(crit, c, side="right") - 1]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--first-seed", type=int, default=0)
    p.add_argument("--point", default="A5")
    p.add_argument("--budget", type=int, default=300)
    p.add_argument("--exploration", default="probabilistic")
    p.add_argument("--epsilon", type=float, default=0.0)
    args = p.parse_args()
    world, point = GridWorld(), parse_point(args.point)
    print(f"irldc-teach's curve, seeds {args.first_seed}..{args.first_seed + args.seeds - 1}, point {point.name}, {args.exploration}, ε = {args.epsilon}")
    print(f"{'arm':<8}" + "".join(f"{c:>8d}" for c in MARKS) + f"{'to 0.98':>9}{'seconds':>9}")
    with tempfile.TemporaryDirectory() as tmp:
        for arm in ("before", "graph"):
            t0 = time.perf_counter()
            rows, first = [], []
            for seed in range(args.first_seed, args.first_seed + args.seeds):
                crit, score = curves(arm, world, seed, point, args.budget, args.exploration, args.epsilon,
                                     Path(tmp) / arm)
                rows.append([at(crit, score, c) for c in MARKS])
                hit = np.flatnonzero(score >= 0.98)
                first.append(crit[hit[0]] if len(hit) else args.budget)
            mean = np.mean(rows, axis=0)
            se = np.std(first, ddof=1) / np.sqrt(len(first)) if len(first) > 1 else float("nan")
            print(f"{arm:<8}" + "".join(f"{v:>8.3f}" for v in mean) + f"{np.mean(first):>9.1f}"
                  f"{time.perf_counter() - t0:>9.1f}   (to 0.98: ± {se:.1f} s.e.)")


if __name__ == "__main__":
    main()
