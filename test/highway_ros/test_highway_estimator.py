"""The reward estimator serves the highway too: it starts on the highway domain, keeps
running (the highway has no cells, so no reward map) and publishes a policy of the
highway's size over real DDS."""

import time

from irldc_core.domains.highway import HighwayWorld
from irldc_ros import messages as m
from irldc_ros import topics


def test_the_estimator_publishes_a_highway_policy_and_keeps_running(probe, nodes, tmp_path):
    world = HighwayWorld()
    policy = probe.listen_topic(topics.POLICY)
    estimator = nodes.start("reward_estimator", {"domain_file": "highway", "log_dir": str(tmp_path / "log")})
    msg = probe.wait_for(lambda: probe.messages(policy), 60, "the estimator's first policy")[-1]
    pi = m.unpack_policy(msg, world.n_states, world.n_actions)
    assert pi.shape == (world.n_states, world.n_actions)
    reward = probe.listen_topic(topics.REWARD)
    probe.wait_for(lambda: probe.messages(reward), 30, "the latched reward (published after the policy)")
    time.sleep(2.0)                 # the step that used to crash comes right after the reward
    assert estimator.poll() is None, nodes.log(estimator)[-2000:]
