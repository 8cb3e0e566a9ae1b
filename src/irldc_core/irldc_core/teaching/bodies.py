"""The simulated bodies: a domain stepped in-process, for the acting loop (:mod:`.acting`).

The body interface (``reset``, ``state``, ``execute``, ``poll``, ``stop``, ``is_terminal``, ``describe``) is
said in :mod:`irldc_ros.bodies`, which adds the e-puck's body on the graph. These two need no ROS: the
learner node (``domain_mode: grid`` / ``highway``) and the one-process programs (``irldc-teach``,
``irldc-highway``; :mod:`.local`) use them alike.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from ..domains.gridworld import GridWorld
from ..domains.highway import HighwayWorld


class GridBody:
    """A simulated grid-world body: actions sampled from ``T[s, a, ·]`` (ALGORITHM.md §11)."""

    def __init__(self, world: GridWorld, rng=None):
        self.world = world
        self.n_states, self.n_actions = world.n_states, world.n_actions
        self.rng = np.random.default_rng(rng)
        self._state = None
        self._next = None

    def reset(self):
        self._state = self.world.sample_start(self.rng)
        self._next = None
        return self._state

    def place(self, state):
        """Put the body at ``state`` (a simulator's respawn): a demonstration drawn beforehand is taught from
        where its trajectory is (``irldc-teach``)."""
        if not 0 <= int(state) < self.n_states:
            raise ValueError(f"state {state} is outside 0..{self.n_states - 1}")
        self._state, self._next = int(state), None

    def state(self) -> Optional[int]:
        return self._state

    def execute(self, action):
        if self._state is None:
            raise RuntimeError(f"{type(self).__name__}.execute before reset")
        self._next = self.world.step(self._state, int(action), self.rng)

    def poll(self) -> Optional[int]:
        if self._next is None:
            return None
        self._state, self._next = self._next, None
        return self._state

    def stop(self):
        pass            # a grid step is instantaneous: nothing is ever left moving

    def is_terminal(self, state):
        return self.world.is_terminal(state)

    def describe(self, state, action=None):
        return self.world.describe(state, action)


class HighwayBody(GridBody):
    """A simulated car on the highway (``domain_mode: highway``): each decision samples ``T[s, a, ·]``.

    Like :class:`GridBody` it steps its domain itself —
    :meth:`irldc_core.domains.highway.HighwayWorld.step` samples the next traffic
    snapshot from the exact model — so the whole teaching loop (learner, estimator,
    a teacher at ``teleop_key`` or the simulated teacher) runs over the ROS graph
    without a simulator process. The road is a continuing task: no state is
    terminal, the learner's ``episode_length`` cuts episodes, and a new episode
    starts from a random collision-free snapshot (the domain's start distribution).
    State and action numbering are the domain's (ARCHITECTURE.md,
    :meth:`~irldc_core.domains.highway.HighwayWorld.encode`).
    """

    def __init__(self, world: HighwayWorld, rng=None):
        if not isinstance(world, HighwayWorld):
            raise TypeError(f"HighwayBody drives a HighwayWorld, got {type(world).__name__}")
        super().__init__(world, rng)

    def execute(self, action):
        if not 0 <= int(action) < self.n_actions:
            raise ValueError(f"action {action} is outside 0..{self.n_actions - 1}")
        super().execute(action)
