"""The highway body (``domain_mode: highway``): the learner drives the road of paper §5.2.

Like :class:`~irldc_ros.bodies.GridBody` it steps its domain itself —
:meth:`irldc_core.domains.highway.HighwayWorld.step` samples the next traffic
snapshot from the exact model — so the whole teaching loop (learner,
estimator, a teacher at ``teleop_key`` or the simulated teacher) runs over the
ROS graph without a simulator process. The road is a continuing task: no state
is terminal, the learner's ``episode_length`` cuts episodes, and a new episode
starts from a random collision-free snapshot (the domain's start distribution).

State and action numbering are the domain's (ARCHITECTURE.md, highway.py):
``state = ((lane·2 + speed)·4 + gap_left)·16 + gap_middle·4 + gap_right`` on the
shipped road; actions ``0 left, 1 right, 2 speed_up, 3 slow_down, 4 no_op``.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from irldc_core.domains.highway import HighwayWorld


class HighwayBody:
    """A simulated car on the highway: each decision samples ``T[s, a, ·]`` (the body interface of bodies.py)."""

    def __init__(self, world: HighwayWorld, rng=None):
        if not isinstance(world, HighwayWorld):
            raise TypeError(f"HighwayBody drives a HighwayWorld, got {type(world).__name__}")
        self.world = world
        self.n_states, self.n_actions = world.n_states, world.n_actions
        self.rng = np.random.default_rng(rng)
        self._state = None
        self._next = None

    def reset(self) -> int:
        self._state = self.world.sample_start(self.rng)
        self._next = None
        return self._state

    def state(self) -> Optional[int]:
        return self._state

    def execute(self, action):
        if self._state is None:
            raise RuntimeError("HighwayBody.execute before reset")
        if not 0 <= int(action) < self.n_actions:
            raise ValueError(f"action {action} is outside 0..{self.n_actions - 1}")
        self._next = self.world.step(self._state, int(action), self.rng)

    def poll(self) -> Optional[int]:
        if self._next is None:
            return None
        self._state, self._next = self._next, None
        return self._state

    def stop(self):
        pass            # one decision is one instantaneous model step: nothing is left moving

    def is_terminal(self, state) -> bool:
        return self.world.is_terminal(state)

    def describe(self, state, action=None) -> str:
        return self.world.describe(state, action)
