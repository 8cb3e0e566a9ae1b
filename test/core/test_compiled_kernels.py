"""The compiled dense solvers (irldc_core._kernels) against the numpy/scipy paths they replace.

Each compiled kernel runs the same iteration as the Python code beside it (planning's guarded
Newton for §2, hard_q's policy iteration for §8, active's steering sweeps); with
``_kernels.COMPILED`` off the Python path runs, so the two are compared on the same inputs.
"""

import numpy as np
import pytest

from irldc_core import GridWorld, _kernels, active, planning
from irldc_core.likelihood import fit_table

from test_planning_gradients import random_mdp


@pytest.fixture
def python_path(monkeypatch):
    """Run a callable with the compiled kernels switched off."""
    def run(fn, *args, **kwargs):
        with monkeypatch.context() as m:
            m.setattr(_kernels, "COMPILED", False)
            return fn(*args, **kwargs)
    return run


def worlds():
    return [GridWorld(), random_mdp(60, 4, 3, 3)[0], random_mdp(30, 6, 5, 8, gamma=0.97)[0]]


def test_this_machine_runs_the_compiled_kernels():
    assert _kernels.COMPILED         # numba is in requirements.txt; without it the tests below compare a path with itself


@pytest.mark.parametrize("world", range(3))
@pytest.mark.parametrize("beta", [0.5, 5.0, 40.0])
def test_compiled_newton_reaches_the_scipy_fixed_point_and_jacobian(world, beta, python_path):
    w = worlds()[world]
    mdp = w.mdp if isinstance(w, GridWorld) else w
    rng = np.random.default_rng(world)
    for theta in (np.zeros(mdp.n_features), rng.normal(size=mdp.n_features), 3 * rng.normal(size=mdp.n_features)):
        fast = planning.soft_solve(mdp, theta, beta)
        slow = python_path(planning.soft_solve, mdp, theta, beta)
        assert fast.converged and slow.converged
        assert isinstance(fast.factor, planning.DenseFactors)
        scale = max(1.0, np.abs(slow.Q).max())
        assert np.abs(fast.Q - slow.Q).max() <= 1e-9 * scale
        assert np.abs(fast.V - slow.V).max() <= 1e-9 * scale
        assert np.abs(fast.log_pi - slow.log_pi).max() <= 1e-8 * max(1.0, beta * scale)
        assert np.abs(fast.dQ - slow.dQ).max() <= 1e-7 * max(1.0, np.abs(slow.dQ).max())


def test_a_warm_start_reuses_the_factors_and_ends_at_the_cold_solution():
    mdp, rng = random_mdp(80, 4, 3, 11)
    theta = rng.normal(size=3)
    prev = planning.soft_solve(mdp, theta, 5.0)
    step = theta + 1e-3 * rng.normal(size=3)
    lu, piv = prev.factor.lu.copy(), prev.factor.piv.copy()
    far = planning.soft_solve(mdp, -3 * theta, 5.0, warm=prev)       # its chord steps fail: refactorised
    assert far.converged and far.factor.lu is not prev.factor.lu
    np.testing.assert_array_equal(prev.factor.lu, lu)                  # the warm start's factors untouched
    np.testing.assert_array_equal(prev.factor.piv, piv)
    warm = planning.soft_solve(mdp, step, 5.0, warm=prev)
    cold = planning.soft_solve(mdp, step, 5.0)
    assert warm.converged and warm.iterations <= cold.iterations
    np.testing.assert_allclose(warm.Q, cold.Q, rtol=0, atol=1e-9 * max(1.0, np.abs(cold.Q).max()))
    np.testing.assert_allclose(warm.dQ, cold.dQ, rtol=0, atol=1e-7 * max(1.0, np.abs(cold.dQ).max()))
    # factors of another MDP of the same size are never used as chord steps for this one
    other, _ = random_mdp(80, 4, 3, 12)
    foreign = planning.soft_solve(other, theta, 5.0)
    np.testing.assert_allclose(planning.soft_solve(mdp, step, 5.0, warm=foreign._replace(V=prev.V)).Q, cold.Q,
                               rtol=0, atol=1e-9 * max(1.0, np.abs(cold.Q).max()))


def test_a_failed_compiled_newton_hands_over_to_the_general_solver(python_path):
    from irldc_core import ConvergenceWarning
    mdp, rng = random_mdp(12, 3, 2, 1)
    theta = rng.normal(size=2)
    # no Newton step allowed from the sweeps' iterate (residual 1e-3·|V|): the compiled call gives up and
    # the general path runs under the same cap, exactly as without the kernels
    with pytest.warns(ConvergenceWarning):
        fast = planning.soft_solve(mdp, theta, 3.0, max_iter=0)
    with pytest.warns(ConvergenceWarning):
        slow = python_path(planning.soft_solve, mdp, theta, 3.0, max_iter=0)
    assert not fast.converged and fast.iterations == slow.iterations
    np.testing.assert_array_equal(fast.Q, slow.Q)


def test_a_fit_is_the_same_either_way(python_path):
    world = GridWorld()
    rng = np.random.default_rng(4)
    C = rng.poisson(0.3, size=(world.n_states, world.n_actions)).astype(float)
    fast = fit_table(world.mdp, C, 5.0, seed=3)
    slow = python_path(fit_table, world.mdp, C, 5.0, seed=3)
    np.testing.assert_allclose(fast.theta, slow.theta, rtol=0, atol=1e-7)
    assert fast.best_start == slow.best_start


def test_the_warm_factors_serve_chord_steps(python_path):
    """Called directly, the kernel says how many factorisations it made: near the warm solution only
    the one for dV; without warm factors at least one more for the Newton steps."""
    mdp, rng = random_mdp(80, 4, 3, 11)
    theta = rng.normal(size=3)
    prev = planning.soft_solve(mdp, theta, 5.0)
    P, R = mdp.P, np.ascontiguousarray(mdp.reward(theta + 1e-4 * rng.normal(size=3)))
    none = (np.empty((0, 0)), np.empty(0, dtype=_kernels.PIVOT_DTYPE))
    runs = {}
    for name, (lu, piv) in (("warm", (prev.factor.lu, prev.factor.piv)), ("none", none)):
        out = _kernels.newton_dense(P.indptr, P.indices, P.data, mdp.n_actions, mdp.gamma, 5.0, R, prev.V, lu, piv,
                                    1e-10, 40, planning.NONMONOTONE, mdp.features, True)
        assert out[0], name
        runs[name] = out
    assert runs["warm"][-1] == 1 and runs["none"][-1] >= 2
    np.testing.assert_allclose(runs["warm"][3], runs["none"][3], rtol=0, atol=1e-9 * max(1.0, np.abs(prev.Q).max()))


def test_the_blocked_lu_solve_is_the_column_by_column_one():
    """dV's right-hand sides in one pass over the factors (_lu_solve_many): bit for bit _lu_solve's."""
    mdp, rng = random_mdp(80, 4, 3, 12)
    sol = planning.soft_solve(mdp, rng.normal(size=3), 5.0)
    B = rng.normal(size=(80, 5))
    one = np.column_stack([_kernels._lu_solve(sol.factor.lu, sol.factor.piv, B[:, c].copy()) for c in range(5)])
    np.testing.assert_array_equal(_kernels._lu_solve_many(sol.factor.lu, sol.factor.piv, B.copy()), one)


def test_the_one_call_solve_is_the_python_rule(python_path):
    """_kernels.solve_dense runs planning._newton's rule (sweeps, Newton, drift bound) in one call: cold and
    warm, it ends where the general path ends."""
    mdp, rng = random_mdp(60, 4, 3, 13)
    theta = rng.normal(size=3)
    near = planning.soft_solve(mdp, theta + 0.3 * rng.normal(size=3), 5.0)
    for warm in (None, near.V, near):
        fast = planning.soft_solve(mdp, theta, 5.0, warm=warm, tol=1e-12)
        slow = python_path(planning.soft_solve, mdp, theta, 5.0, warm=warm, tol=1e-12)
        assert fast.converged and slow.converged
        np.testing.assert_allclose(fast.Q, slow.Q, rtol=0, atol=1e-10 * np.abs(slow.Q).max())
        np.testing.assert_allclose(fast.dQ, slow.dQ, rtol=0, atol=1e-8 * np.abs(slow.dQ).max())


def chain(n=300, gamma=0.99):
    """A corridor: action 1 steps right, 0 left; reward only at the far end (policy iteration from the
    immediate reward's argmax needs about n improvements)."""
    from irldc_core import TabularMDP
    T = np.zeros((n, 2, n))
    for s in range(n):
        T[s, 0, max(s - 1, 0)] = 1.0
        T[s, 1, min(s + 1, n - 1)] = 1.0
    phi = np.zeros((n, 2, 1))
    phi[n - 1, :, 0] = 1.0
    return TabularMDP(T, phi, gamma, np.full(n, 1.0 / n))


def test_policy_iteration_at_its_cap_warns_and_ends_where_the_python_loop_ends(python_path):
    from irldc_core import ConvergenceWarning
    mdp = chain()
    R = mdp.reward(np.ones(1))
    for cap in (3, 200):
        with pytest.warns(ConvergenceWarning, match="cap"):
            Q, policy = planning.hard_q(mdp, R, max_iter=cap)
        with pytest.warns(ConvergenceWarning, match="cap"):
            Q0, policy0 = python_path(planning.hard_q, mdp, R, max_iter=cap)
        np.testing.assert_array_equal(policy, policy0)
        np.testing.assert_allclose(Q, Q0, rtol=0, atol=1e-9 * max(1.0, np.abs(Q0).max()))
    Q, policy = planning.hard_q(mdp, R, max_iter=400)
    assert (policy[:-1] == 1).all()
    with pytest.raises(ValueError, match="max_iter"):
        planning.hard_q(mdp, R, max_iter=0)


@pytest.mark.parametrize("world", range(3))
def test_compiled_policy_iteration_gives_hard_q_of_the_python_loop(world, python_path):
    w = worlds()[world]
    mdp = w.mdp if isinstance(w, GridWorld) else w
    rng = np.random.default_rng(10 + world)
    P = mdp.P
    for _ in range(5):
        R = mdp.reward(rng.normal(size=mdp.n_features))
        _, _, done = _kernels.policy_iteration(P.indptr, P.indices, P.data, mdp.n_actions, mdp.gamma,
                                               np.ascontiguousarray(R), R.argmax(axis=1), 200)
        assert done                      # the compiled loop itself converged (not the fallback)
        Q, policy = planning.hard_q(mdp, R)
        Q0, policy0 = python_path(planning.hard_q, mdp, R)
        np.testing.assert_array_equal(policy, policy0)
        np.testing.assert_allclose(Q, Q0, rtol=0, atol=1e-9 * max(1.0, np.abs(Q0).max()))
        np.testing.assert_array_equal(planning.optimal_action_sets(Q), planning.optimal_action_sets(Q0))


def test_compiled_optimal_sets_of_the_draws_match_the_batched_numpy_ones(python_path):
    world = GridWorld()
    rng = np.random.default_rng(2)
    thetas = world.true_theta + 0.5 * rng.normal(size=(24, world.mdp.n_features))
    start = planning.hard_q(world.mdp, world.mdp.reward(world.true_theta))[1]
    P = world.mdp.P
    R = np.einsum("sam,jm->jsa", world.mdp.features, thetas)
    _, done = _kernels.policy_iteration_many(P.indptr, P.indices, P.data, world.n_actions, world.mdp.gamma, R,
                                             np.tile(start, (len(thetas), 1)), 100)
    assert done.all()                    # the compiled loop itself converged (not the fallback)
    for bad in (np.full(world.n_states, world.n_actions), start[:-1], start.astype(float)):
        with pytest.raises(ValueError, match="start"):
            active.optimal_sets(world.mdp, thetas, start=bad)
    for kwargs in ({}, {"start": start}):
        fast = active.optimal_sets(world.mdp, thetas, **kwargs)
        slow = python_path(active.optimal_sets, world.mdp, thetas, **kwargs)
        np.testing.assert_array_equal(fast, slow)
        for j in range(0, 24, 6):        # and each draw's sets are hard planning's
            Q = planning.hard_q(world.mdp, world.mdp.reward(thetas[j]))[0]
            np.testing.assert_array_equal(fast[j], planning.optimal_action_sets(Q))


@pytest.mark.parametrize("discount", [0.5, 0.8, 0.95])
def test_compiled_steering_sweeps_match_the_numpy_ones(discount, python_path):
    world = GridWorld()
    rng = np.random.default_rng(7)
    info = rng.random((world.n_states, world.n_actions)) * (rng.random((world.n_states, 1)) < 0.3)
    ends = active.absorbing_states(world.mdp)
    assert ends.any()
    for restart in (None, ends):
        U, V = active.steer(world.mdp, info, discount, restart=restart)
        U0, V0 = python_path(active.steer, world.mdp, info, discount, restart=restart)
        np.testing.assert_allclose(U, U0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(V, V0, rtol=0, atol=1e-12)
        warm = rng.random(world.n_states)             # from a warm V, to the same fixed point
        U1, V1 = active.steer(world.mdp, info, discount, restart=restart, warm=warm)
        U2, V2 = python_path(active.steer, world.mdp, info, discount, restart=restart, warm=warm)
        np.testing.assert_allclose(U1, U2, rtol=0, atol=1e-12)
        np.testing.assert_allclose(V1, V0, rtol=0, atol=1e-4)


def test_steering_never_calls_a_nan_converged_and_refuses_bad_shapes(python_path):
    world = GridWorld()
    info = np.zeros((world.n_states, world.n_actions))
    info[5, 1] = np.nan
    U, V = active.steer(world.mdp, info, 0.8, max_iter=50)
    U0, V0 = python_path(active.steer, world.mdp, info, 0.8, max_iter=50)
    np.testing.assert_array_equal(np.isnan(U), np.isnan(U0))
    assert np.isnan(V).sum() == np.isnan(V0).sum() > 1
    for bad in ({"max_iter": 0}, {"restart": np.ones(3, dtype=bool)}, {"warm": np.zeros(3)}):
        with pytest.raises(ValueError):
            active.steer(world.mdp, np.zeros((world.n_states, world.n_actions)), 0.8, **bad)
    with pytest.raises(ValueError, match="info"):
        active.steer(world.mdp, np.zeros((3, world.n_actions)), 0.8)


def test_warm_up_compiles_every_kernel_a_session_uses_and_says_so():
    """``./project setup`` runs ``python -m irldc_core.warm_up``; afterwards a session's first fit
    loads the kernels from numba's cache instead of compiling them."""
    import subprocess
    import sys
    proc = subprocess.run([sys.executable, "-m", "irldc_core.warm_up"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    (line,) = proc.stdout.splitlines()
    assert line.startswith("irldc_core.warm_up: kernels compiled and cached in ")
