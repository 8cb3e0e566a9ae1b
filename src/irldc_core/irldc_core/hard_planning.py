"""Hard planning (ALGORITHM.md §8): policy evaluation, optimal ``Q*`` by policy iteration, and the sets
of optimal actions — for evaluation, the teachers and MLIRLDC's contradiction test. Re-exported by
:mod:`irldc_core.planning`.
"""

from __future__ import annotations

import warnings

import numpy as np

from .mdp import TabularMDP
from .planning import DENSE_MAX_STATES, ConvergenceWarning, LinearSolver

def policy_evaluation(mdp: TabularMDP, R, policy):
    """``V^π`` for reward ``R (n, k)`` and a policy given as ``(n, k)`` probabilities
    or ``(n,)`` action indices: the linear solve ``(I − γ P_π) V = R_π`` (§8)."""
    policy = _policy_table(mdp, policy)
    return LinearSolver(mdp, policy).solve(np.einsum("sa,sa->s", policy, R))


def _policy_table(mdp, policy):
    policy = np.asarray(policy)
    if policy.ndim == 1:
        table = np.zeros((mdp.n_states, mdp.n_actions))
        table[np.arange(mdp.n_states), policy.astype(int)] = 1.0
        return table
    return policy.astype(float)


def hard_q(mdp: TabularMDP, R, *, max_iter=200):
    """Optimal ``Q*`` for reward ``R (n, k)`` by policy iteration (exact solves).

    Returns ``(Q, policy)`` with ``policy (n,)`` the greedy action (lowest index on ties).
    """
    from . import _kernels
    R = np.asarray(R, dtype=float)
    n, k = R.shape
    if R.shape != (mdp.n_states, mdp.n_actions):
        raise ValueError(f"R: expected shape ({mdp.n_states}, {mdp.n_actions}), got {R.shape}")
    if int(max_iter) < 1:
        raise ValueError(f"max_iter: must be ≥ 1, got {max_iter}")
    policy = R.argmax(axis=1)
    if n <= DENSE_MAX_STATES and _kernels.COMPILED:     # the same iteration, compiled
        P = mdp.P
        Q, pol, done = _kernels.policy_iteration(P.indptr, P.indices, P.data, k, float(mdp.gamma),
                                                 np.ascontiguousarray(R), policy, int(max_iter))
        if done:
            return Q, pol
    if n > DENSE_MAX_STATES:      # a large map: value sweeps first, so that few exact solves remain
        policy = _swept_policy(mdp, R)
    for _ in range(max_iter):                           # from the start: the compiled call gave up
        V = policy_evaluation(mdp, R, policy)
        Q = R + mdp.gamma * (mdp.P @ V).reshape(n, k)
        best = Q.max(axis=1)
        # Keep the current action unless another is better beyond rounding: stops cycling on ties.
        current = Q[np.arange(n), policy]
        improve = best > current + 1e-10 * max(1.0, np.abs(best).max())
        if not improve.any():
            return Q, policy
        policy = np.where(improve, Q.argmax(axis=1), policy)
    warnings.warn("hard_q: policy iteration hit its cap", ConvergenceWarning, stacklevel=2)
    return Q, policy


def _swept_policy(mdp, R, rtol=1e-6, max_sweeps=2000):
    """The greedy policy after hard value sweeps ``V ← max_a (R + γ P V)`` from ``max_a R`` until the change
    is below ``rtol`` × |V|: policy iteration started there needs a few exact solves, where from the greedy
    policy of ``R`` it needs about as many as the map is wide (12 s on 100×100, each a sparse LU)."""
    n, k = R.shape
    V = R.max(axis=1)
    for _ in range(max_sweeps):
        Q = R + mdp.gamma * (mdp.P @ V).reshape(n, k)
        V_new = Q.max(axis=1)
        change = np.abs(V_new - V).max()
        V = V_new
        if change <= rtol * max(1.0, np.abs(V).max()):
            break
    return Q.argmax(axis=1)


def optimal_action_sets(Q, rtol=1e-8):
    """Boolean (n, k): the actions within rounding of the best in each state (ties kept)."""
    best = Q.max(axis=1, keepdims=True)
    return Q >= best - rtol * max(1.0, np.abs(Q).max())
