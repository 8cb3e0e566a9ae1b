"""The learner's run-time parameters (:data:`PARAMETERS`, their values :class:`Settings`) and the step being
executed (:class:`Pending`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from .. import active
from ..estimator import Parameter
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
    Parameter("follow_fits", False,
              "after every record in learn mode, decide only once the estimator's irldc/estimator_status says it "
              "took it and, if it fitted there, its policy of that fit (stamped) has come: ALGORITHM.md §6's loop, "
              "each batch acted on the fit of the batches before it, whatever the estimator's batch. For a "
              "simulated teacher that answers faster than the estimator fits; false: only entering learn mode "
              "(a robot taught by a person acts on the latest policy)"),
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
    follow_fits: bool = PARAMETERS[6].default
    episode_length: int = STARTUP_PARAMETERS[1].default


class Pending:
    """The decision or demonstration being executed (its critique is in the loop's windows)."""

    def __init__(self, step, state, action, source, started):
        self.step, self.state, self.action, self.source = step, state, action, source
        self.started = started
        self.next_state: Optional[int] = None
