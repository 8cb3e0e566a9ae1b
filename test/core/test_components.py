"""§7 transition estimates, §9 baselines, §11 teachers and demonstrations, §8 score."""

import numpy as np
import pytest

from irldc_core import GridWorld, Scorer, SimulatedTeacher, TabularMDP, run_teaching
from irldc_core.baselines import FilteringLearner, PolicyCombinationLearner, advise_policy, mlirl_extra_optimal
from irldc_core.teachers import demonstrations, optimal_actions
from irldc_core.transitions import estimate_transitions
from style_checks import best_one_feature_score


@pytest.fixture(scope="module")
def world():
    g = GridWorld()
    return g, Scorer(g.mdp, g.true_theta), optimal_actions(g.mdp, g.true_theta)


def test_transition_estimate_counts_plus_prior():
    T = estimate_transitions([[0, 0, 1], [0, 0, 1], [0, 0, 2]], 3, 2, alpha=1.0).toarray().reshape(3, 2, 3)
    np.testing.assert_allclose(T[0, 0], [1 / 4, 2 / 4, 1 / 4])    # prior self-loop weight α = 1
    np.testing.assert_allclose(T[1, 1], [0, 1, 0])                # unseen: the prior alone
    TabularMDP(T, np.eye(3), 0.9, np.ones(3) / 3)                 # a valid model


def test_transition_estimate_converges_to_the_true_model(world):
    g, _, _ = world
    rng = np.random.default_rng(0)
    trip = []
    for _ in range(20000):
        s, a = int(rng.integers(g.n_states)), int(rng.integers(5))
        trip.append((s, a, g.step(s, a, rng)))
    That = estimate_transitions(trip, g.n_states, 5, alpha=0.01, prior=g.next_cell)
    tv = 0.5 * np.abs(That.toarray() - g.mdp.P.toarray()).sum(axis=1)   # total variation per (s, a)
    assert tv.mean() < 0.06 and np.median(tv) < 0.06


def test_transition_estimate_rejects_bad_triplets():
    with pytest.raises(ValueError, match="row 0 has next_state 3"):
        estimate_transitions([[0, 0, 3]], 3, 2)


def test_teacher_critiques_follow_the_optimal_set(world):
    g, _, opt = world
    s = 0
    good, bad = np.flatnonzero(opt[s])[0], np.flatnonzero(~opt[s])[0]
    t = SimulatedTeacher(opt, 0.0)
    assert t.critique(s, good) == 1 and t.critique(s, bad) == -1
    assert SimulatedTeacher(opt, 0.0, negative_only=True).critique(s, good) is None
    assert SimulatedTeacher(opt, 0.0, p_critique=0.0).critique(s, bad) is None
    flips = [SimulatedTeacher(opt, 0.3, rng=i).critique(s, good) for i in range(400)]
    assert 0.2 < np.mean(np.array(flips) == -1) < 0.4


@pytest.mark.parametrize("model", ["habitual", "random"])
@pytest.mark.parametrize("o", [0.3, 0.6, 0.9])
def test_demonstrations_have_the_asked_optimality(world, model, o):
    g, _, opt = world
    d = demonstrations(g, opt, 100, o, np.random.default_rng(1), model=model)
    assert len(d.pairs) == 100
    assert abs(d.optimality - o) <= 0.15


def test_scores_of_teacher_and_random_are_the_baselines(world):
    g, scorer, _ = world
    assert scorer.normalised(g.true_theta) == pytest.approx(1.0)
    uniform = np.full((g.n_states, 5), 0.2)
    assert scorer.normalised_policy(uniform) == pytest.approx(0.0)
    assert scorer.baselines.teacher > scorer.baselines.random


def test_advise_policy_prefers_good_and_avoids_bad():
    pi = advise_policy([[0, 1, 1], [0, 1, 1], [0, 2, -1]], 1, 3, 0.9)
    assert pi[0, 1] > pi[0, 0] > pi[0, 2]
    np.testing.assert_allclose(pi.sum(1), 1)


def test_extra_optimal_demonstrations_help(world):
    g, scorer, opt = world
    rng = np.random.default_rng(4)
    d = demonstrations(g, opt, 100, 0.6, rng)
    extra = demonstrations(g, opt, 400, 1.0, rng)
    # Clearly above every one-feature reward ("+goal" scores 0.921). Not the full order: these
    # optimal paths never near an obstacle, so obstacle and puddle tie (θ −0.289, −0.293, the maximum).
    score = scorer.normalised(mlirl_extra_optimal(g.mdp, d.pairs, extra.pairs))
    assert score > 0.95 and score > best_one_feature_score(scorer, g.mdp.n_features) + 0.03


@pytest.mark.parametrize("cls", [PolicyCombinationLearner, FilteringLearner])
def test_baseline_learners_run_in_the_teaching_loop(world, cls):
    g, scorer, opt = world
    d = demonstrations(g, opt, 100, 0.6, np.random.default_rng(0))
    run = run_teaching(g, cls(g.mdp), SimulatedTeacher(opt, rng=0), d.pairs, budget=60, scorer=scorer, rng=0)
    crit, score = run.curve()
    assert crit[-1] == 60 and np.all(np.isfinite(score))
