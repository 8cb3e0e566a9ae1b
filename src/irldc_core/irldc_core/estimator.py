"""The reward estimator: buffered experience, its update schedule and the fit (ALGORITHM.md §5, §6).

One :class:`Estimator` serves every place that turns a stream of experience
into θ — the ``reward_estimator`` node (which only validates, logs, hands
records to it and publishes), ``irldc-replay`` (which drives it on a bag's
records, in the bag's order) and a restart from the session log — so the
schedule and the fit are written once and a replay reproduces the live θ
exactly. Pure Python: no ROS.

The stream is ordered: experience records and **mode changes** arrive on one
topic from one writer (the learner; ARCHITECTURE.md's ``irldc/experience``
with ``source 2``, docs/CONTRACT.md, "Additions to the contract"), so "the
demonstrations are all in" is the position of the ``learn`` marker in the
stream, never a timer's guess.

Schedule (§6, batch mode): MLIRLDC runs

- after every ``batch`` learner steps (``batch_mode: steps``) or critiqued
  learner steps (``batch_mode: critiques``) since the last update;
- at a mode change to ``learn`` or ``satisfied``;
- on request (:meth:`Estimator.update`, the node's ``irldc/update_reward``);

except that an update whose data — ``D_T ∪ D_L`` and ``F`` — have not changed
since the last fit does nothing (θ is already their fit; uncritiqued steps
carry no information, §6 adds a step to ``D_L`` only with its critique). So
a request right after an update, or a second one, changes nothing, and a
replay reproduces the live θ. A request *between* a batch's records does
change it: it fits part of the batch early, the batches after it count from
there, and every later fit warm-starts from another θ — a fit no replay of
the bag makes, since requests are not recorded. ``irldc-session`` therefore
asks for its final update only once the estimator has read the learner's
"satisfied" (docs/GUIDE.md, "A scripted teacher outpaces the fits"). Each fit is
:func:`irldc_core.mlirldc` warm-started from the last θ, with the restarted
starts of :func:`irldc_core.likelihood.fit_table` keyed by ``seed``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, List, NamedTuple, Optional, Tuple

import numpy as np

from .feedback import (DEFAULT_RESTART, DEFAULT_XI, DEMO_WEIGHT, EPSILON_MODES, ESTIMATE, RESTART_WHEN,
                       estimate_epsilon, mlirldc, pair_weights)
from .likelihood import DEFAULT_BETA, DEFAULT_RESTARTS, SCREEN_ITER, FitResult

# ---------------------------------------------------------------- the records (ARCHITECTURE.md, "Topics")
# The one definition of the critique values, experience sources and modes: every module (the nodes through
# irldc_ros.messages, which re-exports them) uses these names, never the numbers or strings.
GOOD, BAD, NO_CRITIQUE = 1, -1, 0
DEMONSTRATION, OWN, MODE_CHANGE = 0, 1, 2        # experience `source`
DEMONSTRATE, LEARN, PAUSE, SATISFIED = "demonstrate", "learn", "pause", "satisfied"
MODES = (DEMONSTRATE, LEARN, PAUSE, SATISFIED)   # a mode change's index on irldc/experience is its place here
UPDATE_MODES = (LEARN, SATISFIED)                # a change to these asks for an update
BATCH_MODES = ("steps", "critiques")


class Experience(NamedTuple):
    """One ``irldc/experience`` record: a demonstration (source 0) or a learner step (source 1)."""
    step: int
    state: int
    action: int
    next_state: int
    critique: int   # +1, -1, or 0 (none received)
    source: int     # 0 demonstration, 1 the learner's own action


class ModeChange(NamedTuple):
    """A mode change in the experience stream (source 2): the learner's mode from ``step`` on.
    ``step`` is None for a change recovered from a recording made before changes had steps."""
    step: Optional[int]
    mode: str


# Steps a record may skip: a gap no learner could fill (it keeps this many records to send again) is refused.
MAX_STEP_GAP = 100_000


class StepOrderError(ValueError):
    """A record whose step is not after the last one (steps strictly increase within a session)."""


# ---------------------------------------------------------------- parameters, with their defaults, once
@dataclass(frozen=True)
class Parameter:
    name: str
    default: object
    description: str
    lo: Optional[float] = None
    hi: Optional[float] = None
    choices: Tuple[str, ...] = ()

    def problem(self, value) -> Optional[str]:
        """What is wrong with ``value`` for this parameter (None if nothing): the one range and choice rule
        a command-line flag of it uses (the nodes declare the same range, irldc_ros_base.params)."""
        if self.choices:
            return None if value in self.choices else f"expected one of {', '.join(self.choices)}, got {value!r}"
        integer = isinstance(self.default, int)
        kind_ok = type(value) is int if integer else type(value) in (int, float)   # a bool is neither
        if not (kind_ok and self.lo <= value <= self.hi):   # NaN fails too
            return (f"expected {'an integer' if integer else 'a number'} in {self.lo:g}..{self.hi:g}, "
                    f"got {value!r}")
        return None


def parameter(name) -> Parameter:
    """The :class:`Parameter` called ``name``."""
    return next(p for p in PARAMETERS if p.name == name)


def add_flag(parser, name, help=None):
    """Add ``--name`` (``_`` as ``-``) to an argparse ``parser`` for the estimator's parameter ``name``: its kind and
    default, and ``help`` (default: its description). :func:`flag_problem` checks the value's range after parsing."""
    spec = parameter(name)
    parser.add_argument("--" + name.replace("_", "-"), type=type(spec.default), default=spec.default,
                        help=(help or spec.description) + " (default: %(default)s)")


def flag_problem(args, names) -> Optional[str]:
    """The first of the estimator's parameters ``names`` whose command-line value (an attribute of ``args``) breaks
    its range, as ``"--flag: what is wrong"``, or None: a command's flags and the nodes' parameters share one rule."""
    for name in names:
        problem = parameter(name).problem(getattr(args, name))
        if problem:
            return f"--{name.replace('_', '-')}: {problem}"
    return None


PARAMETERS = (
    Parameter("beta", DEFAULT_BETA, "Boltzmann inverse temperature β (ALGORITHM.md §2)", 1e-3, 1e3),
    Parameter("epsilon", 0.0, "the teacher's feedback error ε (§4) when epsilon_mode is 'known'", 0.0, 0.99),
    Parameter("epsilon_mode", ESTIMATE,
              "'estimate': ε estimated from the critiques, a slip forgiven (irldc_core.feedback); "
              "'known': ε is the number epsilon", choices=EPSILON_MODES),
    Parameter("xi", DEFAULT_XI, "ξ of the teacher model (§4)", 1e-9, 1.0),
    Parameter("demo_weight", DEMO_WEIGHT,
              "weight of a demonstration pair in the MLIRLDC objective against a critiqued learner step's 1 "
              "(§5; irldc_core.feedback; 1: the paper's weighting)", 1e-3, 1e3),
    Parameter("batch_mode", "steps", "update after a batch of learner steps or of critiques (§6)",
              choices=BATCH_MODES),
    Parameter("batch", 10, "steps or critiques per MLIRLDC update (§6)", 1, 100000),
    Parameter("max_iter", 200, "optimiser iterations per start of an update", 1, 100000),
    Parameter("restarts", DEFAULT_RESTARTS,
              "random starts of every fit besides the warm start; the best objective is kept "
              "(irldc_core.likelihood; 0: the plain warm-started fit)", 0, 100),
    Parameter("restart", DEFAULT_RESTART,
              "when the restarts run: 'contradicted' only when the warm start's optimum contradicts more than "
              "10 % of the critiques (irldc_core.feedback.contradiction), 'always' at every fit",
              choices=RESTART_WHEN),
    Parameter("screen_iter", SCREEN_ITER,
              "optimiser iterations of each restart before the best one may be fitted to the end "
              "(0: every restart to the end)", 0, 1000),
    Parameter("seed", 0, "seed of the fits' random starts (a replay with the same seed gives the same θ)",
              0, 2**31 - 1),
)
DEFAULTS = {p.name: p.default for p in PARAMETERS}


def parameters(overrides=None) -> dict:
    """The estimator's parameters: :data:`DEFAULTS` updated by ``overrides`` (unknown names ignored)."""
    out = dict(DEFAULTS)
    for key, value in (overrides or {}).items():
        if key in out:
            out[key] = value
    return out


# ---------------------------------------------------------------- the schedule (§6)
class UpdateSchedule:
    """Counts what a batch counts since the last update: learner steps or critiqued learner steps."""

    def __init__(self, batch_mode="steps", batch=10):
        if batch_mode not in BATCH_MODES:
            raise ValueError(f"batch_mode: expected one of {', '.join(BATCH_MODES)}, got {batch_mode!r}")
        if int(batch) < 1:
            raise ValueError(f"batch: must be ≥ 1, got {batch}")
        self.batch_mode, self.batch = batch_mode, int(batch)
        self.count = 0

    def add(self, own: bool, critiqued: bool) -> bool:
        """Count one step; True when a batch is complete."""
        if own and (critiqued or self.batch_mode == "steps"):
            self.count += 1
        return self.count >= self.batch

    def reset(self):
        self.count = 0


class Update(NamedTuple):
    reason: str
    records: int            # experience records in the buffer at this update
    fit: FitResult


class _Rows:
    """A growing integer table: appends are list appends; :meth:`view` converts only the rows
    added since the last view (amortised O(1) a row, whatever the number of views)."""

    def __init__(self, width):
        self._a = np.zeros((0, width), dtype=np.int64)
        self._new = []

    @property
    def n(self):
        return len(self._a) + len(self._new)

    def append(self, row):
        self._new.append(row)

    def view(self):
        if self._new:
            self._a = np.concatenate([self._a, np.asarray(self._new, dtype=np.int64).reshape(-1, self._a.shape[1])])
            self._new = []
        return self._a


# ---------------------------------------------------------------- the estimator
class Estimator:
    """θ from an ordered stream of :class:`Experience` and :class:`ModeChange` (module docstring).

    ``mdp``: the MDP planned on (the domain's, or a §7 model's); ``params``: overrides of
    :data:`DEFAULTS`; ``theta``: the starting θ (default 0). ``on_warm_fit(update)``, if given,
    is called during an update with the warm start's optimum before the restarts run (an
    anytime θ, for a node to publish at once); the update's result does not depend on it.
    """

    def __init__(self, mdp, params=None, theta=None, on_warm_fit=None, first_step=0):
        self.mdp = mdp
        self.on_warm_fit = on_warm_fit
        self.params = parameters(params)
        self.schedule = UpdateSchedule(self.params["batch_mode"], self.params["batch"])
        self.theta = np.zeros(mdp.n_features) if theta is None else np.asarray(theta, dtype=float).copy()
        self.experience: List[Experience] = []
        # records, demonstrations, learner steps and critiques (good, bad) in the buffer
        self.counts = dict.fromkeys(("records", "demonstrations", "learner steps", "critiques", "critiques good",
                                     "critiques bad"), 0)
        self._pairs, self._critiques = _Rows(2), _Rows(3)
        self._demonstrated: List[bool] = []      # per pair of _pairs: a demonstration (else a critiqued step)
        self.last_step = int(first_step) - 1      # a session after a reset continues the numbering
        self.updates = 0
        self.updated_at = 0           # records at the last update
        self.fitted_data = (0, 0)     # (pairs, critiques) at the last fit
        self.last_fit: Optional[FitResult] = None
        self.fitted = False           # θ is a fit of fitted_data (by an update, or restored from the log)
        self.mode_pending = False
        self._warm = None             # the last fit's planning solution: the next fit's first solve starts there

    # ------------------------------------------------------------ the stream
    @property
    def next_step(self):
        """The first step a record of this session may carry."""
        return self.last_step + 1

    def check_step(self, step):
        if step <= self.last_step:
            raise StepOrderError(f"step {step} is not after the last recorded step {self.last_step} "
                                 "(steps strictly increase within a session)")
        if step - self.next_step > MAX_STEP_GAP:
            # never adopted: one such record would make every later one of the learner "not after the last"
            raise StepOrderError(f"step {step} is more than {MAX_STEP_GAP} beyond the session's next step "
                                 f"{self.next_step} (a forged record, or a learner numbering far ahead)")

    def add(self, e: Experience, *, fit=True) -> Optional[Update]:
        """Buffer one record; the update it completes (a batch), if any. ``fit=False`` only buffers
        and schedules (a restart reading its log)."""
        self.check_step(e.step)
        self.last_step = e.step
        self.experience.append(e)
        critiqued = e.source == OWN and e.critique != NO_CRITIQUE
        c = self.counts
        c["records"] += 1
        c["demonstrations" if e.source == DEMONSTRATION else "learner steps"] += 1
        if critiqued:
            c["critiques"] += 1
            c["critiques good" if e.critique == GOOD else "critiques bad"] += 1
        if e.source == DEMONSTRATION or critiqued:
            self._pairs.append((e.state, e.action))
            self._demonstrated.append(e.source == DEMONSTRATION)
        if critiqued:
            self._critiques.append((e.state, e.action, e.critique))
        due = self.schedule.add(e.source == OWN, critiqued)
        if due and fit:
            return self._scheduled(f"batch of {self.schedule.batch} {self.schedule.batch_mode}")
        return None

    def mode(self, change: ModeChange, *, fit=True) -> Optional[Update]:
        """A mode change in the stream; at ``learn``/``satisfied`` the update it asks for, if any."""
        if change.step is not None:
            self.check_step(change.step)
            self.last_step = change.step
        if change.mode in UPDATE_MODES:
            self.mode_pending = True
            if fit:
                return self._scheduled(f"mode {change.mode}")
        return None

    def catch_up(self) -> Optional[Update]:
        """The update a restart owes (its log ended between a due record and its update), if any."""
        if self.schedule.count >= self.schedule.batch or self.mode_pending:
            return self._scheduled("catch-up after restart")
        return None

    def _scheduled(self, reason):
        self.schedule.reset()
        self.mode_pending = False
        return self.update(reason)

    # ------------------------------------------------------------ the fit
    @property
    def epsilon_setting(self):
        """What the fits are given as ε: ``"estimate"`` or the number ``epsilon`` (``epsilon_mode``)."""
        return ESTIMATE if self.params["epsilon_mode"] == ESTIMATE else float(self.params["epsilon"])

    @property
    def epsilon_hat(self) -> float:
        """The feedback error ε the fits use now: estimated from the buffered critiques
        (:func:`irldc_core.feedback.estimate_epsilon`), or ``epsilon`` when it is known."""
        if self.params["epsilon_mode"] != ESTIMATE:
            return float(self.params["epsilon"])
        return estimate_epsilon(self._critiques.view())

    def data_sizes(self):
        return self._pairs.n, self._critiques.n

    def data(self):
        """``(pairs (N, 2), critiques (M, 3))``: ``D_T ∪ D_L`` and ``F`` (§6)."""
        return self._pairs.view(), self._critiques.view()

    def pair_weights(self):
        """``(N,)``: the own weight of every pair of :meth:`data` in ``L_DC``
        (:func:`irldc_core.feedback.pair_weights`: ``demo_weight`` for a demonstration)."""
        return pair_weights(self._demonstrated, self.params["demo_weight"])

    def update(self, reason="request") -> Optional[Update]:
        """MLIRLDC (§5) on everything buffered, warm-started from the last θ; ``None`` when the data
        are those of this estimator's last fit (θ is already their fit: a second request, a batch of
        uncritiqued steps)."""
        self.schedule.reset()
        self.mode_pending = False
        if self.data_sizes() == self.fitted_data and self.fitted:
            self.updated_at = len(self.experience)
            return None
        p = self.params
        pairs, critiques = self.data()
        hook = self.on_warm_fit
        on_warm = None if hook is None else (lambda first: hook(Update(reason, len(self.experience), first)))
        fit = mlirldc(self.mdp, pairs, critiques, p["beta"], self.epsilon_setting, self.theta, xi=p["xi"],
                      weights=self.pair_weights(), own=~np.asarray(self._demonstrated, dtype=bool),
                      max_iter=p["max_iter"], restarts=p["restarts"],
                      restart=p["restart"], seed=p["seed"], screen_iter=p["screen_iter"], warm=self._warm,
                      on_warm=on_warm)
        # The planning warm start (a large map's cold solve costs seconds) moves θ within the optimiser's
        # tolerance only: an estimator restored from its log, which starts cold, fits on to within that of one
        # that never stopped, not bit for bit (docs/GUIDE.md, "Each estimator its own log").
        self._warm = fit.solution
        self.theta = np.asarray(fit.theta, dtype=float)
        self.last_fit = fit
        self.fitted = True
        self.updates += 1
        self.updated_at = len(self.experience)
        self.fitted_data = self.data_sizes()
        return Update(reason, self.updated_at, fit)

    # ------------------------------------------------------------ a restart from the session log
    def restore(self, events: Iterable, updates: Iterable[Tuple[int, Iterable[float]]] = ()):
        """Rebuild from a session log: ``events`` in order (:class:`Experience` / :class:`ModeChange`),
        ``updates`` the ``(records, θ)`` of its update lines. θ is the last update's; what came after
        that update's records is scheduled again, so :meth:`catch_up` owes what a crash skipped.
        Returns the problems of events skipped for their order."""
        updates = list(updates)
        last_records, theta = updates[-1] if updates else (0, None)
        fitted, skipped = (0, 0), []
        for ev in events:
            try:
                if isinstance(ev, ModeChange):
                    self.mode(ev, fit=False)
                else:
                    self.add(ev, fit=False)
            except StepOrderError as exc:          # a log edited by hand: the live node never wrote one
                skipped.append(f"{type(ev).__name__} at step {ev.step}: {exc}")
                continue
            if len(self.experience) <= last_records:      # before the last update: already fitted
                self.schedule.reset()
                self.mode_pending = False
                fitted = self.data_sizes()
        if theta is not None:
            self.theta = np.asarray(theta, dtype=float).copy()
            self.updates = len(updates)
            self.updated_at = last_records
            self.fitted_data = fitted
            self.fitted = True
        return skipped
