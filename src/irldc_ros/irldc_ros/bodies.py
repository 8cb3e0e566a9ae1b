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
robot (it and :class:`HighwayBody` are :mod:`irldc_core.teaching.bodies`'s: ``irldc-teach``
and ``irldc-highway`` drive them in one process). ``domain_mode: epuck`` drives the e-puck (simulated or real) in an arena
domain through :class:`irldc_ros.epuck.arena_body.ArenaBody` (closed-loop primitives
on ``epuck/pose``, stopped while localisation is lost).

:class:`HighwayBody` (``domain_mode: highway``) steps the road of paper §5.2 the
same way. Loading a domain file as a world is :mod:`irldc_ros.worlds`.
"""

from __future__ import annotations

# the simulated bodies need no ROS: they are the core's (the one-process programs use them too); re-exported
from irldc_core.domains import registry
from irldc_core.teaching.bodies import GridBody, HighwayBody  # noqa: F401

from .worlds import DomainNotSupported

# domain_mode -> its body: the simulated ones in this process; "epuck", the robot's body on the graph (below)
SIMULATED = {"grid": GridBody, "highway": HighwayBody}
DOMAIN_MODES = tuple(row.domain_mode for row in registry.KINDS.values())     # the registry says which kind each drives


def make_body(domain_mode, world, node=None, rng=None, **options):
    """The body for ``domain_mode``; ``DomainNotSupported`` if it does not fit the domain's kind (its row of
    :data:`irldc_core.domains.registry.KINDS` names the domain_mode that drives it).

    ``options`` go to the arena body (``respawn_service``, ``lost_timeout``, ...).
    """
    drives = {row.domain_mode: row.name for row in registry.KINDS.values()}
    if domain_mode not in drives:
        raise DomainNotSupported(f"domain_mode {domain_mode!r}: expected one of {', '.join(DOMAIN_MODES)}")
    fits = registry.kind(world.spec).domain_mode
    if fits != domain_mode:
        raise DomainNotSupported(f"{world.spec.source}: domain_mode {domain_mode} drives {drives[domain_mode]} "
                                 f"domains, this one is a {world.spec.kind} domain (use domain_mode {fits})")
    if domain_mode in SIMULATED:
        return SIMULATED[domain_mode](world, rng)
    if node is None:
        raise ValueError("domain_mode epuck: the arena body needs the node (epuck/pose in, cmd_vel out)")
    from .epuck.arena_body import ArenaBody         # here: rclpy messages only a robot needs
    return ArenaBody(node, world, rng, **options)
