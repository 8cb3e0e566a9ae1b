"""The simulated-navigation grid world (paper §5.1; ALGORITHM.md §11).

One binary feature per cell (ground, puddle, grass, obstacle, goal by default),
five actions ``0 up, 1 down, 2 left, 3 right, 4 stay`` and
``state = row * cols + col`` (ARCHITECTURE.md; :func:`encode_state`,
:func:`decode_state`). Every action fails with probability ``failure`` into a
random one-step move (up, down, left or right, uniformly); moves off the map
stay put. Goal cells are absorbing: an episode ends there, and for planning the
goal keeps paying its reward.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..mdp import TabularMDP
from .base import SampledDomain
from .spec import FileFormat, parse_domain, world_spec

MOVES = {0: (1, 0), 1: (-1, 0), 2: (0, -1), 3: (0, 1), 4: (0, 0)}   # action -> (d_row, d_col)
ACTION_WORDS = ("up", "down", "left", "right", "stay")
# a grid file: a drawn map, one state per cell, the five moves, 10 % of actions failing unless it says
FORMAT = FileFormat("grid", actions=ACTION_WORDS, failure=0.1)


def encode_state(row, col, cols):
    """The state of cell ``(row, col)`` in a grid ``cols`` cells wide (ints or integer arrays)."""
    return row * cols + col


def decode_state(state, cols):
    """``(row, col)`` of ``state`` in a grid ``cols`` cells wide: the inverse of :func:`encode_state`."""
    return divmod(state if isinstance(state, np.ndarray) else int(state), cols)


class GridWorld(SampledDomain):
    """A grid domain: ``.mdp``, ``.true_theta``, ``.feature_names``, numbering helpers.

    ``GridWorld()`` is the shipped 10×10 domain; ``GridWorld("path.yaml")`` or
    ``GridWorld(spec)`` any other; ``GridWorld.random(rows, cols, seed)`` a random
    layout of the same features (for benchmarks and property tests).
    """

    def __init__(self, domain="grid_10x10", *, failure=None, gamma=None):
        spec = world_spec(domain, FORMAT, "GridWorld")
        self.spec = spec
        self.name = spec.name
        self.rows, self.cols = spec.rows, spec.cols
        self.feature_names = spec.features
        self.action_names = spec.actions
        self.failure = spec.failure if failure is None else float(failure)
        self.gamma = spec.gamma if gamma is None else float(gamma)
        n = FORMAT.states(self.rows, self.cols)
        self.n_states, self.n_actions = n, len(MOVES)
        index = {f: i for i, f in enumerate(self.feature_names)}
        self.cell_feature = np.array([index[spec.cell(*decode_state(s, self.cols))] for s in range(n)])
        goal_idx = [index[g] for g in spec.goal]
        self.is_goal = np.isin(self.cell_feature, goal_idx)
        self.goal_states = np.flatnonzero(self.is_goal)
        self.true_theta = None if spec.true_theta is None else np.array(spec.true_theta)
        self.next_cell = self._move_table()
        self.mdp = TabularMDP(self._transitions(), np.eye(len(self.feature_names))[self.cell_feature],
                              self.gamma, self._start())

    @classmethod
    def random(cls, rows, cols, seed=0, *, probabilities=(0.45, 0.15, 0.25, 0.15)):
        """A random layout with the default features; the goal in the top-right corner."""
        base = world_spec("grid_10x10", FORMAT, "GridWorld.random")
        rng = np.random.default_rng(seed)
        symbols = np.array([".", "p", "g", "x"])
        lines = ["".join(rng.choice(symbols, size=cols, p=probabilities)) for _ in range(rows)]
        lines[0] = lines[0][:-1] + "*"
        raw = dict(base.raw, name=f"grid_{rows}x{cols}_seed{seed}", rows=rows, cols=cols, cells=lines)
        return cls(parse_domain(raw, {FORMAT.kind: FORMAT}, source=f"<random {rows}x{cols} seed {seed}>"))

    # ---- numbering (ARCHITECTURE.md)
    def state(self, row, col):
        return encode_state(row, col, self.cols)

    def row_col(self, state):
        return decode_state(state, self.cols)

    def describe(self, state, action=None):
        """Words for a person: ``"cell (2, 3) on grass: up"``."""
        r, c = self.row_col(state)
        text = f"cell ({r}, {c}) on {self.feature_names[self.cell_feature[state]]}"
        return text if action is None else f"{text}: {ACTION_WORDS[int(action)]}"

    def view(self, state):
        """Where the robot is, for a page to draw: its cell."""
        r, c = self.row_col(state)
        return {"row": int(r), "col": int(c)}

    def greedy_moves(self, policy):
        """``(rows, cols)``: the cell each cell's greedy action ``policy (n,)`` leads to when it does not fail."""
        return self.next_cell[np.arange(self.n_states), np.asarray(policy)].reshape(self.rows, self.cols)

    # ---- dynamics
    def _move_table(self):
        rows, cols = self.rows, self.cols
        r, c = decode_state(np.arange(self.n_states), cols)
        table = np.empty((self.n_states, len(MOVES)), dtype=np.int64)
        for a, (dr, dc) in MOVES.items():
            nr, nc = r + dr, c + dc
            inside = (0 <= nr) & (nr < rows) & (0 <= nc) & (nc < cols)
            table[:, a] = np.where(inside, encode_state(nr, nc, cols), encode_state(r, c, cols))
        return table

    def _transitions(self):
        n, k = self.n_states, self.n_actions
        f = self.failure
        rows, cols, vals = [], [], []
        for a in range(k):
            rows.append(np.arange(n) * k + a)
            cols.append(self.next_cell[:, a])
            vals.append(np.full(n, 1.0 - f))
            for d in range(4):          # failure: a random one-step move
                rows.append(np.arange(n) * k + a)
                cols.append(self.next_cell[:, d])
                vals.append(np.full(n, f / 4))
        P = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(n * k, n)).tolil()
        for g in self.goal_states:
            for a in range(k):
                P.rows[g * k + a], P.data[g * k + a] = [g], [1.0]
        P = P.tocsr()
        P.sum_duplicates()
        return P

    def _start(self):
        n = self.n_states
        mu = np.zeros(n)
        if self.spec.start == "uniform":
            mu[~self.is_goal] = 1.0
        else:
            for entry in self.spec.start:
                mu[self.state(entry[0], entry[1])] += 1.0
        return mu / mu.sum()

