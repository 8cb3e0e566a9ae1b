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
:mod:`irldc_ros_base.topics`; an arena body should return ``None`` from
``state()``/``poll()`` and stop the robot when the pose stops arriving.

:class:`GridBody` (``domain_mode: grid``) steps the grid world itself with
:meth:`irldc_core.GridWorld.step`, so the whole teaching loop runs without a
robot. ``domain_mode: epuck`` drives the e-puck (simulated or real) in an arena
domain through :class:`epuck_sim.arena_body.ArenaBody` (closed-loop primitives
on ``epuck/pose``, stopped while localisation is lost).

:func:`planning_mdp` is the MDP the estimator and the simulated teacher plan
on: the domain's nominal model, or the model estimated from logged triplets
(ALGORITHM.md §7) that ``collect_transitions`` saved.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from irldc_core import GridWorld, TabularMDP, load_domain
from irldc_core.domains.arena import ArenaWorld, load_transition_model
from irldc_core.failures import ConfigError

DOMAIN_MODES = ("grid", "epuck", "highway")
BODY_KIND = {"grid": "grid", "epuck": "arena", "highway": "highway"}   # domain_mode -> the domain kind it drives


class DomainNotSupported(ConfigError):
    pass


class ModelFileError(ConfigError):
    """A transition-model file that cannot be used (names the file and the problem)."""


def load_world(domain_file):
    """The tabular domain of a domain file: a :class:`GridWorld`, :class:`ArenaWorld` or ``HighwayWorld``."""
    spec = load_domain(domain_file)
    if spec.kind == "grid":
        return GridWorld(spec)
    if spec.kind == "arena":
        return ArenaWorld(spec)
    if spec.kind == "highway":
        from irldc_core.domains.highway import HighwayWorld
        return HighwayWorld(spec)
    raise DomainNotSupported(f"{spec.source}: kind {spec.kind!r} is not supported by these nodes")


def file_sha256(path):
    """The SHA-256 (hex) of a file's bytes."""
    import hashlib
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def planning_mdp(world, transition_model="") -> TabularMDP:
    """``world.mdp``, or the same MDP with the §7 transition model saved at ``transition_model``."""
    if not transition_model:
        return world.mdp
    if not isinstance(world, ArenaWorld):
        raise ModelFileError(f"{transition_model}: an estimated transition model needs an arena domain, "
                             f"{world.spec.source} is a {world.spec.kind}")
    try:
        T = load_transition_model(transition_model, world)
    except (ValueError, KeyError) as exc:
        raise ModelFileError(str(exc) if str(transition_model) in str(exc)
                             else f"{transition_model}: {exc}") from None
    mdp = world.mdp
    return TabularMDP(T, mdp.features, mdp.gamma, mdp.start)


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


def make_body(domain_mode, world, node=None, rng=None, **options):
    """The body for ``domain_mode``; ``DomainNotSupported`` if it does not fit the domain's kind.

    ``options`` go to the arena body (``respawn_service``, ``lost_timeout``, ...).
    """
    want = BODY_KIND.get(domain_mode)
    if want is None:
        raise DomainNotSupported(f"domain_mode {domain_mode!r}: expected one of {', '.join(DOMAIN_MODES)}")
    if world.spec.kind != want:
        fits = [m for m, k in BODY_KIND.items() if k == world.spec.kind]
        raise DomainNotSupported(f"{world.spec.source}: domain_mode {domain_mode} drives {want} domains, "
                                 f"this one is a {world.spec.kind} domain"
                                 + (f" (use domain_mode {fits[0]})" if fits else ""))
    if domain_mode == "grid":
        return GridBody(world, rng)
    if domain_mode == "highway":
        from .highway_body import HighwayBody
        return HighwayBody(world, rng)
    if node is None:
        raise ValueError("domain_mode epuck: the arena body needs the node (epuck/pose in, cmd_vel out)")
    # Imported here: epuck_sim is only needed on a robot, and it must never import irldc_ros.
    from epuck_sim.arena_body import ArenaBody
    return ArenaBody(node, world, rng, **options)
