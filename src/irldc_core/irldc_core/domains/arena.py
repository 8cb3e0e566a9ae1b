"""The e-puck arena (paper §5.3; ALGORITHM.md §12).

A grid of coloured floor cells (white, green, blue, gray, red by default) and a
robot with a heading. Numbering (ARCHITECTURE.md): frame ``arena`` with x to
the right, y up and the origin at the outer corner of cell (row 0, col 0);
``row = ⌊y / cell⌋``, ``col = ⌊x / cell⌋``; heading ``0 +x, 1 +y, 2 −x, 3 −y``
(counter-clockwise); ``state = (row * cols + col) * 4 + heading``
(:func:`encode_state`, :func:`decode_state`); actions ``0 forward, 1 backward,
2 rotate_cw, 3 rotate_ccw, 4 stay``.

Nominal motion: forward/backward move one cell along/against the heading and
are blocked at the walls (the robot stays); the rotations turn by 90°; stay
stays. **(project rule)** with probability ``failure`` a primitive ends in the
nominal outcome of an action drawn uniformly from all five (so the intended
outcome keeps ``1 − failure + failure / 5``), the arena's counterpart of the
grid world's random one-step move. Goal cells are absorbing, as in the grid
world. On the robot the model is replaced by one estimated from logged
triplets (§7); :attr:`ArenaWorld.next_state` is the nominal prior for that, and
:func:`planning_mdp` the MDP planned on with such a model.
"""

from __future__ import annotations

from collections import Counter

import math

import numpy as np
import scipy.sparse as sp

from ..failures import ConfigError
from ..mdp import TabularMDP
from .base import SampledDomain
from .spec import MAP_KEYS, N_HEADINGS, FileFormat, world_spec

HEADING_VECTORS = ((0, 1), (1, 0), (0, -1), (-1, 0))     # heading -> (d_row, d_col)
HEADING_WORDS = ("east", "north", "west", "south")       # +x, +y, −x, −y
HEADINGS = ("east (+x)", "north (+y)", "west (-x)", "south (-y)")   # what a person reads: the word and its axis
ACTION_WORDS = ("forward", "backward", "rotate clockwise", "rotate counter-clockwise", "stay")
FORWARD, BACKWARD, ROTATE_CW, ROTATE_CCW, STAY = range(5)
# an arena file: a drawn map with its cell size in metres, a state per cell and heading, the robot's five actions
FORMAT = FileFormat("arena", keys=MAP_KEYS + ("cell_size",), actions=("forward", "backward", "rotate_cw",
                    "rotate_ccw", "stay"), headings=N_HEADINGS, cell_size=True)


def encode_state(row, col, heading, cols):
    """The state of ``(row, col, heading)`` in an arena ``cols`` cells wide (ints or integer arrays)."""
    return (row * cols + col) * N_HEADINGS + heading


def decode_state(state, cols):
    """``(row, col, heading)`` of ``state`` in an arena ``cols`` cells wide: the inverse of :func:`encode_state`."""
    cell, heading = divmod(state if isinstance(state, np.ndarray) else int(state), N_HEADINGS)
    row, col = divmod(cell, cols)
    return row, col, heading


class ArenaWorld(SampledDomain):
    """An arena domain: ``.mdp``, ``.true_theta``, ``.feature_names``, numbering helpers.

    ``ArenaWorld()`` is the shipped arena A; ``ArenaWorld("arena_b")``,
    ``ArenaWorld("path.yaml")`` or ``ArenaWorld(spec)`` any other. ``failure``
    and ``gamma`` override the file's values.
    """

    def __init__(self, domain="arena_a", *, failure=None, gamma=None):
        spec = world_spec(domain, FORMAT, "ArenaWorld")
        self.spec = spec
        self.name = spec.name
        self.rows, self.cols = spec.rows, spec.cols
        self.cell_size = float(spec.cell_size)
        self.width, self.height = self.cols * self.cell_size, self.rows * self.cell_size
        self.feature_names = spec.features
        self.action_names = spec.actions
        self.failure = spec.failure if failure is None else float(failure)
        if not 0.0 <= self.failure <= 1.0:
            raise ValueError(f"failure: must be a probability, got {self.failure}")
        self.gamma = spec.gamma if gamma is None else float(gamma)
        n_cells = self.rows * self.cols
        self.n_states, self.n_actions = FORMAT.states(self.rows, self.cols), len(ACTION_WORDS)
        index = {f: i for i, f in enumerate(self.feature_names)}
        cell_feature = np.array([index[spec.cell(c // self.cols, c % self.cols)] for c in range(n_cells)])
        self.cell_feature = np.repeat(cell_feature, N_HEADINGS)           # (n,) per state
        self.is_goal = np.isin(self.cell_feature, [index[g] for g in spec.goal])
        self.goal_states = np.flatnonzero(self.is_goal)
        self.true_theta = None if spec.true_theta is None else np.array(spec.true_theta)
        self.next_state = self._nominal_table()                            # (n, k)
        self.mdp = TabularMDP(self._transitions(), np.eye(len(self.feature_names))[self.cell_feature],
                              self.gamma, self._start())

    # ---- numbering (ARCHITECTURE.md)
    def state(self, row, col, heading):
        if not (0 <= row < self.rows and 0 <= col < self.cols and 0 <= heading < N_HEADINGS):
            raise ValueError(f"(row, col, heading) = ({row}, {col}, {heading}) is outside the "
                             f"{self.rows}x{self.cols} arena")
        return encode_state(int(row), int(col), int(heading), self.cols)

    def cell_heading(self, state):
        """``(row, col, heading)`` of ``state``."""
        return decode_state(state, self.cols)

    def cell_centre(self, row, col):
        """``(x, y)`` in metres, frame ``arena``."""
        return ((col + 0.5) * self.cell_size, (row + 0.5) * self.cell_size)

    def state_pose(self, state):
        """The pose ``(x, y, yaw)`` a state stands for: its cell centre and heading."""
        row, col, heading = self.cell_heading(state)
        x, y = self.cell_centre(row, col)
        return x, y, heading_yaw(heading)

    def pose_to_state(self, x, y, yaw):
        """The discrete state of a pose in frame ``arena``; ``ValueError`` off the arena."""
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)):
            raise ValueError(f"pose ({x}, {y}, {yaw}) is not finite")
        if not (0.0 <= x < self.width and 0.0 <= y < self.height):
            raise ValueError(f"pose ({x:.3f}, {y:.3f}) m is off the {self.width:.2f} x {self.height:.2f} m arena")
        row, col = int(y // self.cell_size), int(x // self.cell_size)
        return self.state(row, col, yaw_heading(yaw))

    def describe(self, state, action=None):
        """Words for a person: ``"cell (2, 3) facing north (+y) on green: forward"``."""
        row, col, heading = self.cell_heading(state)
        text = f"cell ({row}, {col}) facing {HEADINGS[heading]} on {self.feature_of(state)}"
        return text if action is None else f"{text}: {ACTION_WORDS[int(action)]}"

    def view(self, state):
        """Where the robot is, for a page to draw: its cell and heading."""
        row, col, heading = self.cell_heading(state)
        return {"row": row, "col": col, "heading": heading, "facing": HEADINGS[heading]}

    def greedy_moves(self, policy):
        """``(rows, cols)`` of the cell index the greedy ``policy (n,)`` leads to from each cell.

        From each of the four headings the policy is followed (rotations turn the robot on the spot) until it
        drives forward or backward into another cell, stays, or turns a full circle; the most common
        destination of the four is the cell's. A cell that leads nowhere maps to itself.
        """
        dest = np.empty((self.rows, self.cols), dtype=np.int64)
        for row in range(self.rows):
            for col in range(self.cols):
                ends = Counter()
                for heading in range(N_HEADINGS):
                    s = encode_state(row, col, heading, self.cols)
                    for _ in range(N_HEADINGS):
                        a = int(policy[s])
                        s = int(self.next_state[s, a])
                        if a in (FORWARD, BACKWARD, STAY):
                            break
                    end_row, end_col, _ = decode_state(s, self.cols)
                    ends[end_row * self.cols + end_col] += 1
                dest[row, col] = ends.most_common(1)[0][0]
        return dest

    def feature_of(self, state):
        return self.feature_names[self.cell_feature[int(state)]]

    # ---- dynamics
    def _nominal_table(self):
        n = self.n_states
        row, col, heading = decode_state(np.arange(n), self.cols)
        d_row = np.array([v[0] for v in HEADING_VECTORS])[heading]
        d_col = np.array([v[1] for v in HEADING_VECTORS])[heading]
        table = np.empty((n, self.n_actions), dtype=np.int64)
        for action, sign in ((FORWARD, 1), (BACKWARD, -1)):
            r, c = row + sign * d_row, col + sign * d_col
            inside = (0 <= r) & (r < self.rows) & (0 <= c) & (c < self.cols)
            table[:, action] = np.where(inside, encode_state(r, c, heading, self.cols), np.arange(n))
        table[:, ROTATE_CW] = encode_state(row, col, (heading - 1) % N_HEADINGS, self.cols)
        table[:, ROTATE_CCW] = encode_state(row, col, (heading + 1) % N_HEADINGS, self.cols)
        table[:, STAY] = np.arange(n)
        return table

    def _transitions(self):
        n, k, f = self.n_states, self.n_actions, self.failure
        rows = np.repeat(np.arange(n * k), 1 + k)
        cols = np.concatenate([self.next_state[:, :, None],
                               np.broadcast_to(self.next_state[:, None, :], (n, k, k))], axis=2).ravel()
        vals = np.tile(np.concatenate([[1.0 - f], np.full(k, f / k)]), n * k)
        P = sp.csr_matrix((vals, (rows, cols)), shape=(n * k, n))
        P.sum_duplicates()
        goal_rows = (self.goal_states[:, None] * k + np.arange(k)).ravel()
        keep = np.ones(n * k, dtype=bool)
        keep[goal_rows] = False
        absorbing = sp.csr_matrix((np.ones(len(goal_rows)), (goal_rows, np.repeat(self.goal_states, k))),
                                  shape=(n * k, n))
        P = sp.diags(keep.astype(float)) @ P + absorbing
        P = sp.csr_matrix(P)
        P.eliminate_zeros()
        return P

    def _start(self):
        mu = np.zeros(self.n_states)
        if self.spec.start == "uniform":
            mu[~self.is_goal] = 1.0
        else:
            for entry in self.spec.start:
                headings = [entry[2]] if len(entry) == 3 else range(N_HEADINGS)
                for h in headings:
                    mu[self.state(entry[0], entry[1], h)] += 1.0 / len(headings)
        return mu / mu.sum()



def heading_yaw(heading):
    """Yaw (rad) of a heading index: ``0 → 0``, ``1 → π/2``, ``2 → π``, ``3 → −π/2``."""
    return math.atan2(math.sin(heading * math.pi / 2), math.cos(heading * math.pi / 2))


def yaw_heading(yaw):
    """The heading index nearest to ``yaw`` (rad)."""
    return int(round(yaw / (math.pi / 2))) % N_HEADINGS


# ---- the arena's transition model from logged triplets (ALGORITHM.md §7)
MODEL_FORMAT = "irldc-arena-transitions-1"


def estimate_arena_transitions(world: ArenaWorld, triplets, *, alpha=0.1):
    """``T̂`` ``(n*k, n)`` from ``(state, action, next_state)`` triplets, the nominal motion as prior.

    §7 with ``prior = world.next_state``; goal rows stay absorbing, as in the nominal model
    (an episode ends there, whatever the robot did next).
    """
    from ..transitions import estimate_transitions
    T = estimate_transitions(triplets, world.n_states, world.n_actions, alpha=alpha,
                             prior=world.next_state).tolil()
    for g in world.goal_states:
        for a in range(world.n_actions):
            T.rows[g * world.n_actions + a], T.data[g * world.n_actions + a] = [int(g)], [1.0]
    return sp.csr_matrix(T)


def save_transition_model(path, world: ArenaWorld, triplets, *, alpha=0.1):
    """Write the triplets and the §7 model they give to ``path`` (``.npz``), tied to the domain file's hash."""
    trip = np.asarray(triplets, dtype=np.int64).reshape(-1, 3)
    T = estimate_arena_transitions(world, trip, alpha=alpha)
    np.savez_compressed(path, format=MODEL_FORMAT, domain=world.name, domain_sha256=world.spec.sha256,
                        triplets=trip, alpha=alpha, data=T.data, indices=T.indices, indptr=T.indptr,
                        shape=np.array(T.shape))
    return T


MAX_MODEL_BYTES = 1 << 30        # a model file's arrays, uncompressed (a §7 model of 200 000 states is ~100 MB)


class ModelFileError(ConfigError):
    """A transition-model file that cannot be used (the message names the file and the problem)."""


def load_transition_model(path, world: ArenaWorld):
    """The ``(n*k, n)`` CSR model saved by :func:`save_transition_model`; :class:`ModelFileError` naming the file.

    Read only from a regular file, only if its arrays total at most :data:`MAX_MODEL_BYTES`
    uncompressed (as the archive declares them, which bounds what is read), and only if it is a
    transition model: every row a probability distribution over the domain's states.
    """
    import os
    import zipfile
    from ..limits import open_regular
    try:
        fd, _ = open_regular(path)
        with os.fdopen(fd, "rb") as raw, np.load(raw, allow_pickle=False) as f:
            declared = sum(info.file_size for info in f.zip.infolist()) if hasattr(f, "zip") else 0
            if declared > MAX_MODEL_BYTES:
                raise ValueError(f"its arrays are {declared} bytes, more than the {MAX_MODEL_BYTES} accepted")
            fields = {k: f[k] for k in f.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ModelFileError(f"{path}: not a transition model file ({exc})") from None
    missing = {"format", "domain", "domain_sha256", "data", "indices", "indptr", "shape"} - set(fields)
    if missing:
        raise ModelFileError(f"{path}: not a transition model file (no {', '.join(sorted(missing))})")
    if str(fields.get("format", "")) != MODEL_FORMAT:
        raise ModelFileError(f"{path}: format is {fields.get('format')!r}, expected {MODEL_FORMAT!r}")
    if str(fields["domain_sha256"]) != world.spec.sha256:
        raise ModelFileError(f"{path}: estimated on another domain file ({fields['domain']}); "
                             f"{world.spec.source} has changed or is a different arena")
    want = (world.n_states * world.n_actions, world.n_states)
    try:
        fits = fields["shape"].shape == (2,) and tuple(int(v) for v in fields["shape"]) == want
    except (ValueError, TypeError, OverflowError):          # not whole numbers
        fits = False
    if not fits:
        raise ModelFileError(f"{path}: shape {fields['shape'].tolist()} does not fit {world.name}")
    try:
        T = sp.csr_matrix((fields["data"], fields["indices"], fields["indptr"]), shape=want)
        T.check_format(full_check=True)
    except (ValueError, TypeError, IndexError) as exc:
        raise ModelFileError(f"{path}: not a sparse transition matrix ({exc})") from None
    if not np.all(np.isfinite(T.data)) or np.any(T.data < 0):
        raise ModelFileError(f"{path}: negative or non-finite probabilities")
    sums = np.asarray(T.sum(axis=1)).ravel()
    bad = np.flatnonzero(np.abs(sums - 1.0) > 1e-6)
    if bad.size:
        s, a = divmod(int(bad[0]), world.n_actions)
        raise ModelFileError(f"{path}: P(·|s={s}, a={a}) sums to {sums[bad[0]]:.6g}, not 1")
    return T


def planning_mdp(world, transition_model="") -> TabularMDP:
    """The MDP to plan on: ``world.mdp``, or the arena's MDP on the §7 model saved at ``transition_model``.

    :class:`ModelFileError` when the file cannot be used or ``world`` is not an arena.
    """
    if not transition_model:
        return world.mdp
    if not isinstance(world, ArenaWorld):
        raise ModelFileError(f"{transition_model}: an estimated transition model needs an arena domain, "
                             f"{world.spec.source} is a {world.spec.kind}")
    mdp = world.mdp
    return TabularMDP(load_transition_model(transition_model, world), mdp.features, mdp.gamma, mdp.start)
