"""The interactive framework: the paper's Algorithm 1 (ALGORITHM.md §6).

    θ ← MLIRL(D_T)               (θ ← 0 when D_T is empty)
    repeat until the teacher is satisfied or the critique budget is spent:
        plan π_θ; interact N steps with the exploration policy;
        every critiqued (s, a, f) joins D_L and F;
        θ ← MLIRLDC(D_T ∪ D_L, F, θ)

The loop is written against a small learner interface so that IRLDC, its
ablations and the §9 baselines share one interaction protocol:
``learner.start(demos)`` then ``learner.update(demos, experience, critiques)``,
with ``learner.act_policy()`` (the (n, k) policy it acts with),
``learner.greedy_q()`` (values for greedy exploration) and
``learner.eval_policy()`` (the (n,) policy that is scored). ``exploration="active"``
acts by the query table of :mod:`irldc_core.active` (issue 15), built after every update;
with ``ask_threshold > 0`` (budget mode) it asks the teacher only where that critique is
worth the threshold in bits (:func:`irldc_core.active.worth_asking`) and acts on elsewhere.

"Learner" names two things in this project, both the paper's learning agent: here (and in
the §9 baselines of :mod:`irldc_core.baselines`) it is the simulated agent that both fits θ
and plans its policy (:class:`IRLDCLearner`); in a ROS session the ``learner`` node
(``irldc_ros.learner``) is the acting half — it chooses and executes actions and records the
experience — while the ``reward_estimator`` node fits θ (:class:`irldc_core.estimator.Estimator`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, List, Optional

import numpy as np

from . import active
from .estimator import BATCH_MODES
from .evaluation import greedy_policy
from .feedback import DEFAULT_XI, DEMO_WEIGHT, EPSILON_MODES, ESTIMATE, mlirldc, pair_weights, split_weights
from .likelihood import DEFAULT_BETA, mlirl
from .planning import soft_solve

EXPLORATION = ("probabilistic", "greedy", "random", "active")


class IRLDCLearner:
    """IRLDC: MLIRL on ``D_T`` first, then MLIRLDC on ``D_T ∪ D_L`` and ``F`` (§5).

    ``demo_weight``: a demonstration pair's weight in ``L_DC`` against a critiqued learner
    pair's 1 (:data:`irldc_core.feedback.DEMO_WEIGHT`; 1 is the paper's weighting).
    Ablations: ``enhance=False`` keeps the demonstrated actions (weights ``π_T(a|s)``
    only); ``use_experience=False`` drops ``D_L`` (the critiques still shape ``π_T``).

    ``epsilon_mode`` (the Estimator's parameter of that name): ``"estimate"`` (the default)
    estimates the teacher's feedback error from the critiques at every update and forgives a
    slip (:mod:`irldc_core.feedback`); ``"known"`` assumes ``epsilon``. ``epsilon_hat`` is the
    ε of the last fit.
    """

    name = "IRLDC"

    def __init__(self, mdp, *, beta=DEFAULT_BETA, epsilon=0.0, xi=DEFAULT_XI, enhance=True,
                 use_experience=True, demo_weight=DEMO_WEIGHT, epsilon_mode=ESTIMATE, **fit_options):
        if epsilon_mode not in EPSILON_MODES:
            raise ValueError(f"epsilon_mode: expected one of {', '.join(EPSILON_MODES)}, got {epsilon_mode!r}")
        self.mdp, self.beta, self.epsilon, self.xi = mdp, beta, epsilon, xi
        self.epsilon_mode = epsilon_mode
        self.epsilon_hat = None if epsilon_mode == ESTIMATE else float(epsilon)
        self.demo_weight = float(pair_weights([True], demo_weight)[0])
        self.enhance, self.use_experience = enhance, use_experience
        self.fit_options = fit_options
        self.theta = np.zeros(mdp.n_features)
        self._sol = None

    def start(self, demos):
        self.theta = (mlirl(self.mdp, demos, self.beta, **self.fit_options).theta if len(demos)
                      else np.zeros(self.mdp.n_features))
        self._plan()

    def update(self, demos, experience, critiques):
        pairs, weights = self.weighted_pairs(demos, experience)
        own = np.arange(len(pairs)) >= len(np.asarray(demos).reshape(-1, 2))
        setting = ESTIMATE if self.epsilon_mode == ESTIMATE else self.epsilon
        fit = mlirldc(self.mdp, pairs, critiques, self.beta, setting, self.theta, xi=self.xi,
                      enhance=self.enhance, weights=weights, own=own, warm=self._sol, **self.fit_options)
        self.theta, self.last_fit, self.epsilon_hat = fit.theta, fit, fit.epsilon
        self._sol = fit.solution

    def weighted_pairs(self, demos, experience):
        """``(pairs, weights)`` of ``L_DC``: ``D_T ∪ D_L`` (``D_T`` alone without experience) and
        the pairs' own weights (:func:`irldc_core.feedback.split_weights`)."""
        demos = np.asarray(demos, dtype=np.int64).reshape(-1, 2)
        experience = np.asarray(experience, dtype=np.int64).reshape(-1, 2)[:len(experience) if self.use_experience else 0]
        return np.concatenate([demos, experience]), split_weights(len(demos), len(experience), self.demo_weight)

    def _plan(self):
        self._sol = soft_solve(self.mdp, self.theta, self.beta, warm=self._sol)

    def act_policy(self):
        return self._sol.pi

    def greedy_q(self):
        return self._sol.Q

    def eval_policy(self):
        return greedy_policy(self.mdp, self.theta)


@dataclass
class TeachingRecord:
    critiques: int          # critiques used so far
    steps: int              # interaction steps (decisions made) so far
    theta: Optional[np.ndarray]
    score: float            # normalised score (nan without a scorer)
    requested: int = 0      # critiques requested so far (= steps unless in budget mode)


@dataclass
class TeachingRun:
    records: List[TeachingRecord] = field(default_factory=list)
    experience: Optional[np.ndarray] = None     # (N, 2) D_L
    critiques: Optional[np.ndarray] = None      # (M, 3) F
    satisfied: bool = False
    decisions: int = 0          # interaction steps
    requested: int = 0          # critiques requested (every decision, unless in budget mode)
    nothing_to_ask: bool = False    # budget mode ended: no pair of the posterior worth a critique

    def curve(self):
        return (np.array([r.critiques for r in self.records]), np.array([r.score for r in self.records]))


def choose_action(rng, exploration, pi_row, q_row):
    """One action by the exploration policy of §6. For ``"active"`` ``q_row`` is the state's
    row of the query table (:class:`irldc_core.active.QueryTable`), maximised like greedy's Q;
    its ties (nothing to learn here or within reach) go by the Boltzmann policy ``pi_row``."""
    k = len(pi_row)
    if exploration == "probabilistic":
        return int(min(np.searchsorted(np.cumsum(pi_row), rng.random() * pi_row.sum(), side="right"), k - 1))
    if exploration in ("greedy", "active"):
        best = np.flatnonzero(q_row >= q_row.max() - 1e-12 * max(1.0, abs(q_row.max())))
        if len(best) > 1 and exploration == "active":
            return int(best[choose_action(rng, "probabilistic", pi_row[best], None)])
        return int(best[0] if len(best) == 1 else rng.choice(best))
    if exploration == "random":
        return int(rng.integers(k))
    raise ValueError(f"exploration: expected one of {', '.join(EXPLORATION)}, got {exploration!r}")


def run_teaching(env, learner, teacher, demos=None, *, budget=300, batch=10, batch_mode="steps",
                 exploration="probabilistic", episode_len=50, scorer=None, satisfied_at=None,
                 rng=None, max_steps=None, ask_threshold=0.0,
                 progress: Optional[Callable[[int], None]] = None) -> TeachingRun:
    """Algorithm 1 (§6) until ``budget`` critiques are used or the teacher is satisfied.

    ``env``: ``sample_start(rng)``, ``step(s, a, rng)``, ``is_terminal(s)``.
    ``teacher.critique(s, a)`` returns ``+1``, ``-1`` or ``None``.
    ``batch``: steps (``batch_mode="steps"``) or critiques (``"critiques"``) per update.
    ``scorer``: an :class:`~irldc_core.evaluation.Scorer`; ``satisfied_at``: a normalised
    score at which the teacher declares itself satisfied. ``progress(n)`` is called with the
    critiques used after each update.

    ``ask_threshold`` (bits, budget mode; ``exploration="active"`` only): a critique is
    requested — and can count against ``budget`` — only where the chosen pair's expected
    information reaches it (:func:`irldc_core.active.worth_asking`); the other steps go on
    at once, uncritiqued. When no pair of a fresh query table reaches it, the run ends
    (``run.nothing_to_ask``). 0 asks at every step, as without budget mode. The run reports
    decisions made (``run.decisions``) and critiques requested (``run.requested``) apart.
    """
    if batch_mode not in BATCH_MODES:
        raise ValueError(f"batch_mode: expected one of {', '.join(BATCH_MODES)}, got {batch_mode!r}")
    if exploration not in EXPLORATION:
        raise ValueError(f"exploration: expected one of {', '.join(EXPLORATION)}, got {exploration!r}")
    if batch < 1:
        raise ValueError(f"batch: must be ≥ 1, got {batch}")
    active.worth_asking(0.0, ask_threshold)             # the threshold's own check
    budget_mode = ask_threshold > 0
    if budget_mode and exploration != "active":
        raise ValueError(f"ask_threshold: budget mode needs exploration 'active', got {exploration!r}")
    rng = np.random.default_rng(rng)
    demos = np.zeros((0, 2), dtype=np.int64) if demos is None else np.asarray(demos, dtype=np.int64).reshape(-1, 2)
    max_steps = max_steps if max_steps is not None else 200 * max(budget, 1)
    learner.start(demos)
    run = TeachingRun()

    def record(n_crit, n_steps):
        score = scorer.normalised_policy(learner.eval_policy()) if scorer is not None else math.nan
        run.records.append(TeachingRecord(n_crit, n_steps, getattr(learner, "theta", None), score, requested))
        return score

    requested = 0
    score = record(0, 0)
    experience, critiques = [], []
    steps = 0
    s, t = env.sample_start(rng), 0
    while len(critiques) < budget and steps < max_steps:
        if satisfied_at is not None and score >= satisfied_at:
            run.satisfied = True
            break
        pi, Q = learner.act_policy(), learner.greedy_q()
        queries = None if exploration != "active" else active.for_learner(
            learner, demos, np.array(experience, dtype=np.int64).reshape(-1, 2),
            np.array(critiques, dtype=np.int64).reshape(-1, 3), rng=rng)
        if budget_mode and not active.anything_to_ask(queries.info, ask_threshold):
            run.nothing_to_ask = True
            break
        batch_steps = batch_crit = 0
        while len(critiques) < budget and steps < max_steps:
            row = Q[s] if queries is None else queries.observe(critiques[len(critiques) - batch_crit:])[s]
            if budget_mode and not active.anything_to_ask(queries.info, ask_threshold):
                break                    # nothing left to ask before the next update
            a = choose_action(rng, exploration, pi[s], row)
            s_next = env.step(s, a, rng)
            ask = not budget_mode or bool(active.worth_asking(queries.info[s, a], ask_threshold))
            f = teacher.critique(s, a) if ask else None
            requested += ask
            steps += 1
            batch_steps += 1
            if f is not None:
                experience.append((s, a))
                critiques.append((s, a, f))
                batch_crit += 1
            s, t = s_next, t + 1
            if env.is_terminal(s) or t >= episode_len:
                s, t = env.sample_start(rng), 0
            if (batch_steps if batch_mode == "steps" else batch_crit) >= batch:
                break
        if batch_crit == 0 and batch_mode == "steps":
            continue
        learner.update(demos, np.array(experience, dtype=np.int64).reshape(-1, 2),
                       np.array(critiques, dtype=np.int64).reshape(-1, 3))
        score = record(len(critiques), steps)
        if progress is not None:
            progress(len(critiques))
    if satisfied_at is not None and score >= satisfied_at:
        run.satisfied = True
    run.decisions, run.requested = steps, requested
    run.experience = np.array(experience, dtype=np.int64).reshape(-1, 2)
    run.critiques = np.array(critiques, dtype=np.int64).reshape(-1, 3)
    return run
