"""The simulated teacher node: a scripted teacher for headless runs and tests (ALGORITHM.md §11).

It knows the domain's true θ*, so it knows the optimal actions
(:func:`irldc_core.optimal_actions`). A session runs in three stages:

1. ``demonstrate``: sets the mode, then for ``demo_steps`` steps sends the
   action of its demonstration policy for each ``irldc/state`` the learner
   reports — optimal in a share ``demo_optimality`` of the states
   (``demo_model: habitual``, fixed wrong habits elsewhere, or ``random``;
   :func:`irldc_core.teachers.teacher_policy_table`);
2. ``learn``: sets the mode and critiques every ``irldc/decision`` good if the
   action is optimal and bad otherwise, flipped with probability ``epsilon``
   (:class:`irldc_core.SimulatedTeacher`; ``negative_only``, ``p_critique``);
3. ``satisfied``: once the normalised score (§8) of the estimator's
   ``irldc/reward`` reaches ``satisfied_score``, or after ``critique_budget``
   critiques.

Its critiques come as a person's would (:class:`irldc_core.person.Person`):
each answer is due ``reaction_time`` (the median of a log-normal delay of
spread ``reaction_spread``) after the decision was received, on the node's
clock (``use_sim_time`` included), so some land after the learner's critique
window; with probability ``slip`` the wrong key (the value flipped, beside
``epsilon``); and now and then (``pause_probability`` per decision) a pause
of ``pause_seconds`` on average in which nothing is answered. A critique
always names its decision's step. ``reaction_time: 0`` without pauses answers
at once, in the decision's callback.

It waits until the learner is on the graph (and has reported a state) before
it starts. Optimal actions and the score are computed on the estimator's MDP:
the domain's nominal model, or the §7 model given as ``transition_model`` (in
an arena, the one estimated from the robot's logged triplets).
"""

from __future__ import annotations

import sys

import numpy as np
from rclpy.node import Node

from irldc_core import Scorer, SimulatedTeacher, optimal_actions
from irldc_core.domains.arena import planning_mdp
from irldc_core.person import Person, PersonModel
from irldc_core.points import parse_point
from irldc_core.teachers import teacher_policy_table
from irldc_ros_base import topics
from irldc_ros_base.diagnostics import Diagnostics
from irldc_ros_base.node_main import run_node
from irldc_ros_base.params import (MAX_BUDGET, MAX_DEMO_STEPS, MAX_SATISFIED, MAX_SECONDS, MIN_SATISFIED,
                                     ParameterError, declare)

from . import messages as m
from .worlds import load_world

DEMO_MODELS = ("habitual", "random")
RESEND_AFTER = 3.0      # seconds without the learner taking a demonstration before it is sent again
LAST_RECORD_WAIT = 10.0  # seconds after a person's last critique before "satisfied" without its record


class SimulatedTeacherNode(Node):
    prog = "simulated_teacher"

    def __init__(self, **kwargs):
        super().__init__("simulated_teacher", **kwargs)
        domain_file = declare(self, "domain_file", "grid_10x10", "domain YAML file (needs true_theta)",
                              read_only=True)
        point = declare(self, "point", "", "demonstration point A1..A8, B1..B10 or C (ALGORITHM.md §11); "
                        "overrides demo_steps and demo_optimality when set", read_only=True)
        self.demo_steps = declare(self, "demo_steps", 100, "demonstration steps before learning",
                                  lo=0, hi=MAX_DEMO_STEPS, read_only=True)
        self.optimality = declare(self, "demo_optimality", 0.6, "optimality degree o of the demonstrations",
                                  lo=0.0, hi=1.0, read_only=True)
        self.demo_model = declare(self, "demo_model", "habitual", "demonstration error model",
                                  choices=DEMO_MODELS, read_only=True)
        epsilon = declare(self, "epsilon", 0.0, "true feedback error ε: probability a critique is flipped",
                          lo=0.0, hi=1.0, read_only=True)
        negative_only = declare(self, "negative_only", False, "give only negative critiques", read_only=True)
        p_critique = declare(self, "p_critique", 1.0, "probability of critiquing a decision",
                             lo=0.0, hi=1.0, read_only=True)
        self.satisfied_score = declare(self, "satisfied_score", 0.98,
                                       "normalised score (§8) at which the teacher is satisfied; "
                                       "above 1: never, only the critique budget ends the session",
                                       lo=MIN_SATISFIED, hi=MAX_SATISFIED, read_only=True)
        self.budget = declare(self, "critique_budget", 300, "critiques before the teacher stops",
                              lo=0, hi=MAX_BUDGET, read_only=True)
        seed = declare(self, "seed", -1, "random seed; -1 for a fresh one", lo=-1, hi=2**31 - 1, read_only=True)
        self.start_delay = declare(self, "start_delay", 1.0,
                                   "seconds between seeing the learner and the first demonstration",
                                   lo=0.0, hi=600.0, read_only=True)
        transition_model = declare(self, "transition_model", "",
                                   "§7 transition model (.npz) the estimator plans on; empty: the nominal model",
                                   read_only=True)
        person = {
            "reaction_time": declare(self, "reaction_time", 0.0, "median seconds from a decision's receipt to its "
                                     "critique (log-normal); 0: at once", lo=0.0, hi=MAX_SECONDS, read_only=True),
            "reaction_spread": declare(self, "reaction_spread", 0.5, "σ of the logarithm of the reaction time",
                                       lo=0.0, hi=3.0, read_only=True),
            "slip": declare(self, "slip", 0.0, "probability of the wrong key: the critique's value flipped "
                            "(beside epsilon), below 1", lo=0.0, hi=1.0, read_only=True),
            "pause_probability": declare(self, "pause_probability", 0.0, "probability that a decision starts a "
                                         "pause in which nothing is answered", lo=0.0, hi=1.0, read_only=True),
            "pause_seconds": declare(self, "pause_seconds", 10.0, "mean length of a pause (exponential), seconds",
                                     lo=0.0, hi=3600.0, read_only=True)}
        try:
            person = PersonModel(**person)
        except ValueError as exc:
            raise ParameterError(f"parameter {exc}") from None
        if point:
            try:
                pt = parse_point(point)
            except ValueError as exc:
                raise ParameterError(f"parameter point: {exc}") from None
            self.demo_steps, self.optimality = pt.steps, pt.optimality

        self.world = load_world(domain_file)
        if self.world.true_theta is None:
            raise ParameterError(f"{self.world.spec.source}: true_theta: missing (the simulated teacher needs it)")
        mdp = planning_mdp(self.world, transition_model)
        self.n, self.k = self.world.n_states, self.world.n_actions
        self.rng = np.random.default_rng(None if seed < 0 else seed)
        self.optimal = optimal_actions(mdp, self.world.true_theta)
        terminal = np.array([self.world.is_terminal(s) for s in range(self.n)])
        self.demo_policy = teacher_policy_table(self.optimal, self.optimality, self.rng, model=self.demo_model,
                                                terminal=terminal)
        self.critic = SimulatedTeacher(self.optimal, epsilon, negative_only=negative_only, p_critique=p_critique,
                                       rng=self.rng.integers(2**32))
        self.scorer = Scorer(mdp, self.world.true_theta)
        # drawn after every other use of self.rng: a person's settings change no demonstration or critique
        self.person = Person(person, rng=self.rng.integers(2**32))
        self.answer_timers = []
        self.last_answer = None          # (step, given at) of the budget's last critique, its record not yet back

        self.stage = "waiting"
        self.demos_sent = 0
        self.demos_recorded = 0     # the learner's demonstration records: what counts as demonstrated
        self.demos_optimal = 0
        self.awaiting_state = False
        self.state_since_sent = False   # a state has come since the last demonstration was sent
        self.critiques = 0
        self.score = float("nan")
        self.learner_seen_at = None
        self.mode_set_at = self.sent_at = 0.0

        self.diag = Diagnostics(self, hardware_id=self.world.name)
        self.pub_mode = topics.publisher(self, topics.MODE)
        self.pub_action = topics.publisher(self, topics.TEACHER_ACTION)
        self.pub_critique = topics.publisher(self, topics.CRITIQUE)
        topics.subscription(self, topics.STATE, self.on_state)
        # θ first: rclpy's executor handles ready subscriptions in the order they were made, and a decision
        # waiting beside the θ of the same update must not be critiqued before that θ may satisfy the teacher
        # (its critique would go into the final refit: an arena session satisfied at 1.000 after 20 critiques
        # ended at 0.965 after 21)
        topics.subscription(self, topics.REWARD, self.on_reward)
        # budget mode (docs/CONTRACT.md, irldc/critique_request): only the decisions that ask are critiqued; the
        # request comes before its decision (subscribed first, so it is handled first when both wait)
        self.requests = {}               # step → asks (m.remember_request)
        self.pending = None              # (decision, received at) whose request had not arrived (budget mode)
        self.last_step = None            # the last decision's step (a lower one: the learner restarted)
        topics.subscription(self, topics.CRITIQUE_REQUEST, self.on_critique_request)
        topics.subscription(self, topics.DECISION, self.on_decision)
        # the learner's mode changes come in order on its experience stream: the first demonstration
        # goes out once the learner says it is in demonstrate mode (no timer)
        topics.subscription(self, topics.EXPERIENCE, self.on_experience)
        self.timer = self.create_timer(0.1, self.on_timer)
        self.state = None
        self.refresh()
        self.get_logger().info(f"simulated teacher: {self.demo_steps} demonstration steps at "
                               f"{self.optimality:.0%} ({self.demo_model}), then up to {self.budget} critiques "
                               f"(ε = {epsilon}); satisfied at a normalised score of {self.satisfied_score}"
                               + ("" if person == PersonModel() else
                                  f"; a person: reaction time {person.reaction_time:g} s (median), slip "
                                  f"{person.slip:g}, pauses {person.pause_probability:g}"))

    def refresh(self):
        self.diag.set("stage", self.stage)
        self.diag.set("demonstrations", self.demos_sent)
        self.diag.set("demonstration optimality",
                      self.demos_optimal / self.demos_sent if self.demos_sent else float("nan"))
        self.diag.set("critiques", self.critiques)
        self.diag.set("score", self.score)
        self.diag.set("slips", self.person.slips)
        self.diag.set("decisions unanswered (pauses)", self.person.unanswered)

    def set_mode(self, mode):
        self.stage = mode
        self.pub_mode.publish(m.pack_mode(mode))
        self.get_logger().info(f"mode: {mode}")
        self.refresh()
        self.diag.publish()

    # ------------------------------------------------------------ stage machine
    def on_timer(self):
        now = self.get_clock().now().nanoseconds * 1e-9
        if self.last_answer is not None and now - self.last_answer[1] >= LAST_RECORD_WAIT:
            self.budget_spent()             # its record never came: satisfied all the same
        if self.stage == m.DEMONSTRATE:
            # The first action goes out when the learner tells its mode change (on_experience); a learner
            # that was in demonstrate mode already tells none, so after RESEND_AFTER it goes out anyway.
            # An action the learner did not take (lost, or it was busy) is sent again.
            if self.demos_sent == 0 and self.state is not None and now - self.mode_set_at >= RESEND_AFTER:
                self.send_demonstration()
            elif self.awaiting_state and now - self.sent_at >= RESEND_AFTER and self.demos_recorded >= self.demos_sent:
                self.state_since_sent = True        # taken (its record is here), its state never came: go on
                self.next_demonstration()
            elif self.awaiting_state and now - self.sent_at >= RESEND_AFTER:
                self.get_logger().warning("no record from the learner: sending the demonstration again")
                self.demos_sent -= 1
                self.demos_optimal -= int(self.optimal[self.sent_state, self.sent_action])
                self.send_demonstration()
            return
        if self.stage != "waiting":
            return
        ready = (self.state is not None and self.pub_mode.get_subscription_count() > 0
                 and self.pub_action.get_subscription_count() > 0 and self.pub_critique.get_subscription_count() > 0)
        if not ready:
            return
        if self.learner_seen_at is None:
            self.learner_seen_at = now
            return
        if now - self.learner_seen_at < self.start_delay:
            return
        self.mode_set_at = now
        self.set_mode(m.DEMONSTRATE if self.demo_steps > 0 else m.LEARN)

    def send_demonstration(self):
        a = int(self.demo_policy[self.state])
        self.demos_sent += 1
        self.demos_optimal += int(self.optimal[self.state, a])
        self.awaiting_state = True
        self.state_since_sent = False
        self.sent_at = self.get_clock().now().nanoseconds * 1e-9
        self.sent_state, self.sent_action = self.state, a
        self.pub_action.publish(m.pack_action(a))

    def on_state(self, msg):
        try:
            self.state = m.unpack_state(msg, self.n)
        except m.MessageError as exc:
            self.diag.reject(topics.STATE.name, exc)
            return
        self.state_since_sent = True
        self.next_demonstration()

    def next_demonstration(self):
        """The next demonstration (or "learn" after the last) once the learner has taken the last one: its
        record is here and a state since it was sent. The learner publishes the record, then the state it
        stands in, but on two topics either may arrive first; acting on the state alone sent one
        demonstration too many whenever the state overtook the last record. A state can also come from
        before the action was taken (the learner says its state when it changes mode), so the records
        count the demonstrations, not the states."""
        if not (self.stage == m.DEMONSTRATE and self.awaiting_state and self.state_since_sent
                and self.demos_recorded >= self.demos_sent):
            return
        self.awaiting_state = False
        if self.demos_recorded < self.demo_steps:
            self.send_demonstration()
        else:
            # the learner published the last record before its state, and tells "learn" after it:
            # the estimator fits on every demonstration (ordered stream)
            self.set_mode(m.LEARN)

    def on_experience(self, msg):
        try:
            e = m.unpack_experience(msg, self.n, self.k, mode_changes=True)
        except m.MessageError as exc:
            self.diag.reject(topics.EXPERIENCE.name, exc)
            return
        if (isinstance(e, m.ModeChange) and e.mode == m.DEMONSTRATE and self.stage == m.DEMONSTRATE
                and self.demos_sent == 0 and self.state is not None):
            self.send_demonstration()
        elif isinstance(e, m.Experience) and e.source == m.DEMONSTRATION and self.stage == m.DEMONSTRATE:
            self.demos_recorded += 1
            self.next_demonstration()
        elif (isinstance(e, m.Experience) and self.last_answer is not None and e.source == m.OWN
              and e.step >= self.last_answer[0]):
            self.budget_spent()             # the last critique's decision is recorded: it counted, or was late

    def on_critique_request(self, msg):
        r = m.take_request(self.requests, msg, self.diag, topics.CRITIQUE_REQUEST.name)
        if r is None:
            return
        pending, self.pending = self.pending, None
        if pending is not None and pending[0].step == r.step and r.requested:
            self.answer(*pending)           # the decision came before its request: answered now

    def on_decision(self, msg):
        try:
            d = m.unpack_decision(msg, self.n, self.k)
        except m.MessageError as exc:
            self.diag.reject(topics.DECISION.name, exc)
            return
        m.new_numbering(self.requests, d.step, self.last_step)
        self.last_step = d.step
        asks = m.decision_asks(self.requests, d.step)
        now = self.now()
        self.pending = (d, now) if asks is None else None   # budget mode, its request not here yet: wait for it
        if asks is not True:
            return
        self.answer(d, now)

    def now(self):
        return self.get_clock().now().nanoseconds * 1e-9

    def answer(self, d, received):
        """The critique of decision ``d`` (one that asks, received at ``received``): given now or scheduled,
        unless the teacher is not teaching now or the answers already due spend the budget."""
        if self.stage != m.LEARN or self.critiques + self.person.pending >= self.budget:
            return
        value = self.critic.critique(d.state, d.action)
        if value is None:
            return
        a = self.person.hear(d.step, value, received)
        if a is None:
            self.refresh()                  # a pause: not answered
            return
        now = self.now()
        if a.due <= now:
            self.give_due(now)
            return
        # a one-shot timer on the node's clock (sim time included), from the decision's receipt
        timer = self.create_timer(a.due - now, lambda: self.on_answer_timer(timer))
        self.answer_timers.append(timer)

    def on_answer_timer(self, timer):
        timer.cancel()
        self.destroy_timer(timer)
        self.answer_timers.remove(timer)
        self.give_due(self.now())

    def give_due(self, now):
        """Publish the answers due by ``now``, each naming its decision's step."""
        for a in self.person.due(now):
            if self.stage != m.LEARN or self.critiques >= self.budget:
                continue
            self.pub_critique.publish(m.pack_critique(m.Critique(a.step, a.value)))
            self.critiques += 1
            self.refresh()
            if self.critiques >= self.budget:
                # "satisfied" now could reach the learner before this critique (another topic) and end the
                # decision's window and grace, refusing it; a late answer is taken for a grace after its window
                # too. Satisfied once its decision's record is back, in order on the experience stream.
                self.last_answer = (a.step, now)

    def budget_spent(self):
        self.last_answer = None
        if self.stage != m.LEARN:
            return
        self.get_logger().info(f"critique budget of {self.budget} spent")
        self.set_mode(m.SATISFIED)

    def on_reward(self, msg):
        try:
            theta = m.unpack_reward(msg, self.world.feature_names)
        except m.MessageError as exc:
            self.diag.reject(topics.REWARD.name, exc)
            return
        self.score = float(self.scorer.normalised(theta))
        self.refresh()
        if self.stage == m.LEARN and self.score >= self.satisfied_score and self.satisfied_score <= 1.0:
            self.get_logger().info(f"normalised score {self.score:.3f} ≥ {self.satisfied_score}: satisfied")
            self.person.forget()            # satisfied: the answers not yet given are not given
            self.set_mode(m.SATISFIED)


def main(args=None):
    return run_node(SimulatedTeacherNode, args)


if __name__ == "__main__":
    sys.exit(main())
