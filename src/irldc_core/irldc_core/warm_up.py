"""``python -m irldc_core.warm_up``: compile and cache the numba kernels (``./project setup`` runs it).

Each compiled kernel of :mod:`irldc_core._kernels` is called once through the public code that
uses it, on the shipped 10 × 10 grid, so the signatures cached are those a session needs:
soft planning cold and warm (§2), hard planning (§8), and the active rule's optimal sets and
steering sweeps. Without numba it does nothing and says so.
"""

from __future__ import annotations

import sys
import time

import numpy as np


def main() -> int:
    t0 = time.perf_counter()
    from . import _kernels, active
    from .domains.gridworld import GridWorld
    from .planning import hard_q, soft_solve

    if not _kernels.COMPILED:
        print("irldc_core.warm_up: numba's compiled path is not available here; nothing to compile")
        return 0
    world = GridWorld()
    mdp, theta = world.mdp, world.true_theta
    cold = soft_solve(mdp, theta, 5.0)
    soft_solve(mdp, theta * 1.01, 5.0, warm=cold)
    soft_solve(mdp, theta, 5.0, jacobian=False)
    start = hard_q(mdp, mdp.reward(theta))[1]
    draws = np.tile(theta, (2, 1))
    active.optimal_sets(mdp, draws)
    active.optimal_sets(mdp, draws, start=start)
    info = np.zeros((mdp.n_states, mdp.n_actions))
    active.steer(mdp, info, 0.8, restart=active.absorbing_states(mdp))
    print(f"irldc_core.warm_up: kernels compiled and cached in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
