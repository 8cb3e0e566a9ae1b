"""Active critiques (irldc_core.active, issue 15): the Laplace posterior against finite
differences, the query rule on hand-built MDPs, and a seeded study run on the grid."""

import numpy as np
import pytest

from irldc_core import GridWorld, TabularMDP, active
from irldc_core.feedback import dc_weight_table
from irldc_core.likelihood import fit_table
from irldc_core.planning import hard_q, optimal_action_sets

BETA = 5.0


def chain():
    """S0 → M, where M leads to X or Y (absorbing), or stays; S0 may also fall into W.

    States 0 S0, 1 M, 2 X, 3 Y, 4 W; features one-hot (m, x, y, w), S0 and M both "m".
    Actions: at S0 0 → M, 1 stay, 2 → W; at M 0 → X, 1 → Y, 2 stay; X, Y, W absorbing.
    """
    n, k = 5, 3
    T = np.zeros((n, k, n))
    T[0, 0, 1] = T[0, 1, 0] = T[0, 2, 4] = 1.0
    T[1, 0, 2] = T[1, 1, 3] = T[1, 2, 1] = 1.0
    for s in (2, 3, 4):
        T[s, :, s] = 1.0
    phi = np.eye(4)[[0, 0, 1, 2, 3]]
    return TabularMDP(T, phi, 0.9, np.array([1.0, 0, 0, 0, 0]))


def chain_data():
    """Demonstrations, mostly S0 → M; at M, X and Y equally often: the data cannot tell x from y.
    (A few other choices keep the data from being separable, so the maximiser is finite.)"""
    C = np.zeros((5, 3))
    C[0] = [20.0, 2.0, 1.0]
    C[1] = [10.0, 10.0, 1.0]
    return C


def second_differences(f, theta, h):
    m = len(theta)
    H = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            ei, ej = np.zeros(m), np.zeros(m)
            ei[i], ej[j] = h, h
            H[i, j] = (f(theta + ei + ej) - f(theta + ei - ej) - f(theta - ei + ej) + f(theta - ei - ej)) / (4 * h * h)
    return H


@pytest.fixture(scope="module")
def grid_problem():
    """A5-like: 60 demonstrations and 20 critiques on the shipped grid, fitted."""
    from irldc_core.teachers import SimulatedTeacher, demonstrations, optimal_actions
    g = GridWorld()
    opt = optimal_actions(g.mdp, g.true_theta)
    rng = np.random.default_rng(7)
    demos = demonstrations(g, opt, 60, 0.6, rng).pairs
    teacher = SimulatedTeacher(opt, 0.0, rng=8)
    s, a = rng.integers(g.n_states, size=20), rng.integers(g.n_actions, size=20)
    crit = np.column_stack([s, a, [teacher.critique(x, y) for x, y in zip(s, a)]])
    C, _ = dc_weight_table(np.concatenate([demos, crit[:, :2]]), crit, g.n_states, g.n_actions, 0.0)
    fit = fit_table(g.mdp, C, BETA)
    return g, C, fit


def test_objective_gradient_matches_finite_differences(grid_problem):
    g, C, fit = grid_problem
    theta = fit.theta + np.array([0.05, -0.02, 0.03, 0.01, -0.04])
    grad = active.objective(g.mdp, C, BETA, theta).gradient
    h = 1e-5
    fd = [(active.objective(g.mdp, C, BETA, theta + h * e).value - active.objective(g.mdp, C, BETA, theta - h * e).value)
          / (2 * h) for e in np.eye(5)]
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())


def test_hessian_and_covariance_match_second_differences_of_the_objective(grid_problem):
    g, C, fit = grid_problem
    H = active.negative_hessian(g.mdp, C, BETA, fit.theta, warm=fit.solution)
    # Independent of the gradient: second differences of J's values alone.
    fd = -second_differences(lambda t: active.objective(g.mdp, C, BETA, t).value, fit.theta, 1e-3)
    np.testing.assert_allclose(H, fd, rtol=2e-3, atol=2e-3 * np.abs(fd).max())
    assert np.allclose(H, H.T)
    post = active.laplace_posterior(g.mdp, C, BETA, fit.theta, warm=fit.solution, temper=2.0)
    # At the maximiser every curvature the data give exceeds the floor, except the free
    # direction of one-hot features (one constant on every weight), which the floor keeps proper.
    vals = np.linalg.eigvalsh(fd)
    floored = np.maximum(vals, 1.0 / active.PRIOR_SCALE ** 2)
    np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(post.precision)), floored, rtol=3e-3, atol=1e-6)
    np.testing.assert_allclose(post.covariance @ post.precision, 2.0 * np.eye(5), atol=1e-8)
    np.testing.assert_allclose(post.root @ post.root.T, post.covariance, atol=1e-10)
    ones = np.ones(5) / np.sqrt(5)
    assert ones @ H @ ones < 0.1 and ones @ post.covariance @ ones == pytest.approx(2.0, rel=1e-6)


def test_batched_optimal_sets_equal_hard_planning_per_draw(grid_problem):
    g, C, fit = grid_problem
    post = active.laplace_posterior(g.mdp, C, BETA, fit.theta, warm=fit.solution)
    thetas = post.sample(3, 12)
    O = active.optimal_sets(g.mdp, thetas, start=hard_q(g.mdp, g.mdp.reward(fit.theta))[1])
    for theta, o in zip(thetas, O):
        np.testing.assert_array_equal(o, optimal_action_sets(hard_q(g.mdp, g.mdp.reward(theta))[0]))
    assert O.shape == (12, g.n_states, g.n_actions) and O.any(axis=2).all()


def test_information_gain_is_bald_under_the_teachers_error():
    q = np.random.default_rng(0).dirichlet(0.7 * np.ones(5), size=8)      # P(a optimal at s), one optimum
    for eps in (0.0, 0.1, 0.3):
        bald = active.binary_entropy(eps + (1 - 2 * eps) * q) - active.binary_entropy(eps)
        np.testing.assert_allclose(active.information_gain(q, eps, 1.0), bald, atol=1e-12)
    assert active.information_gain([[0.5, 0.5, 0.0]], 0.0, 1.0)[0, 0] == pytest.approx(1.0)
    np.testing.assert_allclose(active.information_gain(q, 0.5 - 1e-12, 1.0), 0.0, atol=1e-9)
    # Every answer known in advance: a settled state (one sure optimum, or every action optimal: the goal).
    np.testing.assert_array_equal(active.information_gain([[1.0, 0, 0], [1.0, 1.0, 1.0]], 0.1, 0.5), 0.0)


def test_weighted_information_gain_by_bayes_rule_by_hand():
    """I_w = g (H_s − H(q⁺)) + w (1 − g) (H_s − H(q⁻)), each posterior computed by Bayes' rule."""
    q = np.random.default_rng(1).dirichlet(0.7 * np.ones(5), size=6)

    def H(x):
        x = x[x > 0]
        return -(x * np.log2(x)).sum()

    for eps, w in ((0.0, 0.5), (0.2, 0.5), (0.1, 0.25)):
        expect = np.zeros_like(q)
        for s in range(len(q)):
            for a in range(5):
                like = np.where(np.arange(5) == a, 1 - eps, eps)          # P(good | the optimum is b)
                g = like @ q[s]
                gain = g * (H(q[s]) - H(like * q[s] / g))
                if 1 - g > 0:
                    gain += w * (1 - g) * (H(q[s]) - H((1 - like) * q[s] / (1 - g)))
                expect[s, a] = max(gain, 0.0)
        np.testing.assert_allclose(active.information_gain(q, eps, w), expect, atol=1e-12)


def test_the_rule_picks_the_action_whose_critique_halves_a_hand_built_posterior():
    """At M three absorbing cells compete; under N(μ, σ²I) x is best in about half the draws,
    y in a third, z in the rest: only a critique of "go to x" splits the posterior in two."""
    n, k = 4, 4
    T = np.zeros((n, k, n))
    T[0, 0, 1] = T[0, 1, 2] = T[0, 2, 3] = T[0, 3, 0] = 1.0
    T[1:, :, :] = np.eye(n)[1:, None, :]
    mdp = TabularMDP(T, np.eye(4), 0.9, np.array([1.0, 0, 0, 0]))
    mu, sigma = np.array([-5.0, 0.0, -0.08, -0.3]), 0.25
    z = np.random.default_rng(0).standard_normal((200_000, 3)) * sigma + mu[1:]
    shares = np.bincount(z.argmax(axis=1), minlength=3) / len(z)       # of x, y, z being best
    assert shares[0] == pytest.approx(0.5, abs=0.06) and shares[1] > shares[2] + 0.1
    q = active.QueryTable(mdp, active.gaussian(mu, sigma ** 2 * np.eye(4)), rng=1, samples=400, discount=0.0)
    np.testing.assert_allclose(q.share[0, :3], shares, atol=0.08)
    assert q.info[0, 3] < 1e-9                      # staying at M is optimal in no draw
    assert np.argmax(q.table[0]) == 0
    assert np.all(q.info[1:] < 1e-9)                # absorbing cells: every action ties, nothing to learn


def test_laplace_posterior_on_the_chain_splits_x_from_y_and_steers_there():
    mdp, C = chain(), chain_data()
    fit = fit_table(mdp, C, BETA)
    q = active.query_table(mdp, C, BETA, fit.theta, warm=fit.solution, rng=2, samples=200, bad_weight=1.0)
    # At M the data cannot tell x from y: the draws split on "→ X" and "→ Y", agree on "stay".
    assert 0.3 < q.share[1, 0] < 0.7 and 0.3 < q.share[1, 1] < 0.7
    assert q.share[1, 2] < 0.02 and q.info[1, 2] < 0.15
    assert q.info[1, :2].min() > 0.85
    default = active.query_table(mdp, C, BETA, fit.theta, warm=fit.solution, rng=2, samples=200)
    assert default.info[1, :2].min() > 0.7 and default.info[1, 2] < 0.15    # a "bad" counts half (w = ½)
    assert np.argmax(q.table[1]) in (0, 1)
    # At S0 every draw agrees (go to M): nothing to learn there, but it leads to M.
    assert q.share[0, 0] > 0.98 and q.info[0].max() < 0.15
    assert np.argmax(q.table[0]) == 0
    still = active.query_table(mdp, C, BETA, fit.theta, warm=fit.solution, rng=2, samples=200, discount=0.0)
    assert np.allclose(still.table, still.info)

    # A "good" for M → X settles M: the draws that preferred y lose their weight.
    before = q.info[1].max()
    table = q.observe([[1, 0, 1]])
    assert q.share[1, 0] > 0.9 and q.info[1].max() < 0.5 * before
    assert table is q.table and q.observe([[1, 0, 1]]) is table     # seen critiques are not counted twice


def binary_entropy_of(p):
    return float(-(p * np.log2(p) + (1 - p) * np.log2(1 - p)))


def chain_with_a_flipped_good():
    """The chain's demonstrations as pairs — at M always → X (state 2, the better cell) — and one
    "good" for M → Y (a teacher's mistake): §5 enhances all 20 pairs at M to → Y."""
    pairs = np.array([[0, 0]] * 20 + [[0, 1]] * 2 + [[0, 2]] + [[1, 0]] * 20 + [[1, 2]])
    return pairs, np.array([[1, 1, 1]])


def test_a_flipped_good_that_decides_many_pairs_is_doubted_by_epsilon():
    """Step 6 of irldc_core.active on the chain: refitted without its one critique, M goes back to
    → X, so M is doubted with δ = ε; a critique there is worth more than without the doubt, and
    the running batch's answers move δ by Bayes (a "bad" for → Y: to ½; a "good": to ε²/(ε² + (1−ε)²))."""
    from irldc_core.feedback import mlirldc
    mdp = chain()
    pairs, crit = chain_with_a_flipped_good()
    eps = 0.1
    # An estimate that followed the mistaken "good": the ε = 0 fit (at ε = 0.1 the fit itself weighs the
    # "good" as a possible slip and keeps → X: test_one_wrong_good_at_a_state_of_many_pairs_is_forgiven).
    fit = mlirldc(mdp, pairs, crit, BETA, 0.0, restarts=0)
    sets = optimal_action_sets(hard_q(mdp, mdp.reward(fit.theta))[0])
    assert sets[1].tolist() == [False, True, False]                   # the fit follows the mistaken "good"
    d = active.doubts(mdp, pairs, crit, BETA, fit.theta, epsilon=eps)
    assert d.states.tolist() == [1]
    assert d.alternative[0].tolist() == [True, False, False] and d.estimate[0].tolist() == [False, True, False]
    refit = hard_q(mdp, mdp.reward(d.thetas[0]))[1]
    assert refit[1] == 0                                              # θ₋ₛ: back to the demonstrations
    delta = lambda q: 1.0 / (1.0 + np.exp(-q.doubt.log_odds[0]))
    q = active.for_data(mdp, pairs, crit, BETA, fit.theta, epsilon=eps, rng=2, samples=200, discount=0.0)
    plain = active.for_data(mdp, pairs, crit, BETA, fit.theta, epsilon=eps, rng=2, samples=200, discount=0.0,
                            leverage=None)
    assert plain.doubt is None and delta(q) == pytest.approx(eps)
    np.testing.assert_allclose(q.share[1], (1 - eps) * plain.share[1] + eps * np.array([1.0, 0, 0]))
    np.testing.assert_allclose(q.info, active.information_gain(q.share, eps, active.BAD_WEIGHT))   # reach 0
    # Under a posterior sure of → Y (the saturated softmax leaves the Laplace draws broad here), the
    # doubt alone makes M worth asking: both answers at M now tell the hypotheses apart.
    sure = active.gaussian(fit.theta, 1e-8 * np.eye(4))
    blind = active.QueryTable(mdp, sure, epsilon=eps, rng=2, samples=50, discount=0.0)
    doubting = active.QueryTable(mdp, sure, epsilon=eps, rng=2, samples=50, discount=0.0, doubt=d)
    assert blind.info[1].max() < 1e-9
    np.testing.assert_allclose(doubting.share[1], [eps, 1 - eps, 0.0])
    want = binary_entropy_of(eps + (1 - 2 * eps) * (1 - eps)) - binary_entropy_of(eps)     # BALD, q = 1 − ε
    bald = active.QueryTable(mdp, sure, epsilon=eps, rng=2, samples=50, discount=0.0, doubt=d, bad_weight=1.0)
    np.testing.assert_allclose(bald.info[1, :2], want)
    assert doubting.info[1, 0] > 0.05 and doubting.info[1, 1] > 0.05
    np.testing.assert_array_equal(doubting.info[[0, 2, 3, 4]], blind.info[[0, 2, 3, 4]])
    q.observe([[1, 1, -1]])
    assert delta(q) == pytest.approx(0.5)
    q.observe([[1, 1, -1], [1, 1, 1], [1, 1, 1]])                      # two more "good"s for → Y
    assert delta(q) == pytest.approx(eps ** 2 / (eps ** 2 + (1 - eps) ** 2))
    # Leverage: a state whose critiques move less than LEVERAGE pairs of weight is not refitted.
    assert active.doubts(mdp, pairs, crit, BETA, fit.theta, epsilon=eps, leverage=100.0) is None


def test_nothing_is_doubted_when_the_teacher_does_not_err():
    """ε = 0: step 6 is off, and the query table is exactly the one without it."""
    from irldc_core.feedback import mlirldc
    mdp = chain()
    pairs, crit = chain_with_a_flipped_good()
    fit = mlirldc(mdp, pairs, crit, BETA, 0.0, restarts=0)
    assert active.doubts(mdp, pairs, crit, BETA, fit.theta, epsilon=0.0) is None
    a = active.for_data(mdp, pairs, crit, BETA, fit.theta, rng=3)
    b = active.for_data(mdp, pairs, crit, BETA, fit.theta, rng=3, leverage=None)
    np.testing.assert_array_equal(a.table, b.table)


def test_doubt_log_odds_multiply_the_answers_likelihoods():
    """``log Λ⁻ − log Λ⁺`` against the product of P(f | O) over each state's critiques, by hand."""
    rng = np.random.default_rng(5)
    k, eps = 4, 0.2
    states = np.array([3, 7, 9])
    alt, est = rng.random((3, k)) < 0.4, rng.random((3, k)) < 0.4
    crit = np.column_stack([rng.choice([3, 7, 9, 1], 40), rng.integers(k, size=40), rng.choice([-1, 1], 40)])
    got = active.doubt_log_odds(crit, states, alt, est, eps)

    def lik(O, a, f):
        p_good = 1 - eps if O[a] else eps
        return p_good if f > 0 else 1 - p_good
    for i, s in enumerate(states):
        here = crit[crit[:, 0] == s]
        want = sum(np.log(lik(alt[i], a, f)) - np.log(lik(est[i], a, f)) for _, a, f in here)
        assert got[i] == pytest.approx(want, abs=1e-12)


def two_way_by_hand(first, eps, w):
    """I_w of asking the action of the first of two hypotheses (share ``first``), Bayes by hand."""
    H = binary_entropy_of
    g = eps + (1 - 2 * eps) * first
    after_good, after_bad = (1 - eps) * first / g, eps * first / (1 - g)
    return g * (H(first) - H(after_good)) + w * (1 - g) * (H(first) - H(after_bad))


@pytest.mark.parametrize("bad_weight", [0.5, 1.0])
def test_a_doubt_counts_its_answer_once_for_every_state_it_decides(bad_weight):
    """Step 6's ``I(s, a) = I_w(s, a) + r_s · I_w^{(1−δ, δ)}(a)`` by hand: a doubt at M with δ = 0.3 that
    decides 5 other states, under a posterior sure of → Y. An action in O⁺ only (→ Y) and one in O⁻
    only (→ X) get the two-way information of their own side; "stay", in neither, gets none."""
    mdp = chain()
    eps, delta, reach = 0.1, 0.3, 5
    sure = active.gaussian(np.array([0.0, 0.0, 1.0, -1.0]), 1e-8 * np.eye(4))
    d = active.Doubt(np.array([1]), np.array([[True, False, False]]), np.array([[False, True, False]]),
                     np.array([np.log(delta / (1 - delta))]), np.array([reach]), np.zeros((1, 4)))
    q = active.QueryTable(mdp, sure, epsilon=eps, rng=0, samples=20, discount=0.0, doubt=d, bad_weight=bad_weight)
    np.testing.assert_allclose(q.share[1], [delta, 1 - delta, 0.0])
    own = active.information_gain(q.share, eps, bad_weight)[1]
    np.testing.assert_allclose(q.info[1, 1], own[1] + reach * two_way_by_hand(1 - delta, eps, bad_weight), rtol=1e-9)
    np.testing.assert_allclose(q.info[1, 0], own[0] + reach * two_way_by_hand(delta, eps, bad_weight), rtol=1e-9)
    assert q.info[1, 2] == pytest.approx(own[2], abs=1e-12)
    assert q.info[1, 0] > 1.0                      # more than one answer's bits: it decides 6 states


def test_a_refit_that_acts_as_the_estimate_does_is_no_doubt():
    """A "good" that confirms the demonstrated → X is refitted (leverage 0 admits every critiqued
    state) but, acting as the estimate does at M, is not doubted."""
    from irldc_core.feedback import mlirldc
    mdp = chain()
    pairs, _ = chain_with_a_flipped_good()
    confirm = np.array([[1, 0, 1]])
    fit = mlirldc(mdp, pairs, confirm, BETA, 0.1, restarts=0)
    assert active.doubts(mdp, pairs, confirm, BETA, fit.theta, epsilon=0.1, leverage=0.0) is None


def test_doubts_refuse_bad_critiques_and_stay_finite():
    from irldc_core.feedback import mlirldc
    mdp = chain()
    pairs, crit = chain_with_a_flipped_good()
    fit = mlirldc(mdp, pairs, crit, BETA, 0.0, restarts=0)          # an estimate that followed the "good"
    q = active.for_data(mdp, pairs, crit, BETA, fit.theta, epsilon=0.1, rng=2, samples=50)
    for bad in ([[-1, 1, -1]], [[5, 0, 1]], [[1, 3, 1]], [[1, 1, 0]]):
        with pytest.raises(ValueError, match="critiques"):
            q.observe(bad)
    with pytest.raises(ValueError, match="doubt"):
        active.QueryTable(mdp, q.posterior, epsilon=0.0, doubt=q.doubt)
    tiny = active.for_data(mdp, pairs, crit, BETA, fit.theta, epsilon=1e-6, rng=2, samples=50)
    with np.errstate(all="raise"):
        tiny.observe([[1, 1, 1]] * 60)
    assert np.all(np.isfinite(tiny.table)) and tiny.doubt.log_odds[0] < -800


def test_a_mistaken_good_that_collapsed_an_active_run_no_longer_takes_the_fit_down():
    """The feedback-error study's active ε = 0.1 arm, seed 0, repetition 60, at the paper's weighting
    (``demo_weight`` 1): after 70 critiques one flipped "good" at a state with 24 demonstration pairs
    took the fit from 1.000 to 0.006 (the draws all agreed with it), and step 6 brought it back after
    90. Since issue 28 the fit weighs that state's one critique as a possible slip
    (irldc_core.feedback, the slip mixture), and the rest of the data outvote it: no collapse at all (the run
    differs from the start, since the mixture weighs every critique so)."""
    from irldc_core.experiments import STUDIES
    from irldc_core.experiments.grid import run_grid_task
    task = [t for t in STUDIES["feedback-error"].tasks(61, 0, 100) if t.method == "IRLDC, active, ε = 0.1"][60]
    task = task._replace(options=tuple(sorted(dict(task.options, demo_weight=1.0).items())))
    curve = {r.critiques: r.normalised for r in run_grid_task(task)}
    assert all(curve[b] > 0.95 for b in (70, 80, 90, 100)), curve       # seen: 0.982, 0.992, 0.971, 0.973


def test_query_tables_are_deterministic_for_a_seed(grid_problem):
    g, C, fit = grid_problem
    a = active.query_table(g.mdp, C, BETA, fit.theta, warm=fit.solution, rng=11)
    b = active.query_table(g.mdp, C, BETA, fit.theta, rng=11)
    c = active.query_table(g.mdp, C, BETA, fit.theta, rng=12)
    np.testing.assert_allclose(a.table, b.table, rtol=1e-9, atol=1e-12)
    assert not np.allclose(a.thetas, c.thetas)


def test_bad_options_are_refused(grid_problem):
    g, C, fit = grid_problem
    with pytest.raises(ValueError, match="epsilon"):
        active.query_table(g.mdp, C, BETA, fit.theta, epsilon=1.0)
    with pytest.raises(ValueError, match="discount"):
        active.query_table(g.mdp, C, BETA, fit.theta, discount=1.0)
    with pytest.raises(ValueError, match="temper"):
        active.laplace_posterior(g.mdp, C, BETA, fit.theta, temper=0.0)


def test_a_seeded_exploration_study_reaches_0_9_sooner_actively():
    """The exploration study's probabilistic and active arms (A5, seed 1, 20 repetitions, 50
    critiques): the critiques each run needs to a normalised score of 0.9 (a run that never
    gets there counts 60), on average. Measured: probabilistic 14, active 11 (with the paper's
    weighting of the demonstrations, over 6 repetitions: 30 and 21.7)."""
    from irldc_core.experiments import STUDIES
    from irldc_core.experiments.grid import run_grid_task

    reps, budget = 20, 50
    tasks = STUDIES["exploration"].tasks(reps, 1, budget)
    needed = {}
    for method in ("IRLDC, probabilistic", "IRLDC, active"):
        rows = [r for t in tasks if t.method == method for r in run_grid_task(t)]
        runs = [sorted((r.critiques, r.normalised) for r in rows if r.repetition == k) for k in range(reps)]
        needed[method] = np.mean([next((b for b, v in run if v >= 0.9), budget + 10) for run in runs])
    assert needed["IRLDC, active"] < needed["IRLDC, probabilistic"], needed


@pytest.mark.parametrize("batch_mode", ["steps", "critiques"])
def test_run_teaching_acts_actively_and_deterministically(batch_mode):
    from irldc_core import IRLDCLearner, Scorer, SimulatedTeacher, run_teaching
    from irldc_core.teachers import optimal_actions
    g = GridWorld()
    opt = optimal_actions(g.mdp, g.true_theta)

    def run():
        return run_teaching(g, IRLDCLearner(g.mdp), SimulatedTeacher(opt, 0.0, rng=1), None, budget=30, batch=10,
                            batch_mode=batch_mode, exploration="active", scorer=Scorer(g.mdp, g.true_theta), rng=4)
    a, b = run(), run()
    assert a.curve()[0][-1] == 30
    np.testing.assert_array_equal(a.critiques, b.critiques)
    # No pair is asked twice in a batch while the draws still disagree about others.
    assert len({tuple(p) for p in a.experience[:10]}) == 10


def test_large_maps_take_value_iteration_to_the_same_optimal_sets():
    from irldc_core.domains.highway import HighwayWorld
    mdp = HighwayWorld().mdp
    assert mdp.n_states > active.BATCHED_MAX_STATES
    thetas = np.random.default_rng(0).normal(size=(6, mdp.n_features))
    O = active.optimal_sets(mdp, thetas)
    for theta, o in zip(thetas, O):
        np.testing.assert_array_equal(o, optimal_action_sets(hard_q(mdp, mdp.reward(theta))[0]))


def test_the_budget_rule_asks_where_a_critique_is_worth_the_threshold():
    """By hand: at state 0 the posterior splits x and y evenly (ε = 0, w = 1: a critique of
    either is worth 1 bit, of the third action nothing); state 1 is settled (0 bits)."""
    info = active.information_gain([[0.5, 0.5, 0.0], [1.0, 0.0, 0.0]], 0.0, 1.0)
    np.testing.assert_allclose(info, [[1.0, 1.0, 0.0], [0.0, 0.0, 0.0]], atol=1e-12)
    assert active.worth_asking(info[0, 0], 0.5) and not active.worth_asking(info[1, 0], 0.5)
    assert not active.worth_asking(info[0, 2], 0.5)          # the state is uncertain, that critique is not
    np.testing.assert_array_equal(active.worth_asking(info, 0.5), [[True, True, False], [False] * 3])
    assert active.worth_asking(info, 0.0).all()                # threshold 0: every decision asks
    assert active.anything_to_ask(info, 1.0) and not active.anything_to_ask(info, 1.01)
    with pytest.raises(ValueError, match="ask_threshold"):
        active.worth_asking(0.3, -0.1)


def test_run_teaching_in_budget_mode_asks_less_than_it_decides_and_still_learns():
    from irldc_core import IRLDCLearner, Scorer, SimulatedTeacher, run_teaching
    from irldc_core.teachers import optimal_actions
    g = GridWorld()
    opt = optimal_actions(g.mdp, g.true_theta)

    def run(threshold, exploration="active"):
        return run_teaching(g, IRLDCLearner(g.mdp), SimulatedTeacher(opt, 0.0, rng=1), None, budget=20, batch=10,
                            exploration=exploration, scorer=Scorer(g.mdp, g.true_theta), rng=4,
                            ask_threshold=threshold)
    every, asking = run(0.0), run(0.3)
    assert every.decisions == every.requested == 20 == len(every.critiques)
    assert every.records[-1].requested == 20
    # The simulated teacher answers every request: requests = critiques ≤ budget < decisions.
    assert asking.requested == len(asking.critiques) == 20 < asking.decisions
    assert asking.records[-1].requested == 20 and asking.records[-1].steps == asking.decisions
    assert asking.curve()[1][-1] >= 0.95, asking.curve()
    np.testing.assert_array_equal(run(0.3).critiques, asking.critiques)      # seeded: the same run
    with pytest.raises(ValueError, match="needs exploration 'active'"):
        run(0.3, "probabilistic")
