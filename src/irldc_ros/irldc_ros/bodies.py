"""The learner's body: what executes an action and reports the state it ends in.

The learner node never moves anything itself; it talks to a *body* through
this small interface, so that a new robot is a new body, not a new node.

    class Body:
        n_states: int
        n_actions: int
        def reset(self) -> int              # start an episode, return the start state
        def state(self) -> Optional[int]    # current discrete state; None while unknown
                                            # (e.g. localisation lost): the learner waits
        def execute(self, action) -> None   # start executing an action
        def poll(self) -> Optional[int]     # the next state once the action has finished,
                                            # None while it is still running
        def stop(self) -> None              # halt at once (pause, satisfied, shutdown)
        def is_terminal(self, state) -> bool
        def describe(self, state, action=None) -> str   # words for a person

The learner calls ``execute`` then ``poll`` on every tick of its timer until
``poll`` returns a state, so an action may take as long as it needs (the
e-puck's closed-loop primitives) without blocking the executor. A body that
needs ROS I/O (``epuck/pose`` in, ``cmd_vel`` out) receives the node in its
constructor and creates its own subscriptions and publishers with
:mod:`irldc_ros.topics`; an arena body should return ``None`` from
``state()``/``poll()`` and stop the robot when the pose stops arriving.

:class:`GridBody` (``domain_mode: grid``) steps the grid world itself with
:meth:`irldc_core.GridWorld.step`, so the whole teaching loop runs without a
robot. The e-puck arena body comes with the simulator (``domain_mode: epuck``).
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from irldc_core import GridWorld, load_domain

DOMAIN_MODES = ("grid", "epuck")


class DomainNotSupported(ValueError):
    pass


def load_world(domain_file) -> GridWorld:
    """The tabular domain of a domain file (grid kind); clear errors otherwise."""
    spec = load_domain(domain_file)
    if spec.kind != "grid":
        raise DomainNotSupported(f"{spec.source}: kind {spec.kind!r} is not supported by these nodes yet "
                                 "(grid domains only; arenas come with the e-puck simulator)")
    return GridWorld(spec)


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

    def state(self) -> Optional[int]:
        return self._state

    def execute(self, action):
        if self._state is None:
            raise RuntimeError("GridBody.execute before reset")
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


def make_body(domain_mode, world, node=None, rng=None):
    if domain_mode == "grid":
        return GridBody(world, rng)
    raise DomainNotSupported(f"domain_mode {domain_mode!r}: the e-puck body comes with the simulator "
                             "(use domain_mode: grid)")
