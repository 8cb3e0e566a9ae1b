"""irldc/estimator_status (docs/CONTRACT.md, "Additions to the contract"): what the estimator holds and what its
latest fit covers, as data for tools — over real DDS, the estimator its own process."""

import numpy as np
import pytest

from irldc_ros import messages as m
from irldc_ros_base import topics

pytestmark = pytest.mark.ros
RIGHT = 3


def test_the_status_says_the_records_the_mode_and_the_last_step_the_fit_covers_with_its_theta(nodes, probe, tmp_path):
    nodes.start("reward_estimator", {"log_dir": str(tmp_path / "logs"), "resume": False, "batch": 1000})
    status_name = probe.listen_topic(topics.ESTIMATOR_STATUS)
    reward_name = probe.listen_topic(topics.REWARD)
    pub = probe.publisher(topics.EXPERIENCE)
    probe.wait_matched(pub, timeout=60)

    def status():
        msgs = probe.messages(status_name)
        return m.unpack_estimator_status(msgs[-1], 5) if msgs else None
    first = probe.wait_for(status, 30, "the status at start")
    assert (first["records"], first["updates"], first["fitted_through"], first["mode"]) == (0, 0, -1, None)
    for step, s in enumerate((0, 1, 2)):          # three demonstrations along the top row, then learn
        pub.publish(m.pack_experience(m.Experience(step, s, RIGHT, s + 1, m.NO_CRITIQUE, m.DEMONSTRATION)))
    pub.publish(m.pack_mode_change(m.ModeChange(3, m.LEARN)))
    fitted = probe.wait_for(lambda: (st := status()) and st["updates"] == 1 and st, 60, "the status after the fit")
    assert (fitted["records"], fitted["demonstrations"], fitted["mode"], fitted["fitted_through"]) == (3, 3, "learn", 3)
    assert fitted["next_step"] == 4 and fitted["records_missed"] == 0 and fitted["log_likelihood"] is not None
    names = ["ground", "puddle", "grass", "obstacle", "goal"]

    def published_theta():      # irldc/reward of the same fit (it may come a moment after the status)
        msgs = probe.messages(reward_name)
        return msgs and np.allclose(m.unpack_reward(msgs[-1], names), fitted["theta"], rtol=1e-12, atol=0)
    probe.wait_for(published_theta, 30, "irldc/reward equal to the status's θ")
