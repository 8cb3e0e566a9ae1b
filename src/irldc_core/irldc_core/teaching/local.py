"""The teaching graph in one process: the learner's acting loop and the reward estimator's session on a
simulated clock (no DDS, no threads, no sleeping).

``irldc-teach`` and ``irldc-highway`` are this. The learner node's :class:`~.acting.ActingLoop` acts; the
reward estimator node's :class:`~.sessions.EstimatorSession` takes every record it sends, in order, into its
session log (the log the node writes, :mod:`irldc_core.experience_log`) and its
:class:`~irldc_core.estimator.Estimator`; each fit's policy (and, for active exploration, its query table)
goes back to the loop as the node publishes them. What the nodes carry over topics is carried here by
:meth:`LocalSession.carry`, at once: a fit's policy reaches the loop before its next decision, as a
scripted teacher's session over the graph with ``follow_fits`` gets it.

So the θ of either program is the graph's: the log it writes, replayed through the estimator's code
(:func:`irldc_core.teaching.sessions.replay_log`), gives it bit for bit (test/core/test_local_teaching.py).
"""

from __future__ import annotations

from typing import Callable, List, NamedTuple, Optional

from .. import active
from ..estimator import NO_CRITIQUE, OWN, PAUSE, Update
from ..planning import soft_solve
from .acting import ActingLoop
from .sessions import EstimatorSession, open_session
from .settings import Settings

# A simulated teacher answers at once, so a decision needs no grace and no pause before the next; the window
# is the simulated seconds an unanswered decision waits (each tick moves the clock by it).
SIMULATED = dict(critique_window=1.0, critique_grace=0.0, step_period=0.0)
MAX_IDLE_TICKS = 1000        # ticks without a decision before the loop is said to be stuck


class Decision(NamedTuple):
    step: int
    state: int
    action: int


def open_local_session(world, params: dict, log_dir, program: str) -> EstimatorSession:
    """A new estimator session for ``program`` on ``world``, its log in ``log_dir`` (the header the
    reward_estimator node writes: the domain file, its hash and the parameters)."""
    header = {"domain": world.name, "domain_file": world.spec.source, "domain_sha256": world.spec.sha256,
              "parameters": dict(params)}
    return open_session(world.mdp, params, log_dir, program, header, resume=False)


class LocalSession:
    """The learner's loop and the estimator's session, wired as the graph wires them (module docstring).

    ``on_update(update)`` is called after each fit has reached the loop. The clock is :attr:`now`
    (simulated seconds); :meth:`tick` moves it.
    """

    def __init__(self, world, session: EstimatorSession, body, rng, settings: Optional[Settings] = None,
                 on_update: Optional[Callable[[Update], None]] = None):
        self.world, self.session, self.est, self.body = world, session, session.est, body
        self.settings = settings or Settings(**SIMULATED)
        self.on_update = on_update
        self.now = 0.0
        self.decision: Optional[Decision] = None     # the latest decision, until the caller takes it
        self.lines: List[tuple] = list(session.lines)  # (level, text) the loop and the session said
        self.queries = None
        self.loop = ActingLoop(world, body, rng, mode=PAUSE, first_step=self.est.next_step, settings=self.settings)
        # the estimator's first policy, at its θ before any fit (the node publishes it on start)
        self.loop.on_policy(soft_solve(self.est.mdp, self.est.theta, self.est.params["beta"], jacobian=False).pi,
                            self.now)
        self.carry()

    # ------------------------------------------------------------ the teacher's inputs
    def set_mode(self, mode):
        self.loop.on_mode(mode, self.now)
        self.carry()

    def demonstrate(self, action) -> Optional[str]:
        """The teacher's action, executed and recorded; the reason it was refused, or None."""
        reason = self.loop.on_teacher_action(int(action), self.now)
        self.carry()
        return reason

    def critique(self, step, value):
        """The teacher's critique of decision ``step``: the loop's verdict."""
        verdict = self.loop.on_critique(int(step), int(value), self.now)
        self.carry()
        return verdict

    def update(self, reason="request") -> Optional[Update]:
        """An update asked for (the node's ``irldc/update_reward``), logged and sent to the loop."""
        update = self.session.update(reason)
        self.fitted(update)
        return update

    # ------------------------------------------------------------ the clock
    def tick(self, seconds=None):
        """Move the clock (by ``seconds``; default: the longest a decision waits for its answer) and tick."""
        s = self.settings
        self.now += max(s.critique_window + s.critique_grace, s.step_period) if seconds is None else seconds
        self.loop.tick(self.now)
        self.carry()

    def next_decision(self) -> Decision:
        """Tick until the loop decides; that decision (its window open, waiting for an answer)."""
        self.decision = None
        for _ in range(MAX_IDLE_TICKS):
            self.tick()
            if self.decision is not None:
                return self.decision
        said = "; ".join(text for _, text in self.lines[-3:])
        raise RuntimeError(f"the acting loop made no decision in {MAX_IDLE_TICKS} ticks (mode {self.loop.mode}; "
                           f"it said: {said or 'nothing'})")

    def close(self):
        """The loop stops (records still in a window go out), then the log is closed."""
        self.loop.shutdown(self.now)
        self.carry()
        self.session.log.close()

    # ------------------------------------------------------------ what the topics carry
    def carry(self):
        """Everything the loop said, to where the graph takes it: records to the estimator's session (each fit
        back to the loop), the latest decision to the caller."""
        out = self.loop.out
        while out:
            kind, payload = out.popleft()
            if kind == "record":
                self.take(payload)
            elif kind == "decision":
                self.decision = Decision(*payload)
            elif kind == "log":
                self.lines.append(payload)

    def take(self, record):
        update, _, lines = self.session.take(record)
        self.lines += lines
        if update is not None:
            self.fitted(update)
        elif getattr(record, "source", None) == OWN and record.critique != NO_CRITIQUE:
            self.send_query(rebuild=False)

    def fitted(self, update: Optional[Update]):
        """A fit's policy (and query table) to the loop, as the reward_estimator node publishes them."""
        if update is None:
            return
        self.loop.on_policy(update.fit.solution.pi, self.now)
        self.send_query(rebuild=True)
        if self.on_update is not None:
            self.on_update(update)

    def send_query(self, rebuild):
        """Active exploration: the last fit's query table, reweighted by the critiques since (the node's
        ``irldc/query``)."""
        if self.settings.exploration != "active" or self.est.last_fit is None:
            return
        if rebuild or self.queries is None:
            self.queries = active.for_estimator(self.est)
        q = self.queries
        q.observe(self.est.data()[1][self.est.fitted_data[1]:])          # the critiques since the fit
        self.loop.on_query(q.table, q.info)
