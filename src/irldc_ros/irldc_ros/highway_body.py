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

from irldc_core.domains.highway import HighwayWorld

from .bodies import GridBody


class HighwayBody(GridBody):
    """A simulated car on the highway: each decision samples ``T[s, a, ·]``, as the grid body does."""

    def __init__(self, world: HighwayWorld, rng=None):
        if not isinstance(world, HighwayWorld):
            raise TypeError(f"HighwayBody drives a HighwayWorld, got {type(world).__name__}")
        super().__init__(world, rng)

    def execute(self, action):
        if not 0 <= int(action) < self.n_actions:
            raise ValueError(f"action {action} is outside 0..{self.n_actions - 1}")
        super().execute(action)
