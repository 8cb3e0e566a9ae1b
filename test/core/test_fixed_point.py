"""Which soft fixed point the project computes (irldc_core.sweeps, "Which fixed point"; docs/LIBRARY.md):
the limit of the §2 sweeps from the start. Newton (compiled and on the scipy path) and the sweeps agree on
it, on the cases where Newton from V = 0 once ended at another attracting fixed point (found by
benchmarks/search_fixed_points.py) and on a short search of random maps and θ."""

import warnings

import numpy as np
import pytest

from irldc_core import GridWorld, _kernels, planning
from irldc_core.planning import ConvergenceWarning, soft_solve
from test_planning_gradients import central_diff

AGREE = 1e-7


def disagreement(world, theta, beta, warm=None):
    """``(max relative |ΔQ| against the sweeps, every solver converged)`` for one problem."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        ref = soft_solve(world.mdp, theta, beta, method="sweep", tol=1e-12, jacobian=False, warm=warm)
        fast = soft_solve(world.mdp, theta, beta, tol=1e-12, jacobian=False, warm=warm)
        compiled = _kernels.COMPILED
        _kernels.COMPILED = False
        try:
            plain = soft_solve(world.mdp, theta, beta, tol=1e-12, jacobian=False, warm=warm)
        finally:
            _kernels.COMPILED = compiled
    scale = max(1.0, np.abs(ref.Q).max())
    worst = max(np.abs(fast.Q - ref.Q).max(), np.abs(plain.Q - ref.Q).max()) / scale
    return float(worst), bool(ref.converged and fast.converged and plain.converged)



# (map size, map seed, β, θ): Newton from V = 0 and the sweeps from V = 0 ended 1e-2 apart in Q (21 Dec 2026;
# θ rounded to 4 digits since: Newton from V = 0 still ends 0.15–3 apart on all but the first). The sixth
# disagreed also with Newton after sweeps to 1e-3 (0.54 apart): planning.SWEEP_UNTIL is 1e-5 since.
FOUND = [
    (8, 432, 5.0, [0.7392, -0.5113, 1.8267, 0.29, -0.1026]),
    (8, 420, 1.0, [0.2299, 1.6304, -0.3668, 5.5886, -2.4599]),
    (12, 685, 20.0, [-0.242, -0.286, -0.5446, 0.0665, 0.3134]),
    (10, 521, 20.0, [0.1235, -0.641, 0.4383, 0.0319, -0.0425]),
    (12, 525, 1.0, [-2.9665, 1.6166, -15.5503, -5.2166, -9.5881]),
    (12, 610, 5.0, [12.9063, -22.884, -13.8892, 8.5853, 12.5361]),
    (12, 673, 20.0, [-0.328, 0.1528, -0.0727, 0.0114, 0.1188]),
]


@pytest.mark.parametrize("size, seed, beta, theta", FOUND)
def test_newton_and_the_sweeps_agree_where_they_once_did_not(size, seed, beta, theta):
    world = GridWorld.random(size, size, seed=seed)
    worst, converged = disagreement(world, np.array(theta), beta)
    assert converged and worst <= AGREE, worst


# (map size, map seed, β, θ, the θ of the warm start): found by the search (seed 11) with two cheaper rules
# for warm starts — Newton at once, or sweeps to 1e-3 first — which ended 4.5e-3 and 6.2e-3 (ΔQ) from the
# sweeps' fixed point; a warm start on a dense map sweeps to 1e-5 since.
FOUND_WARM = [
    (12, 334, 1.0, [9.6102, 7.5609, -5.5477, 14.4637, -12.9946], [9.8907, 7.6115, -5.1547, 13.7122, -13.5624]),
    (10, 144, 1.0, [-0.0205, 2.6661, 11.0901, -3.8423, 0.2372], [0.8998, 2.5332, 10.7635, -3.7811, 0.7466]),
]


@pytest.mark.parametrize("size, seed, beta, theta, near", FOUND_WARM)
def test_from_a_warm_start_newton_and_the_sweeps_agree_where_cheaper_rules_did_not(size, seed, beta, theta, near):
    world = GridWorld.random(size, size, seed=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        warm = soft_solve(world.mdp, np.array(near), beta, method="sweep", tol=1e-12, jacobian=False).V
    worst, converged = disagreement(world, np.array(theta), beta, warm)
    assert converged and worst <= AGREE, worst


def test_newton_alone_from_zero_ends_elsewhere_there_so_the_rule_matters():
    size, seed, beta, theta = FOUND[2]
    world = GridWorld.random(size, size, seed=seed)
    R = world.mdp.reward(np.array(theta))
    raw = planning._accelerated(world.mdp, R, beta, np.zeros(world.n_states), None, 1e-12, 100, False)
    ref = soft_solve(world.mdp, np.array(theta), beta, method="sweep", tol=1e-12, jacobian=False)
    assert raw.converged and np.abs(raw.Q - ref.Q).max() > 1e-3          # another fixed point
    # both attracting: the rule, not the stability, tells them apart
    for sol in (raw, ref):
        W = sol.pi * (1.0 + beta * (sol.Q - sol.V[:, None]))
        J = world.mdp.gamma * np.einsum("sa,sat->st", W, world.mdp.dense_transitions())
        assert np.abs(np.linalg.eigvals(J)).max() < 1.0


def test_the_jacobian_at_the_chosen_fixed_point_matches_finite_differences():
    size, seed, beta, theta = FOUND[2]
    world = GridWorld.random(size, size, seed=seed)
    theta = np.array(theta)
    sol = soft_solve(world.mdp, theta, beta, tol=1e-13)
    fd = central_diff(lambda t: soft_solve(world.mdp, t, beta, tol=1e-13, jacobian=False, warm=sol).Q, theta, 1e-6)
    np.testing.assert_allclose(sol.dQ, fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())


def test_a_short_search_finds_no_disagreement():
    """benchmarks/search_fixed_points.py's search, 60 problems cold and warm (it found 16 in 3 000 before the
    rule; the longer search is the benchmark's)."""
    rng = np.random.default_rng(2026)
    for _ in range(60):
        world = GridWorld.random(8, 8, seed=int(rng.integers(1000)))
        scale, beta = float(rng.choice([0.3, 1.0, 3.0])), float(rng.choice([1.0, 5.0, 20.0]))
        theta = scale * rng.normal(size=5)
        warm = soft_solve(world.mdp, theta + 0.05 * scale * rng.normal(size=5), beta, jacobian=False)
        for V0 in (None, warm.V):
            worst, converged = disagreement(world, theta, beta, V0)
            assert converged and worst <= AGREE, (theta, beta, worst)


def test_a_large_map_solves_to_the_sweeps_fixed_point_cold_and_warm():
    world = GridWorld.random(35, 35, seed=4)
    theta = np.array([0.36, 0.27, -0.2, -0.1, 0.29])
    assert world.n_states > planning.DENSE_MAX_STATES and _kernels.COMPILED in (True, False)
    near = soft_solve(world.mdp, theta * 1.05, 5.0, jacobian=False)
    for V0 in (None, near.V):
        worst, converged = disagreement(world, theta, 5.0, V0)
        assert converged and worst <= AGREE, worst


def test_the_random_50x50_map_at_its_true_theta_cold_solves_to_the_sweeps_fixed_point():
    """bench_core.py section 2's case (the 100×100 one alike): with sweeps to 1e-3 before Newton, Newton
    ended 2.4e-3 (relative ΔQ) from the sweeps' fixed point; the cold start sweeps to 1e-5 since."""
    world = GridWorld.random(50, 50, seed=1)
    newton = soft_solve(world.mdp, world.true_theta, 5.0, tol=1e-12, jacobian=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        ref = soft_solve(world.mdp, world.true_theta, 5.0, tol=1e-10, method="sweep", jacobian=False)
    assert newton.converged and np.abs(newton.Q - ref.Q).max() / np.abs(ref.Q).max() < 1e-7
