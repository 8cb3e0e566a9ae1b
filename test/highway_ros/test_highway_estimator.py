"""The reward estimator serves the highway too: it starts on the highway domain, keeps running
(the highway has no cells, so no reward map), learns style 1 from demonstrations sent over real
DDS and publishes the Boltzmann policy of the θ it publishes (ALGORITHM.md §2, §6)."""

import numpy as np

from irldc_core.domains.highway import HighwayWorld
from irldc_core.planning import soft_solve
from irldc_core.teachers import demonstrations, optimal_actions
from irldc_ros import messages as m
from irldc_ros_base import topics
from style_checks import assert_style_learned

BETA = 5.0
N_DEMOS = 150


def test_the_estimator_learns_the_highway_style_and_publishes_the_policy_of_its_theta(probe, nodes, tmp_path):
    world = HighwayWorld()                                    # style 1, the domain's true θ
    policy = probe.listen_topic(topics.POLICY)
    reward = probe.listen_topic(topics.REWARD)
    diag = probe.listen_topic(topics.DIAGNOSTICS)
    experience = probe.publisher(topics.EXPERIENCE)
    estimator = nodes.start("reward_estimator", {"domain_file": "highway", "log_dir": str(tmp_path / "log"),
                                                 "beta": BETA, "batch": 100000})
    first = probe.wait_for(lambda: probe.messages(policy), 60, "the estimator's first policy")[-1]
    pi0 = m.unpack_policy(first, world.n_states, world.n_actions)
    np.testing.assert_allclose(pi0, 1.0 / world.n_actions)     # θ = 0 before any data: uniform

    probe.wait_matched(experience)
    demos = demonstrations(world, optimal_actions(world.mdp, world.true_theta), N_DEMOS, 1.0,
                           np.random.default_rng(0))
    for step, ((s, a), s_next) in enumerate(zip(demos.pairs, demos.next_states)):
        experience.publish(m.pack_experience(m.Experience(step, int(s), int(a), int(s_next), m.NO_CRITIQUE,
                                                          m.DEMONSTRATION)))
    probe.wait_for(lambda: int((probe.diag(diag, "/reward_estimator") or {}).get("records", 0)) == N_DEMOS, 30,
                   f"the estimator's diagnostics counting {N_DEMOS} records")
    reply = probe.call_trigger("/" + topics.UPDATE_REWARD)
    assert reply["records"] == N_DEMOS and reply["critiques"] == 0

    def fitted():
        thetas = [m.unpack_reward(x, world.feature_names) for x in probe.messages(reward)]
        return thetas if thetas and np.abs(thetas[-1]).max() > 0 else None

    theta = probe.wait_for(fitted, 60, "a fitted θ on irldc/reward")[-1]
    assert_style_learned(theta, world.feature_names, "style1", what="the estimator's θ")
    want = soft_solve(world.mdp, theta, BETA, jacobian=False).pi

    def policy_of_theta():
        for msg in reversed(probe.messages(policy)):
            pi = m.unpack_policy(msg, world.n_states, world.n_actions)
            if np.allclose(pi, want, rtol=0, atol=1e-8):
                return True
        return False

    probe.wait_for(policy_of_theta, 60, "irldc/policy equal to the Boltzmann policy of the published θ")
    # still running after the update (a step right after the reward used to crash it): it keeps
    # publishing its diagnostics, and rejected nothing that was sent
    seen = len(probe.messages(diag))
    probe.wait_for(lambda: len(probe.messages(diag)) >= seen + 2, 30, "diagnostics after the update")
    assert estimator.poll() is None, nodes.log(estimator)[-2000:]
    assert int((probe.diag(diag, "/reward_estimator") or {}).get("rejected total", 0)) == 0

