"""Search random maps and θ for a soft fixed point on which the project's solvers disagree.

    ./project run nice -n 10 python benchmarks/search_fixed_points.py [--seconds 600] [--sizes 8 10 12 40]

The project computes the limit of the §2 sweeps from the start (irldc_core.sweeps, "Which fixed point";
docs/LIBRARY.md). For random ``GridWorld.random`` maps of the given sizes, θ ~ N(0, s²) with s in
{0.3, 1, 3, 10}, β in {1, 5, 20}, each solved cold and warm (from the solution at a θ nearby), it compares
Newton (compiled on a dense map), Newton on the scipy path (``_kernels.COMPILED`` off) and the sweeps
(``method="sweep"``, the definition; test/core/test_fixed_point.py's ``disagreement``) and prints every case whose Q differ by more than ``AGREE`` relative
(or where one did not converge), then the count. The cases it finds belong in
test/core/test_fixed_point.py as regression tests.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from irldc_core import GridWorld
from irldc_core.planning import ConvergenceWarning, soft_solve

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test" / "core"))
from test_fixed_point import AGREE, disagreement  # noqa: E402 -- the suite's comparison, one of each

def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=600.0)
    ap.add_argument("--sizes", type=int, nargs="+", default=[8, 10, 12])
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    tried = found = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < args.seconds:
        size, map_seed = int(rng.choice(args.sizes)), int(rng.integers(1000))
        scale, beta = float(rng.choice([0.3, 1.0, 3.0, 10.0])), float(rng.choice([1.0, 5.0, 20.0]))
        theta = scale * rng.normal(size=5)
        world = GridWorld.random(size, size, seed=map_seed)
        near = theta + 0.05 * scale * rng.normal(size=5)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            warm = soft_solve(world.mdp, near, beta, method="sweep", tol=1e-12, jacobian=False).V
        for start, V0 in (("cold", None), ("warm", warm)):
            tried += 1
            worst, converged = disagreement(world, theta, beta, V0)
            if worst > AGREE or not converged:
                found += 1
                print(f"{start}: GridWorld.random({size}, {size}, seed={map_seed}), beta {beta}, "
                      f"theta {np.round(theta, 4).tolist()}, near {np.round(near, 4).tolist()}: "
                      f"|ΔQ| {worst:.1e}, converged {converged}", flush=True)
    print(f"{tried} solves compared in {time.perf_counter() - t0:.0f} s; {found} disagreements")


if __name__ == "__main__":
    main()
