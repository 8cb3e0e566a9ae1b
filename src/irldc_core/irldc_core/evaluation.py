"""The "expected value" score (ALGORITHM.md §8).

``score(θ̂) = Σ_s μ0(s) V^{greedy(θ̂)}_{R*}(s)``: the greedy policy of hard
planning under ``R_θ̂``, evaluated exactly (a linear solve) under the true
reward ``R* = θ* · φ``. The teacher's optimal policy and a uniform-random
policy give the upper and lower baselines; the normalised score is
``(score − random) / (teacher − random)``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .mdp import TabularMDP
from .planning import hard_q, policy_evaluation


class Baselines(NamedTuple):
    teacher: float
    random: float


def greedy_policy(mdp: TabularMDP, theta):
    """``(n,)`` greedy actions of hard planning under ``R_θ`` (lowest index on ties)."""
    return hard_q(mdp, mdp.reward(theta))[1]


def policy_score(mdp: TabularMDP, policy, theta_true):
    """``Σ μ0 V^π_{R*}`` for a policy ``(n,)`` of actions or ``(n, k)`` of probabilities."""
    return float(mdp.start @ policy_evaluation(mdp, mdp.reward(theta_true), policy))


def expected_value_score(mdp: TabularMDP, theta_learned, theta_true):
    """The raw §8 score of ``θ̂`` under the true ``θ*``."""
    return policy_score(mdp, greedy_policy(mdp, theta_learned), theta_true)


def baselines(mdp: TabularMDP, theta_true) -> Baselines:
    """The teacher's (optimal) and the uniform-random policy's scores."""
    uniform = np.full((mdp.n_states, mdp.n_actions), 1.0 / mdp.n_actions)
    return Baselines(expected_value_score(mdp, theta_true, theta_true), policy_score(mdp, uniform, theta_true))


def normalised_score(score, base: Baselines):
    return (score - base.random) / (base.teacher - base.random)


class Scorer:
    """Scores many θ̂ against one true θ*, computing the baselines once."""

    def __init__(self, mdp: TabularMDP, theta_true):
        self.mdp = mdp
        self.theta_true = np.asarray(theta_true, dtype=float)
        self.baselines = baselines(mdp, self.theta_true)

    def raw(self, theta):
        return expected_value_score(self.mdp, theta, self.theta_true)

    def normalised(self, theta):
        return normalised_score(self.raw(theta), self.baselines)

    def normalised_policy(self, policy):
        return normalised_score(policy_score(self.mdp, policy, self.theta_true), self.baselines)
