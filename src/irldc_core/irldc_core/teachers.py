"""Simulated teachers and non-optimal demonstrations (ALGORITHM.md §11).

The teacher knows the true θ*, so its optimal action set (with ties) comes from
hard planning under ``R*``. It critiques a learner action ``good`` if the action
is optimal and ``bad`` otherwise, flipped with probability ``ε`` (the true
feedback error); it may give negative critiques only, and may critique only
with probability ``p_critique``.

Demonstrations start from ``μ0`` and stop at the goal or after ``max_len``
steps. Two error models for a demonstration of optimality degree ``o``:
``habitual`` **(project rule, default)**: fixed wrong habits — in a share
``1 − o`` of the states a fixed non-optimal action, elsewhere a fixed optimal
one; ``random``: at each step an optimal action with probability ``o``, a
random non-optimal one otherwise. Trajectories are kept when their realised
optimality is within ``tolerance`` of ``o``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .planning import hard_q, optimal_action_sets


def optimal_actions(mdp, theta_true):
    """Boolean ``(n, k)``: the teacher's optimal actions under ``R*`` (ties kept)."""
    Q, _ = hard_q(mdp, mdp.reward(theta_true))
    return optimal_action_sets(Q)


class SimulatedTeacher:
    """Critiques ``(s, a)`` from the optimal action set ``optimal (n, k)``."""

    def __init__(self, optimal, epsilon=0.0, *, negative_only=False, p_critique=1.0, rng=None):
        if not 0.0 <= epsilon <= 1.0:
            raise ValueError(f"epsilon: must be a probability, got {epsilon}")
        if not 0.0 <= p_critique <= 1.0:
            raise ValueError(f"p_critique: must be a probability, got {p_critique}")
        self.optimal = np.asarray(optimal, dtype=bool)
        self.epsilon = float(epsilon)
        self.negative_only = bool(negative_only)
        self.p_critique = float(p_critique)
        self.rng = np.random.default_rng(rng)

    def critique(self, state, action):
        """``+1``, ``-1`` or ``None`` (no critique given)."""
        if self.p_critique < 1.0 and self.rng.random() >= self.p_critique:
            return None
        value = 1 if self.optimal[state, action] else -1
        if self.epsilon > 0.0 and self.rng.random() < self.epsilon:
            value = -value
        if self.negative_only and value > 0:
            return None
        return value


class Demonstrations(NamedTuple):
    pairs: np.ndarray        # (N, 2) state, action
    next_states: np.ndarray  # (N,)
    optimality: float        # realised share of optimal actions


def teacher_policy_table(optimal, optimality, rng, *, model="habitual", terminal=None):
    """``(n,)`` fixed action per state for the habitual model (optimal in a share ``o``)."""
    optimal = np.asarray(optimal, dtype=bool)
    n, k = optimal.shape
    table = np.array([rng.choice(np.flatnonzero(row)) for row in optimal])
    if model != "habitual" or optimality >= 1.0:
        return table
    candidates = np.flatnonzero(~optimal.all(axis=1) & (True if terminal is None else ~terminal))
    n_habits = int(round((1.0 - optimality) * len(candidates)))
    for s in rng.choice(candidates, size=n_habits, replace=False):
        table[s] = rng.choice(np.flatnonzero(~optimal[s]))
    return table


def demonstrations(env, optimal, n_steps, optimality, rng, *, model="habitual", max_len=50,
                   tolerance=0.1, max_tries=2000):
    """``n_steps`` demonstration pairs of optimality degree ``optimality`` (§11).

    ``env`` offers ``sample_start(rng)``, ``step(s, a, rng)``, ``is_terminal(s)``.
    """
    if model not in ("habitual", "random"):
        raise ValueError(f"model: expected 'habitual' or 'random', got {model!r}")
    optimal = np.asarray(optimal, dtype=bool)
    terminal = np.array([env.is_terminal(s) for s in range(optimal.shape[0])])
    table = teacher_policy_table(optimal, optimality, rng, model=model, terminal=terminal)
    kept, fallback = [], []
    total = 0
    for _ in range(max_tries):
        if total >= n_steps:
            break
        traj = _rollout(env, optimal, table, optimality, rng, model, max_len)
        if not traj:
            continue
        share = np.mean([optimal[s, a] for s, a, _ in traj])
        if abs(share - optimality) <= tolerance + 1e-12:
            kept.append(traj)
            total += len(traj)
        else:
            fallback.append((abs(share - optimality), traj))
    if total < n_steps:          # not enough near o: take the closest of the rest
        for _, traj in sorted(fallback, key=lambda t: t[0]):
            kept.append(traj)
            total += len(traj)
            if total >= n_steps:
                break
    steps = [step for traj in kept for step in traj][:n_steps]
    if not steps:
        return Demonstrations(np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int64), 1.0)
    arr = np.array(steps, dtype=np.int64)
    return Demonstrations(arr[:, :2], arr[:, 2], float(np.mean(optimal[arr[:, 0], arr[:, 1]])))


def _rollout(env, optimal, table, optimality, rng, model, max_len):
    s = env.sample_start(rng)
    traj = []
    while not env.is_terminal(s) and len(traj) < max_len:
        if model == "habitual":
            a = int(table[s])
        elif rng.random() < optimality or optimal[s].all():
            a = int(rng.choice(np.flatnonzero(optimal[s])))
        else:
            a = int(rng.choice(np.flatnonzero(~optimal[s])))
        s_next = env.step(s, a, rng)
        traj.append((s, a, s_next))
        s = s_next
    return traj
