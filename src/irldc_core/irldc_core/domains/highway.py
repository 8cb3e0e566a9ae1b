"""The highway driving domain (paper §5.2; ALGORITHM.md §12).

Three lanes (``0 left, 1 middle, 2 right``), five actions ``0 left, 1 right,
2 speed_up, 3 slow_down, 4 no_op``. The learner is faster than every other car
even at its lowest speed: per decision it gains ``v`` cells on the traffic
(``v = 1`` at low speed, ``2`` at high). It sees, for each lane, the distance
``gap ∈ {0, …, W−1}`` to the nearest car ahead within a window of ``W`` cells
(``gap = W``: none seen; ``gap = 0``: alongside). The state is

    state = ((lane · n_speeds + speed) · D + gap_left) · D² + gap_middle · D + gap_right,   D = W + 1

One decision (exact model, computed, sparse):

1. the action moves the learner one lane (clipped at the edges) or changes its
   speed one level (clipped), then the learner gains ``v`` (its new speed);
2. a car is hit when, in the learner's new lane, it was ``1 ≤ gap ≤ v`` ahead
   (the learner runs into it) or alongside (``gap = 0``) when the learner moved
   into that lane; a hit car is left alongside (``gap = 0``), and the
   ``collision`` feature is on in that state; any other car moves to
   ``gap − v`` and leaves the window below 0 (a car already hit passes behind);
3. every lane left empty gets a new car at the far cell ``W − 1`` with
   probability ``arrival``, independently, except that the three lanes are never
   all filled at once (the outcomes are renormalised): there is always a way
   through.

Features (state-only, binary): ``collision``, one per lane, one per speed —
enough to express both of the paper's styles (``styles`` in the domain file).
The road is a continuing task: no state is terminal; episodes are cut by length.
"""

from __future__ import annotations

import math
from itertools import product
from typing import NamedTuple, Tuple

import numpy as np
import scipy.sparse as sp

from ..limits import MAX_WEIGHT, shown
from ..mdp import TabularMDP
from .base import SampledDomain
from .spec import DomainError, DomainSpec, FileFormat, _check_size, _weight, world_spec

ACTIONS = ("left", "right", "speed_up", "slow_down", "no_op")
ACTION_WORDS = ("move left", "move right", "speed up", "slow down", "keep going")
LEFT, RIGHT, SPEED_UP, SLOW_DOWN, NO_OP = range(5)
N_LANES = 3
# a highway file: the road is generated from its own keys (parse_highway, its row's check), not drawn
FORMAT = FileFormat("highway", keys=("lanes", "speeds", "window", "arrival", "styles", "style"), cells=False)


class HighwayState(NamedTuple):
    lane: int                   # 0 left, 1 middle, 2 right
    speed: int                  # index into the speed levels, 0 the lowest
    gaps: Tuple[int, int, int]  # per lane: cells to the nearest car ahead; window = none


class HighwaySpec(NamedTuple):
    lanes: Tuple[str, ...]
    speed_names: Tuple[str, ...]
    speed_cells: Tuple[int, ...]
    window: int
    arrival: float
    styles: dict                # style name -> θ in feature order


def parse_highway(spec: DomainSpec) -> HighwaySpec:
    """Validate the highway keys of a domain file (raises :class:`DomainError` naming the field)."""
    src, data = spec.source, spec.raw
    lanes = data.get("lanes", ["left", "middle", "right"])
    if not isinstance(lanes, list) or len(lanes) != N_LANES or not all(isinstance(x, str) for x in lanes):
        raise DomainError(src, "lanes", f"expected a list of {N_LANES} lane names")
    speeds = data.get("speeds", {"low": 1, "high": 2})
    if not isinstance(speeds, dict) or not speeds:
        raise DomainError(src, "speeds", "expected a mapping speed name -> cells gained per decision")
    if not all(isinstance(x, str) for x in speeds):
        raise DomainError(src, "speeds", "every speed needs a name")
    cells = list(speeds.values())
    if not all(isinstance(c, int) and not isinstance(c, bool) and c >= 1 for c in cells):
        raise DomainError(src, "speeds", "every speed must gain a whole number ≥ 1 of cells on the traffic "
                                         "(the learner is faster than every other car)")
    if cells != sorted(set(cells)):
        raise DomainError(src, "speeds", "speeds must be listed from the lowest to the highest, all different")
    window = data.get("window", 3)
    if not isinstance(window, int) or isinstance(window, bool) or window < 2:
        raise DomainError(src, "window", f"expected an integer ≥ 2, got {shown(window)}")
    if max(cells) >= window:
        raise DomainError(src, "window", f"must exceed the highest speed ({max(cells)} cells) so a car is seen "
                                         "before it is hit")
    _check_size(src, "window", N_LANES * len(cells) * (window + 1) ** N_LANES, len(ACTIONS))
    arrival = data.get("arrival", 0.35)
    if isinstance(arrival, bool) or not isinstance(arrival, (int, float)) or not 0.0 <= arrival < 1.0:
        # (at 1 the road with three empty lanes has no next state: they are never all filled at once)
        raise DomainError(src, "arrival", f"expected a probability below 1, got {shown(arrival)}")
    want = ["collision"] + [f"lane_{x}" for x in lanes] + [f"speed_{x}" for x in speeds]
    if list(spec.features) != want:
        raise DomainError(src, "features", f"a highway's features are {want}")
    if spec.actions and tuple(spec.actions) != ACTIONS:
        raise DomainError(src, "actions", f"a highway uses {list(ACTIONS)} (the numbering contract)")
    styles = data.get("styles", {})
    if not isinstance(styles, dict):
        raise DomainError(src, "styles", "expected a mapping style name -> {feature: weight}")
    parsed = {}
    for name, weights in styles.items():
        if not isinstance(name, str):
            raise DomainError(src, "styles", f"style name {shown(name)} is not a string")
        if not isinstance(weights, dict):
            raise DomainError(src, f"styles.{name}", "expected a mapping feature -> weight")
        for key, val in weights.items():
            if key not in want:
                raise DomainError(src, f"styles.{name}", f"{key!r} is not a feature")
            if not _weight(val):
                raise DomainError(src, f"styles.{name}", f"weight of {key!r} must be a finite number "
                                                         f"of at most {MAX_WEIGHT:g} in size")
        parsed[str(name)] = np.array([float(weights.get(f, 0.0)) for f in want])
    default = data.get("style")
    if default is not None and (not isinstance(default, str) or default not in parsed):
        raise DomainError(src, "style", f"{shown(default)} is not one of the styles {sorted(parsed)}")
    return HighwaySpec(tuple(lanes), tuple(speeds), tuple(cells), window, float(arrival), parsed)


class HighwayWorld(SampledDomain):
    """The highway domain: ``.mdp``, ``.feature_names``, ``.true_theta``, numbering helpers.

    ``HighwayWorld()`` is the shipped domain with its default style;
    ``HighwayWorld(style="style2")`` picks another style as ``true_theta``;
    ``HighwayWorld("path.yaml")`` or ``HighwayWorld(spec)`` any other file.
    """

    def __init__(self, domain="highway", *, style=None, arrival=None, gamma=None):
        spec = world_spec(domain, FORMAT, "HighwayWorld")
        hw = parse_highway(spec)
        self.spec, self.highway = spec, hw
        self.name = spec.name
        self.lanes, self.speed_names, self.speed_cells = hw.lanes, hw.speed_names, hw.speed_cells
        self.window = hw.window
        self.arrival = hw.arrival if arrival is None else float(arrival)
        if not 0.0 <= self.arrival < 1.0:
            raise ValueError(f"arrival: must be a probability below 1, got {self.arrival}")
        self.gamma = spec.gamma if gamma is None else float(gamma)
        self.feature_names = spec.features
        self.action_names = ACTIONS
        self.styles = dict(hw.styles)
        self.n_speeds = len(self.speed_cells)
        self.n_gaps = self.window + 1
        self.n_states = N_LANES * self.n_speeds * self.n_gaps ** N_LANES
        self.n_actions = len(ACTIONS)
        self._decoded = [self.decode(s) for s in range(self.n_states)]
        self.is_collision = np.array([st.gaps[st.lane] == 0 for st in self._decoded])
        style = style if style is not None else spec.raw.get("style")
        if style is not None and style not in self.styles:
            raise ValueError(f"style: expected one of {sorted(self.styles)}, got {style!r}")
        self.style = style
        self.true_theta = None if style is None else self.styles[style].copy()
        self.mdp = TabularMDP(self._transitions(), self._features(), self.gamma, self._start())

    # ---- numbering
    def encode(self, lane, speed, gaps):
        """The state index of ``(lane, speed, (gap_left, gap_middle, gap_right))``."""
        D = self.n_gaps
        if not (0 <= lane < N_LANES and 0 <= speed < self.n_speeds and len(gaps) == N_LANES
                and all(0 <= g <= self.window for g in gaps)):
            raise ValueError(f"no highway state has lane {lane}, speed {speed}, gaps {tuple(gaps)}")
        s = lane * self.n_speeds + speed
        for g in gaps:
            s = s * D + int(g)
        return s

    def decode(self, state) -> HighwayState:
        state = int(state)
        if not 0 <= state < self.n_states:
            raise ValueError(f"state {state} is outside 0..{self.n_states - 1}")
        D = self.n_gaps
        gaps = []
        for _ in range(N_LANES):
            state, g = divmod(state, D)
            gaps.append(g)
        lane, speed = divmod(state, self.n_speeds)
        return HighwayState(lane, speed, tuple(reversed(gaps)))

    def theta(self, style):
        """θ of a named style, in ``feature_names`` order."""
        if style not in self.styles:
            raise ValueError(f"style: expected one of {sorted(self.styles)}, got {style!r}")
        return self.styles[style].copy()

    def describe(self, state, action=None):
        """Words for a person: ``"middle lane, high speed; cars ahead: left 2, right alongside: speed up"``."""
        st = self._decoded[int(state)]
        cars = []
        for lane, g in enumerate(st.gaps):
            if g < self.window:
                cars.append(f"{self.lanes[lane]} {'alongside' if g == 0 else g}")
        text = (f"{self.lanes[st.lane]} lane, {self.speed_names[st.speed]} speed; "
                f"cars ahead: {', '.join(cars) if cars else 'none'}")
        if self.is_collision[int(state)]:
            text += " (collision)"
        return text if action is None else f"{text}: {ACTION_WORDS[int(action)]}"

    def view(self, state):
        """Where the car is, for a page to draw: lane, speed, the gaps ahead, a collision."""
        st = self.state_of(state)
        return {"lane": st.lane, "speed": st.speed, "gaps": list(st.gaps),
                "collision": bool(self.is_collision[int(state)])}

    # ---- dynamics
    def outcomes(self, state, action):
        """``[(probability, next_state)]`` of one decision, as in the module docstring."""
        st = self._decoded[int(state)]
        W = self.window
        lane, speed = st.lane, st.speed
        if action == LEFT:
            lane = max(lane - 1, 0)
        elif action == RIGHT:
            lane = min(lane + 1, N_LANES - 1)
        elif action == SPEED_UP:
            speed = min(speed + 1, self.n_speeds - 1)
        elif action == SLOW_DOWN:
            speed = max(speed - 1, 0)
        v = self.speed_cells[speed]
        gaps = []
        for l, g in enumerate(st.gaps):
            if g == W:
                gaps.append(W)
            elif l == lane and (1 <= g <= v or (g == 0 and lane != st.lane)):
                gaps.append(0)                  # hit: the car is alongside
            else:
                gaps.append(g - v if g - v >= 0 else W)
        empty = [l for l in range(N_LANES) if gaps[l] == W]
        result = []
        p = self.arrival
        for arrive in product((False, True), repeat=len(empty)):
            if len(empty) == N_LANES and all(arrive):
                continue                        # never block all three lanes at once
            prob = math.prod(p if a else 1.0 - p for a in arrive)
            if prob == 0.0:
                continue
            new = list(gaps)
            for l, a in zip(empty, arrive):
                if a:
                    new[l] = W - 1
            result.append((prob, self.encode(lane, speed, new)))
        total = sum(q for q, _ in result)
        return [(q / total, s) for q, s in result]

    def _transitions(self):
        n, k = self.n_states, self.n_actions
        rows, cols, vals = [], [], []
        for s in range(n):
            for a in range(k):
                for q, s2 in self.outcomes(s, a):
                    rows.append(s * k + a)
                    cols.append(s2)
                    vals.append(q)
        P = sp.csr_matrix((vals, (rows, cols)), shape=(n * k, n))
        P.sum_duplicates()
        return P

    def _features(self):
        phi = np.zeros((self.n_states, 1 + N_LANES + self.n_speeds))
        for s, st in enumerate(self._decoded):
            phi[s, 0] = float(self.is_collision[s])
            phi[s, 1 + st.lane] = 1.0
            phi[s, 1 + N_LANES + st.speed] = 1.0
        return phi

    def _start(self):
        # A random snapshot of traffic the learner is not colliding in.
        mu = (~self.is_collision).astype(float)
        return mu / mu.sum()

    def is_terminal(self, state):
        return False            # the road never ends: episodes stop at their length

    def state_of(self, state) -> HighwayState:
        return self._decoded[int(state)]


def perceive(pairs, error, n_actions, rng):
    """Demonstrations as the learner perceives them (paper §5.2): each action is replaced,
    with probability ``error``, by one of the other ``k − 1`` actions chosen uniformly.

    ``pairs (N, 2)`` of (state, action); returns a new array.
    """
    if not 0.0 <= error <= 1.0:
        raise ValueError(f"error: must be a probability, got {error}")
    pairs = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    wrong = rng.random(len(pairs)) < error
    shift = rng.integers(1, n_actions, size=len(pairs))
    pairs[wrong, 1] = (pairs[wrong, 1] + shift[wrong]) % n_actions
    return pairs
