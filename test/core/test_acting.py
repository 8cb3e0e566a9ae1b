"""The learner's acting loop and its experience stream (irldc_core.teaching.acting, .stream) on an
injected clock: every rule of a step, no DDS, no sleeping. The learner node is their adapter; what
needs the graph (matching, back-pressure, the estimator's session over DDS) is tested in test/ros."""

import numpy as np
import pytest

from irldc_core import GridWorld, load_domain
from irldc_core.estimator import DEMONSTRATION, LEARN, OWN, Experience, ModeChange
from irldc_core.limits import INT32_MAX
from irldc_core.teaching.acting import ActingLoop
from irldc_core.teaching.settings import BatchWait, Settings
from irldc_core.teaching.stream import RecordStream
from irldc_ros.bodies import GridBody

WORLD = GridWorld(load_domain("grid_10x10"))
UNIFORM = np.full((WORLD.n_states, WORLD.n_actions), 1.0 / WORLD.n_actions)


class SlowBody(GridBody):
    """The grid body, with each action taking ``duration`` seconds of the test's clock (an e-puck's move)."""

    def __init__(self, world, clock, duration, rng=0):
        super().__init__(world, rng)
        self.clock, self.duration, self.since = clock, duration, None

    def execute(self, action):
        super().execute(action)
        self.since = self.clock[0]

    def poll(self):
        if self.since is None or self.clock[0] - self.since < self.duration:
            return None
        self.since = None
        return super().poll()


def loop(mode="demonstrate", body=None, **settings):
    s = Settings(**{"critique_window": 5.0, "step_period": 0.0, "policy_timeout": 2.0, **settings})
    return ActingLoop(WORLD, body or GridBody(WORLD, 0), np.random.default_rng(0), mode=mode, settings=s)


def said(lp, kind):
    out = [payload for k, payload in lp.out if k == kind]
    lp.out.clear()
    return out


def events(payloads, kind):
    return [fields for k, fields in payloads if k == kind]


def test_a_demonstration_is_executed_and_recorded_at_once():
    lp = loop()
    lp.out.clear()
    assert lp.on_teacher_action(2, now=0.0) is None
    records = said(lp, "record")
    assert len(records) == 1 and isinstance(records[0], Experience)
    assert records[0].source == DEMONSTRATION and records[0].action == 2 and records[0].step == 0


@pytest.mark.parametrize("mode,reason", [("learn", "wrong_mode"), ("pause", "wrong_mode")])
def test_an_action_outside_demonstrate_mode_is_refused_with_words_and_no_record(mode, reason):
    lp = loop(mode)
    lp.out.clear()
    assert lp.on_teacher_action(1, now=0.0) == reason
    out = list(lp.out)
    assert not [p for k, p in out if k == "record"]
    verdict = events([p for k, p in out if k == "event"], "verdict")[0]
    assert verdict["reason"] == reason and "press 1" in verdict["words"]


def test_an_action_while_the_last_one_runs_is_refused_as_busy_and_the_estimator_not_reading_too():
    clock = [0.0]
    lp = loop(body=SlowBody(WORLD, clock, 1.0))
    assert lp.on_teacher_action(1, now=0.0) is None
    assert lp.on_teacher_action(1, now=0.5) == "busy"
    clock[0] = 1.0
    lp.tick(1.0)
    lp.ready = lambda: False
    assert lp.on_teacher_action(1, now=1.1) == "no_estimator"
    assert [r.step for r in said(lp, "record")] == [0]


def test_learn_mode_waits_for_the_policy_of_the_demonstrations_then_decides():
    lp = loop("demonstrate")
    lp.on_mode(LEARN, now=0.0)
    assert [type(r) for r in said(lp, "record")] == [ModeChange]     # the change is in the stream
    lp.tick(1.0)
    assert not said(lp, "decision")                                   # no policy yet: waiting, said once
    lp.on_policy(UNIFORM, now=1.5)
    lp.tick(1.6)
    assert len(said(lp, "decision")) == 1                             # the fresh policy ends the wait


def test_without_a_fresh_policy_the_learner_acts_on_the_last_one_after_policy_timeout():
    lp = loop("pause")
    lp.on_policy(UNIFORM, now=0.0)
    lp.on_mode(LEARN, now=1.0)
    lp.tick(2.9)
    assert not said(lp, "decision")
    lp.tick(3.1)
    assert len(said(lp, "decision")) == 1


def test_a_critique_lands_on_its_decision_and_the_record_waits_for_its_window():
    lp = loop("learn", advance_on_critique=False)
    lp.on_policy(UNIFORM, now=0.0)
    lp.awaiting_policy_since = None
    lp.tick(0.0)
    (step, _, _), = said(lp, "decision")
    assert lp.on_critique(step, +1, now=1.0).accepted
    assert lp.on_critique(step, -1, now=1.5).reason == "duplicate"
    lp.tick(4.9)
    assert not said(lp, "record")                                     # its window is still open
    lp.tick(5.0)
    records = said(lp, "record")
    assert [(r.step, r.critique, r.source) for r in records] == [(step, 1, OWN)]


def test_an_uncritiqued_decision_leaves_after_its_grace_and_a_late_answer_is_refused():
    lp = loop("learn", critique_grace=1.0)
    lp.on_policy(UNIFORM, now=0.0)
    lp.awaiting_policy_since = None
    lp.tick(0.0)
    (step, _, _), = said(lp, "decision")
    lp.tick(5.0)                                                      # its window closes: the action ends
    lp.tick(5.01)                                                     # the next decision appears ...
    assert len(said(lp, "decision")) == 1
    assert lp.on_critique(step, +1, now=5.4).accepted                 # ... and the grace still credits step
    lp.tick(6.0)
    assert [(r.step, r.critique) for r in said(lp, "record")] == [(step, 1)]
    assert lp.on_critique(step + 1, -1, now=11.5).reason == "late"    # past window + grace


def test_records_leave_in_step_order_and_the_mode_change_after_the_decision_in_flight():
    lp = loop("learn")
    lp.on_policy(UNIFORM, now=0.0)
    lp.awaiting_policy_since = None
    lp.tick(0.0)
    (step, _, _), = said(lp, "decision")
    lp.on_mode("pause", now=1.0)             # the window still open takes the critique in flight
    assert lp.on_critique(step, -1, now=1.2).accepted
    lp.tick(1.3)
    records = said(lp, "record")
    assert [(type(r), r.step) for r in records] == [(Experience, step), (ModeChange, step + 1)]
    assert records[0].critique == -1
    assert lp.on_critique(step, +1, now=2.0).reason in ("duplicate", "wrong_mode")


def test_a_critique_out_of_learn_mode_is_refused_for_the_mode():
    lp = loop("demonstrate")
    v = lp.on_critique(-1, +1, now=0.0)
    assert v.reason == "wrong_mode"
    assert "press 2" in events([p for k, p in lp.out if k == "event"], "verdict")[-1]["words"]


def test_the_last_int32_step_is_used_then_everything_is_refused_without_overflow():
    lp = ActingLoop(WORLD, GridBody(WORLD, 0), np.random.default_rng(0), mode="demonstrate",
                    first_step=INT32_MAX, settings=Settings(step_period=0.0))
    assert lp.on_teacher_action(1, now=0.0) is None
    assert lp.on_teacher_action(1, now=1.0) == "no_steps"
    assert [r.step for r in said(lp, "record")] == [INT32_MAX]


def test_sync_batch_waits_after_a_critiqued_batch_for_the_next_policy():
    lp = loop("learn", sync_batch=2, critique_window=1.0, critique_grace=0.0, policy_timeout=30.0)
    lp.on_policy(UNIFORM, now=0.0)
    lp.awaiting_policy_since = None
    t = 0.0
    for _ in range(2):
        lp.tick(t)
        (step, _, _), = said(lp, "decision")
        lp.on_critique(step, +1, now=t + 0.1)
        t += 1.0
    for _ in range(5):
        lp.tick(t)
        t += 1.0
    assert not said(lp, "decision") and lp.counts["batch waits"] == 1
    lp.on_policy(UNIFORM, now=t)
    lp.tick(t)
    assert len(said(lp, "decision")) == 1


def test_the_wait_ends_at_a_policy_newer_than_the_batch_and_a_late_one_costs_one_batch_at_most():
    sync = BatchWait()
    assert not any(sync.step(True, 3, policies=0, now=0.0) for _ in range(2))
    assert sync.step(True, 3, policies=0, now=1.0) and sync.waiting(0)       # 3 steps: wait for policy 1
    assert not sync.waiting(1) and sync.since is None
    # A batch ends while a restart's second policy (2) of the last update is still on its way: that
    # policy ends the wait early ...
    assert [sync.step(True, 3, policies=1, now=2.0 + t) for t in range(3)] == [False, False, True]
    assert not sync.waiting(2)
    # ... and the next batch waits for one newer than its own end, though the update's came meanwhile.
    assert [sync.step(False, 3, policies=3, now=3.0), sync.step(True, 3, policies=3, now=3.1),
            sync.step(False, 3, policies=3, now=3.2)] == [False, False, True]
    assert sync.waiting(3) and not sync.waiting(4)
    assert not any(sync.step(False, 3, policies=4, now=4.0 + t) for t in range(3))   # nothing critiqued
    assert not sync.waiting(4)
    assert not sync.step(True, 0, policies=4, now=5.0)                               # sync_batch 0: off


def test_shutdown_sends_the_records_still_in_their_grace():
    lp = loop("learn")
    lp.on_policy(UNIFORM, now=0.0)
    lp.awaiting_policy_since = None
    lp.tick(0.0)
    lp.tick(5.0)                             # its window closed: the record waits in the grace
    assert not said(lp, "record")
    lp.shutdown(now=5.5)
    assert [k for k, _ in lp.out][:1] == ["stop"] and len(said(lp, "record")) == 1


def test_an_episode_restarts_after_episode_length_and_says_so():
    lp = loop(episode_length=3)
    for i in range(3):
        lp.on_teacher_action(1, now=float(i))
    assert len(events([p for k, p in lp.out if k == "event"], "episode")) == 1


# ------------------------------------------------------------ the stream
def test_the_stream_keeps_order_under_back_pressure():
    stream, published, refuse = RecordStream(), [], [False]
    for step in range(4):
        stream.send((step, 0, 1, 2, 0, 1))
    refuse[0] = True

    def publish(fields):
        if refuse[0] and fields[0] == 2:
            return False
        published.append(fields[0])
        return True
    assert not stream.flush(publish)
    assert published == [0, 1]
    refuse[0] = False
    assert stream.flush(publish) and published == [0, 1, 2, 3]


def test_an_estimator_that_lacks_records_gets_them_again_in_order_and_a_new_session_forgets_them():
    stream = RecordStream()
    for step in range(5):
        stream.send((step, 0, 1, 2, 0, 1))
    stream.flush(lambda f: True)
    assert stream.on_session("s1", 0, False, 5)[:2] == (5, True)          # first heard: nothing asked
    assert not stream.again
    next_step, recheck, lines = stream.on_session("s1", 2, False, 5)       # it lacks 2.. : sent again
    assert [r[0] for r in stream.again] == [2, 3, 4] and recheck and "lacks the records from step 2" in lines[0][1]
    assert stream.flush_again(lambda f: True) == 3
    assert stream.on_session("s2", 9, False, 5)[0] == 9 and not stream.sent   # another session: numbered on


def test_a_refreshed_session_ahead_of_the_learner_moves_it_on_and_asks_nothing():
    stream = RecordStream()
    assert stream.on_session("s", 3, False, 0)[0] == 3
    next_step, recheck, lines = stream.on_session("s", 40, True, 3)
    assert (next_step, recheck) == (40, False) and "continuing there" in lines[0][1]
    assert stream.on_session("s", 2, True, 40)[0] == 40                    # never back
