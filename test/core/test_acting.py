"""The learner's acting loop and its experience stream (irldc_core.teaching.acting, .stream) on an
injected clock: every rule of a step, no DDS, no sleeping. The learner node is their adapter; what
needs the graph (matching, back-pressure, the estimator's session over DDS) is tested in test/ros."""

import numpy as np
import pytest

from irldc_core import GridWorld, load_domain
from irldc_core.estimator import DEMONSTRATION, LEARN, OWN, Experience, ModeChange
from irldc_core.limits import INT32_MAX
from irldc_core.teaching.acting import ActingLoop
from irldc_core.teaching.settings import Settings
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
    s = Settings(**{"critique_window": 5.0, "step_period": 0.0, **settings})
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
    lp.on_teacher_action(1, now=0.0)
    lp.on_policy(UNIFORM, now=0.0, fitted_through=-1)                 # the estimator's opening policy
    lp.on_mode(LEARN, now=0.5)
    records = said(lp, "record")
    assert [type(r) for r in records] == [Experience, ModeChange]     # the change is in the stream
    change = records[-1].step
    lp.tick(1.0)
    assert not said(lp, "decision")                                   # no policy yet: waiting, said once
    lp.on_status(next_step=change + 1, fitted_through=change, now=1.2)
    lp.tick(1.3)
    assert not said(lp, "decision")                                   # it fitted there: its policy is due
    lp.on_policy(UNIFORM, now=1.5, fitted_through=change)
    lp.tick(1.6)
    assert len(said(lp, "decision")) == 1                             # the stamped policy ends the wait


def test_entering_learn_mode_with_nothing_new_to_fit_acts_on_the_policy_held():
    lp = loop("pause")
    lp.on_policy(UNIFORM, now=0.0, fitted_through=-1)
    lp.on_mode(LEARN, now=1.0)
    (change,) = [r.step for r in said(lp, "record")]
    lp.tick(1.05)
    assert not said(lp, "decision")
    lp.on_status(next_step=change + 1, fitted_through=-1, now=1.1)    # taken, no update (no data to fit)
    lp.tick(1.2)
    assert len(said(lp, "decision")) == 1


def test_without_word_from_the_estimator_the_learner_keeps_waiting_and_says_for_what():
    lp = loop("pause")
    lp.on_policy(UNIFORM, now=0.0, fitted_through=-1)
    lp.on_mode(LEARN, now=1.0)
    (change,) = [p.step for k, p in lp.out if k == "record"]
    for t in range(2, 3600, 7):                                        # an hour: no timer acts on the old policy
        lp.tick(float(t))
    out = list(lp.out)
    assert not [p for k, p in out if k == "decision"]
    logs = [text for k, (level, text) in ((k, p) for k, p in out if k == "log")]
    assert logs[1:] == [f"waiting for the estimator (fit through step {change}): it has not said it took that step "
                    "(is reward_estimator running?)"]                  # once in the log ...
    waiting = events([p for k, p in out if k == "event"], "waiting")
    assert len(waiting) > 500 and f"fit through step {change}" in waiting[0]["words"]   # ... every 5 s to the teachers
    assert lp.counts["waits for the estimator"] == 1


def test_an_unstamped_policy_a_tools_is_acted_on_as_it_comes():
    lp = loop("pause")
    lp.on_policy(UNIFORM, now=0.0)
    lp.on_mode(LEARN, now=1.0)
    lp.tick(1.1)
    assert len(said(lp, "decision")) == 1


def test_a_critique_lands_on_its_decision_and_the_record_waits_for_its_window():
    lp = loop("learn", advance_on_critique=False)
    lp.on_policy(UNIFORM, now=0.0)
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


def test_follow_fits_acts_on_the_fit_of_every_record_sent_whatever_the_estimators_batch():
    lp = loop("learn", follow_fits=True, critique_window=1.0, critique_grace=0.0)
    lp.on_policy(UNIFORM, now=0.0, fitted_through=-1)
    lp.tick(0.0)
    (first, _, _), = said(lp, "decision")
    lp.on_critique(first, +1, now=0.1)
    assert [r.step for r in said(lp, "record")] == [first]
    for t in (0.2, 5.0, 50.0):
        lp.tick(t)
    assert not said(lp, "decision")                                   # the estimator has not said it took it
    lp.on_status(next_step=first + 1, fitted_through=-1, now=50.1)    # taken, not fitted (mid-batch)
    lp.tick(50.2)
    (second, _, _), = said(lp, "decision")
    lp.on_critique(second, -1, now=50.3)
    lp.on_status(next_step=second + 1, fitted_through=second, now=50.4)   # taken and fitted: a batch ended
    lp.tick(50.5)
    assert not said(lp, "decision")
    lp.on_policy(UNIFORM, now=50.6, fitted_through=first)             # a late policy of an older fit: still waiting
    lp.tick(50.7)
    assert not said(lp, "decision")
    lp.on_policy(UNIFORM, now=50.8, fitted_through=second)
    lp.tick(50.9)
    assert len(said(lp, "decision")) == 1


def test_the_round_trip_of_every_step_is_counted_not_said_and_a_longer_wait_is_said():
    lp = loop("learn", follow_fits=True, critique_window=0.0, critique_grace=0.0)
    lp.on_policy(UNIFORM, now=0.0, fitted_through=-1)
    lp.tick(0.0)                                                      # decision 0, its record out at once
    lp.tick(0.01)
    lp.on_status(next_step=1, fitted_through=-1, now=0.02)            # the estimator's word, 20 ms later
    lp.tick(0.03)
    assert lp.counts["waits for the estimator"] == 1 and lp.counts["decisions"] == 2
    assert not [p for k, p in lp.out if k == "log" or (k == "event" and p[0] == "waiting")]
    lp.tick(0.04)                                                     # decision 1's record out: waiting again
    lp.tick(0.6)                                                      # ... not taken for 0.56 s: said
    assert [p[1] for k, p in lp.out if k == "log"] == [
        "waiting for the estimator (fit through step 1): it has not said it took that step"]


def test_an_active_learner_waits_for_the_query_of_its_policys_fit_and_asks_by_the_estimators_information():
    n, k = WORLD.n_states, WORLD.n_actions
    lp = loop("learn", exploration="active", ask_threshold=0.5, critique_window=1.0, critique_grace=0.0)
    U = np.zeros((n, k))
    U[:, 3] = 1.0                                                     # U says: act 3
    info = np.zeros((n, k))                                           # I_w says: nothing worth asking
    lp.on_query(U, info, fitted_through=-1)
    lp.on_policy(UNIFORM, now=0.0, fitted_through=6)                  # a new fit: its query is on its way
    lp.on_status(next_step=7, fitted_through=6, now=0.0)
    lp.tick(0.0)
    assert not said(lp, "decision")
    lp.on_query(U, info, fitted_through=6)
    lp.tick(0.1)
    out = list(lp.out)
    lp.out.clear()
    (step, _, action), = [p for kind, p in out if kind == "decision"]
    assert action == 3 and [p for kind, p in out if kind == "request"] == [(step, False)]   # I_w 0 < 0.5: not asked
    info[:, 3] = 2.0
    lp.on_query(U, info, fitted_through=6)                            # the refresh after a critique
    lp.tick(1.3)
    assert [p[1] for kind, p in lp.out if kind == "request"] == [True]
    lp.tick(2.5)                                                      # its window closes
    lp.out.clear()
    lp.on_query(U, None, fitted_through=6)                            # an estimator that sends U only
    lp.tick(2.6)
    assert [p[1] for kind, p in lp.out if kind == "request"] == [True]  # asked: nothing is recovered or guessed
    assert any(k == "log" and "no information table" in p[1] for k, p in lp.out)


def test_an_active_learner_on_a_resumed_estimators_policy_acts_by_the_table_it_has_or_the_policy():
    """A policy whose fit the estimator did not make in its process (a resumed log's θ) gets no query."""
    lp = loop("learn", exploration="active", critique_window=0.0, critique_grace=0.0)
    lp.on_policy(UNIFORM, now=0.0, fitted_through=9)
    lp.on_status(next_step=10, fitted_through=9, now=0.0, fitted_here=False)
    lp.tick(0.0)
    assert len(said(lp, "decision")) == 1                             # by the policy: no query comes for it
    U = np.zeros((WORLD.n_states, WORLD.n_actions))
    U[:, 4] = 1.0
    lp.on_query(U, U, fitted_through=3)                               # an older table: the latest there is
    lp.tick(0.1)
    assert [a for _, _, a in said(lp, "decision")] == [4]


def test_shutdown_sends_the_records_still_in_their_grace():
    lp = loop("learn")
    lp.on_policy(UNIFORM, now=0.0)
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
