"""Table 4 (paper §5.3) in the library: a reward learned in arena A carries to arena B.

In-process, on the arena MDPs: Algorithm 1 in arena A stepped on A's transition
model estimated from logged triplets (§7, ``epuck_sim/models/arena_a_transitions.npz``,
collected by ``collect_transitions`` beside sim and tracker), the simulated
teacher critiquing; the learned θ is then scored in arena B (its nominal model),
where the learner never went. The same study through the node graph is
``irldc-experiment epuck`` (docs/RESULTS.md).

With the plain warm-started fit, seeds 2, 6 and 7 (of 0–7) never learned A: the fit
settled in a poor local optimum of the non-concave §5 objective (seed 2: L = −105.9 at
θ ≈ 0 after 150 critiques, where the same data from 0.1·θ* gives L = −55.0 and 0.996).
The restarted fits of irldc_core free them; seed 2 is tested in test/core/test_estimator.py.
"""

import numpy as np
import pytest

from irldc_core.experiments.epuck import (BATCH, BETA, DEMO_OPTIMALITY, DEMO_STEPS, SATISFIED_AT,
                                          CrossArenaLearner, ModelEnv, cross_arena_objective, cross_arena_parts,
                                          mdp_context)
from irldc_core.framework import IRLDCLearner, run_teaching
from irldc_core.teachers import SimulatedTeacher, demonstrations
from style_checks import ARENA_LIMIT, assert_style_learned


@pytest.fixture(scope="module")
def arenas():
    return mdp_context()


def teach_in_a(A, seed, budget=150):
    rng = np.random.default_rng(seed)
    env = ModelEnv(A.world, A.mdp)
    demos = demonstrations(env, A.optimal, DEMO_STEPS, DEMO_OPTIMALITY, rng).pairs
    run = run_teaching(env, IRLDCLearner(A.mdp, beta=BETA), SimulatedTeacher(A.optimal, rng=rng), demos,
                       budget=budget, batch=BATCH, satisfied_at=SATISFIED_AT, scorer=A.scorer, rng=rng)
    return demos, run


def test_the_arenas_share_features_and_style_but_not_the_layout(arenas):
    A, B = arenas
    assert A.world.feature_names == B.world.feature_names
    np.testing.assert_array_equal(A.world.true_theta, B.world.true_theta)
    assert not np.array_equal(A.world.cell_feature, B.world.cell_feature)
    assert "§7 model" in A.model                    # A plans on the model estimated from triplets


@pytest.mark.parametrize("seed", [0, 1, 3])
def test_a_reward_learned_in_arena_a_scores_at_least_0_9_of_the_teacher_in_arena_b(arenas, seed):
    A, B = arenas
    _, run = teach_in_a(A, seed)
    theta = run.records[-1].theta
    assert run.satisfied and A.scorer.normalised(theta) >= SATISFIED_AT   # taught to teacher level in A
    assert B.scorer.normalised(theta) >= 0.9                             # and it carries to B
    assert_style_learned(theta, A.world.feature_names, data_limit=ARENA_LIMIT)   # "+red only" scores 1.00 too


def test_demonstrations_in_a_and_critiques_in_b_reach_0_9_in_b(arenas):
    A, B = arenas
    rng = np.random.default_rng(5)
    demos = demonstrations(ModelEnv(A.world, A.mdp), A.optimal, DEMO_STEPS, DEMO_OPTIMALITY, rng).pairs
    run = run_teaching(ModelEnv(B.world, B.mdp), CrossArenaLearner(B.mdp, A.mdp, demos, beta=BETA),
                       SimulatedTeacher(B.optimal, rng=rng), None, budget=150, batch=BATCH,
                       satisfied_at=SATISFIED_AT, scorer=B.scorer, rng=rng)
    assert B.scorer.normalised(run.records[-1].theta) >= 0.9
    assert_style_learned(run.records[-1].theta, B.world.feature_names, data_limit=ARENA_LIMIT)


def test_the_two_arena_gradient_matches_finite_differences(arenas):
    A, B = arenas
    rng = np.random.default_rng(3)
    demos = np.column_stack([rng.integers(A.mdp.n_states, size=15), rng.integers(5, size=15)])
    exp = np.column_stack([rng.integers(B.mdp.n_states, size=12), rng.integers(5, size=12)])
    crit = np.column_stack([exp, rng.choice([-1, 1], size=12)])
    parts = cross_arena_parts(A.mdp, demos, B.mdp, exp, crit)
    theta = rng.normal(scale=0.5, size=A.mdp.n_features)
    _, grad, _ = cross_arena_objective(parts, theta, BETA)
    h = 1e-6
    for i in range(len(theta)):
        e = np.zeros_like(theta)
        e[i] = h
        fd = (cross_arena_objective(parts, theta + e, BETA)[0] - cross_arena_objective(parts, theta - e, BETA)[0]) / (2 * h)
        assert grad[i] == pytest.approx(fd, rel=1e-5, abs=1e-6)


def test_demonstrations_in_a_carry_demo_weight_over_k_of_a_critiqued_pair_in_b(arenas):
    # No critique is ever given in A, so π_T is uniform there (§4): each demo pair weighs 1/k (§5),
    # times the demonstration weight (irldc_core.feedback.DEMO_WEIGHT; 1 is the paper's weighting).
    from irldc_core.feedback import DEMO_WEIGHT
    A, B = arenas
    for weight, args in ((DEMO_WEIGHT, ()), (1.0, (0.0, 1e-3, 1.0))):
        parts = cross_arena_parts(A.mdp, np.array([[7, 0], [7, 0]]), B.mdp, np.array([[3, 1]]), np.array([[3, 1, 1]]),
                                  *args)
        (_, C_a), (_, C_b) = parts
        assert C_a[7, 0] == pytest.approx(2 * weight / 5) and C_a.sum() == pytest.approx(2 * weight / 5)
        assert C_b[3, 1] == pytest.approx(1.0, abs=1e-2) and C_b.sum() == pytest.approx(C_b[3, 1])


def test_a_graph_session_is_reused_only_under_the_same_estimator_defaults(monkeypatch):
    """The graph study keeps finished sessions for a re-run; their folder names a fingerprint of the
    estimator's defaults, so changing one (here the demonstration weight) runs the sessions anew."""
    from irldc_core import estimator
    from irldc_core.experiments.epuck import estimator_fingerprint
    before = estimator_fingerprint()
    assert len(before) == 8 and int(before, 16) >= 0
    monkeypatch.setitem(estimator.DEFAULTS, "demo_weight", 1.0)
    assert estimator_fingerprint() != before
