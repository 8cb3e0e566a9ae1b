"""The estimator's side of the experience stream (irldc_core.teaching.intake) and its session
(irldc_core.teaching.sessions), as plain logic on an injected clock: no DDS, no timers.

The graph tests (test/ros/test_estimator_link.py) show the same rules between real processes; here
every boundary of them is checked at the exact time it falls.
"""

import json

import numpy as np
import pytest

from irldc_core import experience_log as xlog
from irldc_core.domains.registry import load_world
from irldc_core.estimator import PARAMETERS, Experience, ModeChange, StepOrderError
from irldc_core.teaching.intake import ASK_EVERY, RESUME_ASKS, Intake
from irldc_core.teaching.sessions import NODE_PARAMETERS, open_session, resume_refusal


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class Taker:
    """The estimator as the intake sees it: the steps taken, in order."""

    def __init__(self, first=0):
        self.next, self.taken, self.asks, self.lines = first, [], 0, []

    def check(self, step):
        if step < self.next:
            raise StepOrderError(f"step {step} is not after the last")

    def admit(self, e):
        self.taken.append(e.step)
        self.next = e.step + 1

    def ask(self):
        self.asks += 1


def record(step):
    return Experience(step, 0, 0, 0, 0, 0)


def intake(gap_wait=2.0, first=0):
    clock, est = Clock(), Taker(first)
    got = Intake(lambda: est.next, est.check, est.admit, est.ask, lambda level, text: est.lines.append((level, text)),
                 gap_wait, clock)
    got.start(resumed=False)
    return got, est, clock


def test_records_in_order_are_taken_at_once():
    got, est, _ = intake()
    for step in range(3):
        assert got.offer(record(step)) is None
    assert est.taken == [0, 1, 2] and est.asks == 0 and got.quiet


def test_a_gap_is_held_and_asked_for_then_filled_by_the_records_sent_again():
    got, est, clock = intake()
    got.offer(record(0))
    got.offer(record(3))                          # steps 1 and 2 missing
    assert est.taken == [0] and got.held_steps() == [3] and est.asks == 1 and not got.quiet
    assert "step 3 follows step 0" in est.lines[0][1] and "2 missing record(s)" in est.lines[0][1]
    clock.t += ASK_EVERY - 1e-3
    got.tick()
    assert est.asks == 1                          # not yet: asked every ASK_EVERY s
    clock.t += 2e-3
    got.tick()
    assert est.asks == 2
    got.offer(record(1), again=True)
    got.offer(record(2), again=True)
    assert est.taken == [0, 1, 2, 3] and got.quiet
    assert est.lines[-1] == ("info", "irldc/experience: the missing records came; the session's log has every step "
                                     "to 3")
    assert got.offer(record(2)) == "repeated"     # the live copy of one taken from the resend topic
    assert got.offer(record(2), again=True) == "repeated"


def test_a_gap_is_given_up_after_gap_wait_without_progress_and_the_next_gap_waits_on_its_own():
    got, est, clock = intake(gap_wait=2.0)
    got.offer(record(0))
    got.offer(record(3))
    got.offer(record(6))
    clock.t += 1.999
    got.tick()
    assert est.taken == [0]
    clock.t += 0.002
    got.tick()                                    # steps 1, 2 given up: 3 taken (the estimator counts them missed)
    assert est.taken == [0, 3] and got.held_steps() == [6] and not got.quiet
    clock.t += 2.001
    got.tick()
    assert est.taken == [0, 3, 6] and got.quiet


def test_progress_restarts_the_wait():
    got, est, clock = intake(gap_wait=2.0)
    got.offer(record(0))
    got.offer(record(4))
    clock.t += 1.5
    got.offer(record(1), again=True)              # progress at 1.5 s
    clock.t += 1.5                                # 3 s after the gap opened, 1.5 s after progress
    got.tick()
    assert est.taken == [0, 1] and got.held_steps() == [4]
    clock.t += 0.6
    got.tick()
    assert est.taken == [0, 1, 4]


def test_gap_wait_zero_takes_a_record_after_a_gap_at_once():
    got, est, _ = intake(gap_wait=0.0)
    got.offer(record(0))
    got.offer(record(5))
    assert est.taken == [0, 5] and est.asks == 0


def test_records_sent_again_are_refused_unless_asked_for_and_a_held_step_twice_is_an_error():
    got, est, _ = intake()
    got.offer(record(0))
    assert got.offer(record(1), again=True) == "repeated"       # nothing asked for in a new session
    got.offer(record(3))
    with pytest.raises(StepOrderError, match="held"):
        got.offer(record(3))
    with pytest.raises(StepOrderError):
        got.offer(record(0))                                     # before the session's next step


def test_a_resumed_session_asks_every_half_second_for_resume_asks_seconds_until_a_record_comes():
    clock, est = Clock(), Taker(first=10)
    got = Intake(lambda: est.next, est.check, est.admit, est.ask, lambda *a: None, 2.0, clock)
    got.start(resumed=True)
    assert not got.quiet
    while clock.t < 100.0 + RESUME_ASKS + 1:
        clock.t += 0.25
        got.tick()
    asks = est.asks
    assert asks == pytest.approx(RESUME_ASKS / ASK_EVERY, abs=1) and got.quiet     # it stops asking
    got2, est2, _ = Intake(lambda: est.next, est.check, est.admit, est.ask, lambda *a: None, 2.0, clock), None, None
    got2.start(resumed=True)
    got2.offer(record(10), again=True)             # the record at its next step: asking ends
    assert got2.quiet


def test_drain_takes_every_held_record_for_a_reset():
    got, est, _ = intake()
    got.offer(record(0))
    got.offer(record(2))
    got.offer(record(5))
    got.drain()
    assert est.taken == [0, 2, 5] and got.quiet


# ---------------------------------------------------------------- the session: its own log, resumed as fitted
@pytest.fixture(scope="module")
def grid():
    return load_world("grid_10x10")


def params(**over):
    return dict({p.name: p.default for p in PARAMETERS}, **over)


def new_header(world, estimator=None):
    """The header a node writes: its parameters are its own and the Estimator's (irldc_ros.reward_estimator)."""
    return {"domain": world.name, "domain_file": world.spec.source, "domain_sha256": world.spec.sha256,
            "parameters": dict({p.name: p.default for p in NODE_PARAMETERS}, **(estimator or params()))}


def test_a_session_is_new_then_resumed_with_its_own_parameters_and_records(grid, tmp_path):
    s = open_session(grid.mdp, params(batch=2), tmp_path, "/est", new_header(grid, params(batch=2)), resume=True)
    assert not s.resumed and s.header["id"] == s.log.path.stem and s.fitted_through == -1
    for step in range(3):
        update, missed, _ = s.take(Experience(step, step, 3, step + 1, 0, 0))
    s.take(ModeChange(3, "learn"))
    assert s.learner_mode == "learn" and s.est.updates >= 1 and s.fitted_through == 3
    theta = s.est.theta.copy()
    s.log.close()
    again = open_session(grid.mdp, params(batch=7), tmp_path, "/est", new_header(grid), resume=True)
    assert again.resumed and again.est.next_step == 4 and np.array_equal(again.est.theta, theta)
    assert any("batch 2 (this node: 7)" in text for _, text in again.lines)      # it keeps its own values
    update, missed, lines = again.take(Experience(9, 0, 3, 1, 0, 0))
    assert missed == 5 and again.missed == 5 and "5 record(s) never received" in lines[0][1]
    status = again.status()
    assert status["counts"]["records_missed"] == 5 and status["counts"]["next_step"] == 10
    assert json.loads(json.dumps(again.summary(grid.feature_names)))["next_step"] == 10
    again.log.close()
    other = open_session(grid.mdp, params(), tmp_path, "/other", new_header(grid), resume=True)
    assert not other.resumed                    # another node's log is never taken
    other.log.close()


def test_a_log_of_another_domain_or_a_bad_header_is_not_resumed(grid, tmp_path):
    header = dict(new_header(grid), domain_sha256="0" * 64)
    assert "another domain file" in resume_refusal(header, grid.spec.sha256)
    bad = dict(new_header(grid), parameters={"beta": -1.0})
    assert "parameters.beta" in resume_refusal(bad, grid.spec.sha256)
    log = xlog.ExperienceLog.create(tmp_path, dict(header, node="/est"))
    log.close()
    s = open_session(grid.mdp, params(), tmp_path, "/est", new_header(grid), resume=True)
    assert not s.resumed and any("another domain file" in text for _, text in s.lines)
    s.log.close()


def test_a_new_session_after_a_reset_numbers_on(grid, tmp_path):
    s = open_session(grid.mdp, params(), tmp_path, "/est", new_header(grid), resume=False, first_step=42)
    assert s.est.next_step == 42 and s.header["first_step"] == 42
    with pytest.raises(StepOrderError):
        s.est.check_step(41)
    s.log.close()
