"""The domain kinds, one row each: how a file of the kind is checked, its world, and its keys.

A new domain is one module (its world: a :class:`World`, and its file's :class:`~.spec.FileFormat`) and one
row of :data:`KINDS`. The parser (:mod:`.spec`) reads a file by its row's format, with no branch on a kind;
a row's ``check`` validates what is its own (the highway's generated road); ``world`` builds the tabular
world the learner, the estimator and the teachers use; ``domain_mode`` names the learner's body for it; ``keys`` and ``arrows`` are the one key table of the kind, the keyboard teacher's letters
(``teleop_key``) and the page's arrow keys (``teach_web``), in the action numbering of ARCHITECTURE.md.
Nothing outside this table dispatches on a domain's kind.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping, Optional, Protocol, Union, runtime_checkable

from . import arena, gridworld, highway
from . import spec as _spec
from .spec import DomainError, DomainSpec, FileFormat


@runtime_checkable
class World(Protocol):
    """What every domain's world offers (ALGORITHM.md §6; the MDP of :mod:`irldc_core.mdp`)."""
    spec: DomainSpec
    name: str
    n_states: int
    n_actions: int

    def describe(self, state: int, action: Optional[int] = None) -> str:
        """Words for a person: the state, and the action taken there."""

    def view(self, state: int) -> dict:
        """Where the robot is, for a page to draw (JSON-ready)."""


@dataclass(frozen=True)
class Kind:
    name: str
    format: FileFormat                       # what its file holds (its domain module's FORMAT): the parser's rules
    world: Callable[[DomainSpec], World]
    keys: Mapping[str, int]                  # keyboard letters -> action
    arrows: Mapping[str, int]                # the page's arrow keys (KeyboardEvent.key) -> action
    check: Callable[[DomainSpec], object] = lambda spec: None    # the kind's own keys, after the common ones
    camera: bool = False                     # an overhead camera to show (the e-puck's arena)
    robot: bool = False                      # a robot's body on the graph (sim or real e-puck, tracker, §7 model)
    session: str = "irldc-session"           # the program that runs a teaching session of the kind
    domain_mode: str = "grid"                # the learner's domain_mode (its body, irldc_ros.bodies) for the kind

    @property
    def cells(self) -> bool:
        """A map of cells (rows × cols): the reward map, the page's grid."""
        return self.format.cells


KINDS = {
    "grid": Kind("grid", gridworld.FORMAT, gridworld.GridWorld,
                 keys={"i": 0, ",": 1, "j": 2, "l": 3, "k": 4},              # up, down, left, right, stay
                 arrows={"ArrowUp": 0, "ArrowDown": 1, "ArrowLeft": 2, "ArrowRight": 3}),
    "arena": Kind("arena", arena.FORMAT, arena.ArenaWorld,
                  keys={"i": 0, ",": 1, "l": 2, "j": 3, "k": 4},             # forward, backward, cw, ccw, stay
                  arrows={"ArrowUp": 0, "ArrowDown": 1, "ArrowRight": 2, "ArrowLeft": 3}, camera=True,
                  robot=True, domain_mode="epuck"),
    "highway": Kind("highway", highway.FORMAT, highway.HighwayWorld,
                    keys={"j": 0, "l": 1, "i": 2, ",": 3, "k": 4},           # left, right, faster, slower, no-op
                    arrows={"ArrowLeft": 0, "ArrowRight": 1, "ArrowUp": 2, "ArrowDown": 3},
                    check=highway.parse_highway, session="irldc-highway", domain_mode="highway"),
}
FORMATS = {name: row.format for name, row in KINDS.items()}      # what the parser reads a file of each kind by
assert all(f.kind == name for name, f in FORMATS.items()), "every row's format is of its kind"


def kind(of: Union[str, DomainSpec]) -> Kind:
    """The row of a kind's name or of a domain's spec."""
    name = of.kind if isinstance(of, DomainSpec) else of
    try:
        return KINDS[name]
    except KeyError:
        raise DomainError(getattr(of, "source", "<domain>"), "kind",
                          f"expected one of {', '.join(KINDS)}, got {name!r}") from None


def load_domain(path_or_name) -> DomainSpec:
    """Load and validate a domain file, its kind's own keys too; a bare name refers to a shipped domain."""
    spec = _spec.load_domain(path_or_name, FORMATS)
    kind(spec).check(spec)
    return spec


def parse_domain(data, source="<domain>", sha256="") -> DomainSpec:
    """:func:`load_domain` of data already read."""
    spec = _spec.parse_domain(data, FORMATS, source=source, sha256=sha256)
    kind(spec).check(spec)
    return spec


def load_world(domain: Union[str, DomainSpec]) -> World:
    """The world of a domain file, a shipped domain's name, or a spec."""
    spec = domain if isinstance(domain, DomainSpec) else load_domain(domain)
    return kind(spec).world(spec)
