"""The learner's run-time parameters (:data:`PARAMETERS`, their values :class:`Settings`), the step being
executed (:class:`Pending`) and the acting side of the estimator's batch schedule (:class:`BatchWait`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from .. import active
from ..estimator import Parameter, UpdateSchedule
from ..framework import EXPLORATION
from ..limits import INT32_MAX, MAX_SECONDS
from .rules import GRACE

# The learner's parameters that may change while it runs: the node declares them (irldc_ros.learner),
# :class:`Settings` holds their values.
PARAMETERS = (
    Parameter("exploration", "probabilistic", "how actions are chosen from the policy (ALGORITHM.md §6)",
              choices=EXPLORATION),
    Parameter("ask_threshold", active.ASK_THRESHOLD,
              "bits; exploration active only (budget mode): ask for a critique only where its expected information "
              "reaches this (irldc_core.active.worth_asking), elsewhere act on at once, uncritiqued; 0 asks at "
              "every decision", 0.0, 16.0),
    Parameter("critique_window", 2.0, "seconds to wait for a critique after each decision", 0.0, MAX_SECONDS),
    Parameter("advance_on_critique", True, "end the critique window as soon as the critique arrives"),
    Parameter("critique_grace", GRACE,
              "seconds after a decision's window closed that a critique naming its step is still taken (a person's "
              "answer begun just before the next decision appeared; irldc_core.teaching); the decision's record "
              "waits that long", 0.0, MAX_SECONDS),
    Parameter("step_period", 0.5, "minimum seconds between the starts of two decisions", 0.0, MAX_SECONDS),
    Parameter("policy_timeout", 5.0,
              "seconds to wait for a fresh policy on entering learn mode (or after a batch, sync_batch) before "
              "acting on the last one", 0.0, 600.0),
    Parameter("sync_batch", 0,
              "after every this many of its own steps in learn mode (one of them critiqued), wait for the "
              "estimator's next irldc/policy, at most policy_timeout, before deciding again: ALGORITHM.md §6's "
              "loop, each batch acted on the fit of the batches before it. Set it to the estimator's batch "
              "(batch_mode: steps) when a simulated teacher answers faster than the estimator fits; 0 never waits "
              "(a robot taught by a person acts on the latest policy)", 0, 100000),
)

# Those read once, at start (the node declares them read-only).
STARTUP_PARAMETERS = (
    Parameter("wait_for_estimator", True,
              "hold irldc/experience records, and refuse demonstrations, until the estimator (the node publishing "
              "irldc/policy) reads irldc/experience: a record sent before it is matched is lost to it (DDS drops "
              "it), even when a teacher or recorder already reads. false: send once any reader is matched (no "
              "estimator in the graph, e.g. recording for an offline re-estimate)"),
    Parameter("episode_length", 50, "steps before an episode restarts", 1, 100000),
    Parameter("seed", -1, "random seed; -1 for a fresh one", -1, INT32_MAX),
    Parameter("first_step", 0, "step id of the first record at least (steps strictly increase; the estimator's "
              "session may ask for a later one: irldc/session next_step)", 0, INT32_MAX),
    Parameter("tick", 0.01, "seconds between polls of the body and the critique window", 0.001, 1.0),
    Parameter("respawn_service", "",
              "epuck: std_srvs/Trigger that puts the robot on a start state at each episode start (the "
              "simulator's sim/respawn); empty: episodes start where the robot stands"),
)


@dataclass
class Settings:
    """The values of :data:`PARAMETERS` now, and the episode length."""
    exploration: str = PARAMETERS[0].default
    ask_threshold: float = PARAMETERS[1].default
    critique_window: float = PARAMETERS[2].default
    advance_on_critique: bool = PARAMETERS[3].default
    critique_grace: float = PARAMETERS[4].default
    step_period: float = PARAMETERS[5].default
    policy_timeout: float = PARAMETERS[6].default
    sync_batch: int = PARAMETERS[7].default
    episode_length: int = STARTUP_PARAMETERS[1].default


class Pending:
    """The decision or demonstration being executed (its critique is in the loop's windows)."""

    def __init__(self, step, state, action, source, started):
        self.step, self.state, self.action, self.source = step, state, action, source
        self.started = started
        self.next_state: Optional[int] = None


class BatchWait:
    """``sync_batch``: the estimator's batch schedule (:class:`irldc_core.estimator.UpdateSchedule`,
    ``steps``) counted on the acting side, and the wait for the policy that follows a batch.

    A batch with no critique changes none of the fit's data, so it is not fitted and nothing is waited
    for. The wait ends at the first policy received after the batch's last record was sent; a restart's
    late second policy may end the next batch's wait early, and the batch after that waits again, so the
    learner is at most one batch ahead of the estimator and back in step one batch later.
    """

    def __init__(self):
        self.schedule, self.critiqued = None, False
        self.policies, self.since = 0, None        # policies received when the wait began; its start time

    def step(self, critiqued, size, policies, now):
        """Count one own step; True when it ends a batch that waits for the estimator's policy."""
        if size <= 0:
            return False
        if self.schedule is None or self.schedule.batch != size:
            self.schedule = UpdateSchedule("steps", size)
        self.critiqued = self.critiqued or critiqued
        if not self.schedule.add(True, critiqued):
            return False
        wait, self.critiqued = self.critiqued, False
        self.schedule.reset()
        if wait:
            self.policies, self.since = policies, now
        return wait

    def waiting(self, policies):
        if self.since is not None and policies > self.policies:
            self.since = None
        return self.since is not None


