"""The Estimator (irldc_core.estimator): its schedule on hand-written streams, its restart from a log,
and the restarted fit that does not stick (ALGORITHM.md §5, §6)."""

import numpy as np
import pytest

from irldc_core import GridWorld, mlirldc
from irldc_core.estimator import (BAD, DEMONSTRATION, GOOD, NO_CRITIQUE, OWN, Estimator, Experience, ModeChange,
                                  StepOrderError, UpdateSchedule)
from irldc_core.likelihood import DEFAULT_RESTARTS, fit_table, restart_starts


@pytest.fixture(scope="module")
def world():
    return GridWorld()


def demo(step, s=0, a=3):
    return Experience(step, s, a, s + 1, NO_CRITIQUE, DEMONSTRATION)


def own(step, critique=GOOD, s=5, a=1):
    return Experience(step, s, a, s, critique, OWN)


def reasons(updates):
    return [u.reason for u in updates if u is not None]


def test_a_batch_of_learner_steps_updates_once_demonstrations_do_not_count(world):
    est = Estimator(world.mdp, {"batch": 3})
    out = [est.add(demo(i)) for i in range(5)]                     # demonstrations: no batch
    out += [est.add(own(5 + i)) for i in range(3)]                  # the third learner step completes it
    assert reasons(out) == ["batch of 3 steps"]
    assert est.updates == 1 and est.updated_at == 8


def test_in_critiques_mode_only_critiqued_steps_count(world):
    est = Estimator(world.mdp, {"batch": 2, "batch_mode": "critiques"})
    out = [est.add(own(0, NO_CRITIQUE)), est.add(own(1, NO_CRITIQUE)), est.add(own(2, BAD)), est.add(own(3, GOOD))]
    assert [u is not None for u in out] == [False, False, False, True]


def test_the_learn_mode_change_fits_on_every_demonstration_before_it(world):
    est = Estimator(world.mdp, {"batch": 10})
    for i in range(4):
        assert est.add(demo(i, s=i)) is None
    update = est.mode(ModeChange(4, "learn"))
    assert update.reason == "mode learn" and update.records == 4
    pairs, critiques = est.data()
    assert len(pairs) == 4 and len(critiques) == 0
    assert est.mode(ModeChange(5, "pause")) is None                # pause and demonstrate ask for nothing


def test_a_mode_change_or_request_with_nothing_new_fits_nothing(world):
    est = Estimator(world.mdp, {"batch": 2})
    est.add(demo(0))
    assert est.mode(ModeChange(1, "learn")) is not None
    assert est.mode(ModeChange(2, "satisfied")) is None            # the same data: θ is their fit already
    assert est.update("service request") is None
    # a batch of steps without critiques adds nothing to D_L (§6): no fit
    assert est.add(own(3, NO_CRITIQUE)) is None and est.add(own(4, NO_CRITIQUE)) is None
    assert est.updates == 1


def test_an_explicit_request_fits_what_is_new(world):
    est = Estimator(world.mdp, {"batch": 100})
    est.add(demo(0))
    est.add(own(1, BAD))
    update = est.update("service request")
    assert update is not None and update.records == 2 and est.updates == 1


def test_steps_strictly_increase_and_a_mode_change_takes_a_step(world):
    est = Estimator(world.mdp)
    est.add(demo(3))
    est.mode(ModeChange(4, "learn"))
    for step in (4, 2):
        with pytest.raises(StepOrderError, match="not after the last recorded step 4"):
            est.add(own(step))
    assert est.next_step == 5


def test_a_session_after_a_reset_begins_where_the_old_one_ended(world):
    est = Estimator(world.mdp, first_step=5)
    assert est.next_step == 5
    with pytest.raises(StepOrderError, match="not after the last recorded step 4"):
        est.add(demo(4))
    est.add(demo(5))
    assert est.next_step == 6 and est.counts["records"] == 1


def test_counts_follow_the_records(world):
    est = Estimator(world.mdp, {"batch": 100})
    for e in (demo(0), own(1, GOOD), own(2, BAD), own(3, NO_CRITIQUE)):
        est.add(e)
    assert est.counts == {"records": 4, "demonstrations": 1, "learner steps": 3, "critiques": 2,
                          "critiques good": 1, "critiques bad": 1}


def stream():
    events = [demo(i, s=i % 90) for i in range(6)] + [ModeChange(6, "learn")]
    events += [own(7 + i, GOOD if i % 3 else BAD, s=(11 * i) % 90, a=i % 5) for i in range(9)]
    return events


def live(world, events, params):
    est = Estimator(world.mdp, params)
    log_updates = []
    for ev in events:
        u = est.mode(ev) if isinstance(ev, ModeChange) else est.add(ev)
        if u is not None:
            log_updates.append((u.records, est.theta.tolist()))
    return est, log_updates


def test_a_restart_from_the_log_continues_exactly_where_the_live_estimator_was(world):
    params = {"batch": 4}
    events = stream()
    full, updates = live(world, events, params)
    # the estimator died after the last update line: rebuilt from the log, it owes nothing
    again = Estimator(world.mdp, params)
    again.restore(events, updates)
    assert again.catch_up() is None
    np.testing.assert_array_equal(again.theta, full.theta)
    assert (again.updates, again.next_step, again.counts) == (full.updates, full.next_step, full.counts)


def test_a_restored_estimator_asked_to_update_with_nothing_new_fits_nothing(world):
    """θ is the log's, already the fit of its data: a request (irldc/update_reward after a restart) keeps it
    and logs no update line, as the live estimator that wrote the log would have."""
    params = {"batch": 4}
    events = stream()[:-1]                      # ends with a batch's update
    full, updates = live(world, events, params)
    again = Estimator(world.mdp, params)
    again.restore(events, updates)
    assert again.update("service request") is None and full.update("service request") is None
    np.testing.assert_array_equal(again.theta, full.theta)
    assert again.updates == full.updates


@pytest.mark.parametrize("cut", [8, 11, 14])
def test_an_estimator_restored_mid_session_fits_on_as_one_that_never_stopped(world, cut):
    """A crash after ``cut`` events: rebuilt from the log's prefix, then fed the rest, it makes the same
    updates, each θ within the optimiser's tolerance of the uninterrupted estimator's: its first planning
    solve starts cold, where the live one starts from the last fit's solution (seen here: 7e-10 with ε
    known; 7e-7 with ε estimated, whose slip mixture leaves the objective flatter near its optimum)."""
    params = {"batch": 2}
    events = stream()
    full, updates = live(world, events, params)
    _, prefix_updates = live(world, events[:cut], params)
    again = Estimator(world.mdp, params)
    again.restore(events[:cut], prefix_updates)
    later = []
    owed = again.catch_up()
    if owed is not None:
        later.append((owed.records, again.theta.tolist()))
    for ev in events[cut:]:
        u = again.mode(ev) if isinstance(ev, ModeChange) else again.add(ev)
        if u is not None:
            later.append((u.records, again.theta.tolist()))
    expected = updates[len(prefix_updates):]
    assert len(expected) >= 1 and [r for r, _ in later] == [r for r, _ in expected]
    for (_, got), (_, want) in zip(later, expected):
        np.testing.assert_allclose(got, want, rtol=0, atol=2e-6)
    assert again.updates == full.updates


def test_a_restart_owes_the_update_a_crash_skipped(world):
    params = {"batch": 4}
    events = stream()
    full, updates = live(world, events, params)
    # the crash came between the last record and its update line
    again = Estimator(world.mdp, params)
    again.restore(events, updates[:-1])
    owed = again.catch_up()
    assert owed is not None and owed.reason == "catch-up after restart"
    assert owed.records == full.counts["records"] and again.updates == len(updates)


def test_a_restart_skips_events_out_of_order_and_says_so(world):
    est = Estimator(world.mdp)
    problems = est.restore([demo(0), demo(5), demo(3), demo(6)])
    assert len(problems) == 1 and "step 3" in problems[0]
    assert est.counts["records"] == 3


def test_the_same_stream_gives_the_same_theta_bit_for_bit(world):
    a, _ = live(world, stream(), {"batch": 3, "seed": 7})
    b, _ = live(world, stream(), {"batch": 3, "seed": 7})
    np.testing.assert_array_equal(a.theta, b.theta)


def test_the_warm_answer_comes_first_and_changes_nothing(world):
    """``on_warm_fit`` sees each update's warm-start optimum before the restarts run; the updates'
    θ are those of an estimator without it, bit for bit, and where a restart won the warm answer
    differs from the update's θ."""
    seen = []
    with_hook = Estimator(world.mdp, {"batch": 3, "seed": 7, "restart": "always"},
                          on_warm_fit=lambda u: seen.append((u.reason, u.records, u.fit.theta.copy(), u.fit.starts)))
    finals = []
    for ev in stream():
        u = with_hook.mode(ev) if isinstance(ev, ModeChange) else with_hook.add(ev)
        if u is not None:
            finals.append((u.reason, u.records, u.fit))
    plain, _ = live(world, stream(), {"batch": 3, "seed": 7, "restart": "always"})
    np.testing.assert_array_equal(with_hook.theta, plain.theta)
    assert [(r, n) for r, n, *_ in seen] == [(r, n) for r, n, _ in finals] and len(seen) == with_hook.updates
    assert all(starts == 1 for *_, starts in seen)                     # the warm start alone, not yet the restarts
    for (_, _, warm, _), (_, _, fit) in zip(seen, finals):
        assert (fit.best_start == 0) == np.array_equal(warm, fit.theta)
    # no restarts, no early answer: the warm fit is the update
    quiet = Estimator(world.mdp, {"batch": 3, "restarts": 0}, on_warm_fit=seen.append)
    before = len(seen)
    for ev in stream():
        quiet.mode(ev) if isinstance(ev, ModeChange) else quiet.add(ev)
    assert quiet.updates > 0 and len(seen) == before


def test_the_schedule_counts_only_learner_steps():
    s = UpdateSchedule("steps", 2)
    assert not s.add(own=False, critiqued=False) and not s.add(own=True, critiqued=False)
    assert s.add(own=True, critiqued=True)
    with pytest.raises(ValueError, match="batch_mode"):
        UpdateSchedule("episodes", 2)


# ---------------------------------------------------------------- the restarted fit (likelihood.fit_table)
def test_random_starts_are_a_function_of_the_seed_and_the_data():
    C = np.arange(10.0).reshape(5, 2)
    np.testing.assert_array_equal(restart_starts(C, 3, 2, 0), restart_starts(C.copy(), 3, 2, 0))
    assert not np.array_equal(restart_starts(C, 3, 2, 0), restart_starts(C, 3, 2, 1))
    assert not np.array_equal(restart_starts(C, 3, 2, 0), restart_starts(C + 1, 3, 2, 0))


def test_the_fit_keeps_the_best_start_and_never_a_worse_one(world):
    rng = np.random.default_rng(0)
    C = np.zeros((world.mdp.n_states, world.mdp.n_actions))
    C[rng.integers(100, size=40), rng.integers(5, size=40)] += 1.0
    plain = fit_table(world.mdp, C, 5.0, np.full(5, 0.5), restarts=0)
    best = fit_table(world.mdp, C, 5.0, np.full(5, 0.5), restarts=3)
    assert best.starts == 4 and plain.starts == 1
    assert best.objective >= plain.objective - 1e-9


def test_a_grid_fit_that_sticks_warm_started_is_freed_by_the_default(world):
    """A5 data where the plain warm-started fit of the paper's weighting stays at a poor optimum (found with
    `irldc-experiment compare-a5 --seed 515151`, repetition 6: 0.205 after 150 critiques). The restarts
    free it, and so does the default learner (restarts and the demonstration weight of ¼)."""
    from irldc_core.experiments.grid import GridTask, demo_seed, grid_context, interaction_seed
    from irldc_core.framework import IRLDCLearner, run_teaching
    from irldc_core.teachers import SimulatedTeacher, demonstrations
    ctx = grid_context("grid_10x10")
    task = GridTask("compare-a5", "IRLDC", "irldc", "A5", 100, 0.6, 6, 515151, (0,), ())
    demos = demonstrations(ctx.world, ctx.optimal, 100, 0.6, np.random.default_rng(demo_seed(task))).pairs
    scores = {}
    # "plain" and "restarted" are the learner of that run, told ε = 0 (since issue 28 the default estimates ε,
    # and its slip mixture frees the plain fit too)
    for name, options in (("plain", dict(restarts=0, demo_weight=1.0, epsilon_mode="known")),
                          ("restarted", dict(restarts=1, demo_weight=1.0, epsilon_mode="known")), ("default", {})):
        teacher_seq, loop_seq, _ = interaction_seed(task).spawn(3)
        run = run_teaching(ctx.world, IRLDCLearner(ctx.world.mdp, **options),
                           SimulatedTeacher(ctx.optimal, 0.0, rng=np.random.default_rng(teacher_seq)), demos,
                           budget=150, batch=10, scorer=ctx.scorer, rng=np.random.default_rng(loop_seq))
        scores[name] = run.records[-1].score
    assert scores["plain"] < 0.5 < 0.98 <= min(scores["restarted"], scores["default"]), scores


def test_mlirldc_defaults_to_the_restarted_fit(world):
    rng = np.random.default_rng(2)
    demos = np.column_stack([rng.integers(100, size=30), rng.integers(5, size=30)])
    crit = np.column_stack([demos[:10], rng.choice([-1, 1], size=10)])
    fit = mlirldc(world.mdp, demos, crit, 5.0, 0.0)
    assert fit.starts == 1 + DEFAULT_RESTARTS


def test_the_arena_a_run_that_stuck_at_0_07_reaches_teacher_level():
    """``teach_in_a`` seed 2 of test/epuck_study (20 demonstration steps at 60 %, critiques on A's §7 model):
    the plain warm-started fit of the paper's weighting ended at θ ≈ 0, a normalised 0.067, after 150
    critiques; restarted, and with the default learner, the teacher is satisfied."""
    from irldc_core.experiments.epuck import (BATCH, BETA, DEMO_OPTIMALITY, DEMO_STEPS, SATISFIED_AT, ModelEnv,
                                              mdp_context)
    from irldc_core.framework import IRLDCLearner, run_teaching
    from irldc_core.teachers import SimulatedTeacher, demonstrations
    A, _ = mdp_context()
    scores = {}
    # "plain" and "restarted" are the learner of that run, told ε = 0 (since issue 28 the default estimates ε,
    # and its slip mixture frees the plain fit too)
    for name, options in (("plain", dict(restarts=0, demo_weight=1.0, epsilon_mode="known")),
                          ("restarted", dict(restarts=1, demo_weight=1.0, epsilon_mode="known")), ("default", {})):
        rng = np.random.default_rng(2)
        env = ModelEnv(A.world, A.mdp)
        demos = demonstrations(env, A.optimal, DEMO_STEPS, DEMO_OPTIMALITY, rng).pairs
        run = run_teaching(env, IRLDCLearner(A.mdp, beta=BETA, **options), SimulatedTeacher(A.optimal, rng=rng),
                           demos, budget=150, batch=BATCH, satisfied_at=SATISFIED_AT, scorer=A.scorer, rng=rng)
        scores[name] = (run.records[-1].score, run.satisfied)
    assert scores["plain"][0] < 0.5, scores
    assert all(scores[n][1] and scores[n][0] >= SATISFIED_AT for n in ("restarted", "default")), scores


# ---------------------------------------------------------------- restarts only where the warm fit contradicts a critique
def test_contradiction_is_the_share_of_critiques_against_the_optimal_actions_ties_included():
    from irldc_core.feedback import contradiction
    from irldc_core.planning import optimal_action_sets
    Q = optimal_action_sets(np.array([[1.0, 0.0, 1.0], [0.0, 2.0, 0.5]]))
    assert contradiction(Q, np.zeros((0, 3))) == 0.0
    assert contradiction(Q, [[0, 0, 1], [0, 2, 1], [1, 1, 1], [0, 1, -1], [1, 2, -1]]) == 0.0   # 0 and 2 tie at s=0
    assert contradiction(Q, [[1, 1, 1], [0, 1, 1]]) == 0.5     # a "good" to an action that is not optimal
    assert contradiction(Q, [[0, 2, -1], [1, 0, -1], [1, 2, -1], [1, 1, 1]]) == 0.25   # a "bad" to an optimal one


def test_restarts_run_only_when_the_warm_optimum_contradicts_more_than_a_tenth_of_the_critiques(world):
    from irldc_core.teachers import optimal_actions
    optimal = optimal_actions(world.mdp, world.true_theta)
    states = np.arange(0, 100, 3)
    demos = np.column_stack([states, np.argmax(optimal[states], axis=1)])       # the teacher's own choices
    agree = np.column_stack([demos, np.ones(len(states), dtype=int)])             # and "good" to each of them
    theta0 = mlirldc(world.mdp, demos, agree, 5.0, 0.0, restarts=0).theta
    fit = mlirldc(world.mdp, demos, agree, 5.0, 0.0, theta0, restart="contradicted")
    assert fit.starts == 1   # the warm optimum agrees with every critique: no restarts were run
    against = agree.copy()
    against[:, 2] = -1       # "bad" to every optimal action: the warm optimum (if it keeps them) contradicts
    both = [mlirldc(world.mdp, demos, against, 5.0, 0.0, theta0, restart=r, seed=4) for r in ("contradicted", "always")]
    assert both[0].starts == both[1].starts == 1 + DEFAULT_RESTARTS
    np.testing.assert_array_equal(both[0].theta, both[1].theta)          # then the very same fit as "always"
    # whatever the teacher's error (since issue 28 the limit is the margin alone) ...
    assert mlirldc(world.mdp, demos, against, 5.0, 0.3, theta0, restart="contradicted").starts == 1 + DEFAULT_RESTARTS
    # ... but one contradicted critique alone, what one slip looks like, restarts nothing
    assert mlirldc(world.mdp, demos, against[:1], 5.0, 0.0, theta0, restart="contradicted").starts == 1
    from irldc_core.feedback import should_restart
    assert should_restart(0.2, 10) and not should_restart(0.1, 10) and not should_restart(1.0, 1)
    with pytest.raises(ValueError, match="restart"):
        mlirldc(world.mdp, demos, agree, 5.0, 0.0, restart="sometimes")


# ---------------------------------------------------------------- the demonstration weight
def test_the_estimator_weighs_every_demonstration_and_fits_as_mlirldc_with_those_weights(world):
    """A demonstration weighs ``demo_weight`` wherever it comes in the stream (also after learning
    began), a critiqued step 1; uncritiqued steps are no pairs (§6). The fit is MLIRLDC's."""
    from irldc_core.feedback import DEMO_WEIGHT, pair_weights
    est = Estimator(world.mdp, {"batch": 100, "restarts": 0})
    events = [demo(0, s=1), demo(1, s=2), ModeChange(2, "learn"), own(3, GOOD, s=2, a=3), own(4, NO_CRITIQUE),
              own(5, BAD, s=7, a=0), ModeChange(6, "demonstrate"), demo(7, s=12, a=1)]
    thetas = []
    for ev in events:
        (est.mode if isinstance(ev, ModeChange) else est.add)(ev)
        thetas.append(est.theta.copy())
    np.testing.assert_array_equal(est.pair_weights(), [DEMO_WEIGHT, DEMO_WEIGHT, 1.0, 1.0, DEMO_WEIGHT])
    est.update()
    pairs, critiques = est.data()
    assert len(pairs) == 5 and len(critiques) == 2 and est.updates == 2       # at "learn", and now
    expected = mlirldc(world.mdp, pairs, critiques, 5.0, "estimate", thetas[-1], restarts=0,   # ε estimated
                       weights=pair_weights([True, True, False, False, True]), own=[False, False, True, True, False])
    np.testing.assert_allclose(est.theta, expected.theta, atol=1e-6)          # the estimator's planning warm-starts
    unweighted = mlirldc(world.mdp, pairs, critiques, 5.0, 0.0, thetas[-1], restarts=0)
    assert not np.allclose(est.theta, unweighted.theta)
    paper = Estimator(world.mdp, {"demo_weight": 1.0})
    for ev in events:
        (paper.mode if isinstance(ev, ModeChange) else paper.add)(ev)
    np.testing.assert_array_equal(paper.pair_weights(), np.ones(5))


def test_a_parameter_value_is_checked_by_its_kind_and_range():
    from irldc_core.estimator import parameter
    assert parameter("demo_weight").problem(1) is None and parameter("demo_weight").problem(0.25) is None
    assert parameter("demo_weight").problem(True) == "expected a number in 0.001..1000, got True"
    assert parameter("demo_weight").problem(float("nan")).startswith("expected a number")
    assert parameter("batch").problem(1.5) == "expected an integer in 1..100000, got 1.5"
    assert parameter("batch_mode").problem("hours") == "expected one of steps, critiques, got 'hours'"


def test_a_step_far_beyond_the_next_one_is_refused_never_adopted():
    from irldc_core.estimator import MAX_STEP_GAP, StepOrderError
    est = Estimator(GridWorld().mdp)
    est.add(Experience(0, 0, 3, 1, 0, 0))
    with pytest.raises(StepOrderError, match="beyond the session's next step 1"):
        est.add(Experience(2**31 - 8, 1, 3, 2, 0, 0))
    est.add(Experience(1 + MAX_STEP_GAP, 1, 3, 2, 0, 0))      # a gap the learner could still fill is a gap
    assert est.last_step == 1 + MAX_STEP_GAP
