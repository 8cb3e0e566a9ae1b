"""What every tabular domain offers the teaching loop (ALGORITHM.md §6).

A domain has ``.mdp`` (a :class:`~irldc_core.mdp.TabularMDP`) and ``.is_goal``
(``(n,)`` bool, the states that end an episode); sampling follows ``T`` and ``μ0``.
"""

from __future__ import annotations


class SampledDomain:
    """``step``, ``is_terminal`` and ``sample_start`` from ``self.mdp`` and ``self.is_goal``."""

    def step(self, state, action, rng):
        """Sample the next state from ``T[state, action, :]``."""
        P = self.mdp.P
        row = int(state) * self.n_actions + int(action)
        lo, hi = P.indptr[row], P.indptr[row + 1]
        return int(rng.choice(P.indices[lo:hi], p=P.data[lo:hi]))

    def is_terminal(self, state):
        return bool(self.is_goal[state])

    def sample_start(self, rng):
        return int(rng.choice(self.n_states, p=self.mdp.start))
