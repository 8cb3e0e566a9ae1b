"""The estimator killed with SIGKILL mid-session and restarted loses nothing: the same records
and, after the next update, the same θ as an uninterrupted run fed the same experience."""

import os
import signal

import numpy as np
import pytest

from irldc_core import GridWorld, optimal_actions
from irldc_core import experience_log as xlog
from irldc_ros import messages as m
from irldc_ros_base import topics

pytestmark = pytest.mark.ros


def session_records(n_demos=20, n_own=40, seed=3):
    """Demonstrations, then the learner's own steps critiqued by the optimal action set."""
    world = GridWorld()
    optimal = optimal_actions(world.mdp, world.true_theta)
    rng = np.random.default_rng(seed)
    records, s = [], world.sample_start(rng)
    for step in range(n_demos + n_own):
        own = step >= n_demos
        a = int(rng.integers(5)) if own else int(np.flatnonzero(optimal[s])[0])
        s2 = world.step(s, a, rng)
        critique = (m.GOOD if optimal[s, a] else m.BAD) if own and step % 4 else m.NO_CRITIQUE
        records.append(m.Experience(step, s, a, s2, critique, m.OWN if own else m.DEMONSTRATION))
        s = world.sample_start(rng) if world.is_terminal(s2) else s2
    return records


def uninterrupted(records, **params):
    """The update reply of an estimator fed ``records`` with no stop (``params`` beside the tests' batch of 10):
    the node's own core, :class:`irldc_core.estimator.Estimator`, in this process — the node is its adapter (its
    θ on a recorded session is the replay's, test/rosbag), so a second process to run it is not needed."""
    from irldc_core.estimator import Estimator as CoreEstimator
    core = CoreEstimator(GridWorld().mdp, {"batch": 10, **params})
    for r in records:
        core.add(r)
    core.update("request")
    return {"records": len(core.experience), "critiques": core.data_sizes()[1], "updates": core.updates,
            "theta": core.theta.tolist()}


class Estimator:
    """One reward_estimator process on ``log_dir``, fed through the probe."""

    def __init__(self, nodes, probe, log_dir, tag, params=None):
        self.nodes, self.probe, self.log_dir, self.tag = nodes, probe, log_dir, tag
        self.params = dict(params or {})
        self.diag = probe.listen_topic(topics.DIAGNOSTICS)
        self.pub = probe.publisher(topics.EXPERIENCE)
        self.start()

    def readers(self):
        return {bytes(info.endpoint_gid) for info in self.probe.node.get_subscriptions_info_by_topic(
            "/" + topics.EXPERIENCE.name)}

    def start(self):
        # A SIGKILLed reader stays on the graph until its DDS lease runs out: wait for a new one.
        old = self.readers()
        self.proc = self.nodes.start("reward_estimator", {"log_dir": self.log_dir, "batch": 10, "resume": True,
                                                          **self.params},
                                     tag=f"{self.tag}-{len(self.nodes.procs)}")
        self.probe.wait_for(lambda: self.readers() - old, 60, "the estimator's experience subscription")
        self.probe.wait_for(lambda: self.pub.get_subscription_count() >= 1, 60, "a matched estimator")

    def records(self):
        values = self.probe.diag(self.diag, "/reward_estimator")
        return int(values["records"]) if values else -1

    def feed(self, records):
        target = (self.records() if self.records() > 0 else 0) + len(records)
        for r in records:
            self.pub.publish(m.pack_experience(r))
        self.probe.wait_for(lambda: self.records() == target, 60, f"{target} records acknowledged")

    def update(self):
        return self.probe.call_trigger(topics.UPDATE_REWARD)


def test_sigkill_mid_session_loses_no_record_and_gives_the_same_theta(nodes, probe, tmp_path):
    records = session_records()
    cut = 35          # after the update at the 10th own step, before the next one

    expected = uninterrupted(records)

    # the run that is killed
    b = Estimator(nodes, probe, tmp_path / "killed", "b")
    b.feed(records[:cut])
    os.kill(b.proc.pid, signal.SIGKILL)
    assert b.proc.wait(timeout=30) == -signal.SIGKILL
    log = xlog.latest_session(tmp_path / "killed")
    with open(log, "ab") as f:               # as if it had died in the middle of the next write
        f.write(b'{"kind": "experience", "step": 35, "sta')
    probe.received.clear()
    b.start()
    probe.wait_for(lambda: b.records() == cut, 60, f"{cut} records reloaded")
    b.feed(records[cut:])
    got = b.update()

    assert got["records"] == expected["records"] == len(records)
    assert got["critiques"] == expected["critiques"]
    assert got["updates"] == expected["updates"]
    # a restored estimator plans its first fit from cold: θ to the optimiser's tolerance (docs/GUIDE.md, "Each estimator its own log")
    np.testing.assert_allclose(got["theta"], expected["theta"], rtol=0, atol=1e-7)
    assert "torn last line" in nodes.log(b.proc)
    loaded = xlog.load(log)
    assert [e.step for e in loaded.experience] == list(range(len(records)))
    assert loaded.warnings == []


def stop(est, probe):
    est.proc.send_signal(signal.SIGINT)
    est.proc.wait(timeout=30)
    probe.wait_for(lambda: est.pub.get_subscription_count() == 0, 60, "the estimator gone")
    probe.received.clear()


def test_a_session_resumed_under_other_defaults_keeps_its_own_parameters(nodes, probe, tmp_path):
    """A session recorded at ``demo_weight`` 1 (as is every session recorded before the demonstration
    weight: its record has none, which replays as 1) and resumed by an estimator at the default ¼ goes
    on fitting at 1, so that its replay still gives its live θ; the node says so."""
    records = session_records()
    expected = uninterrupted(records, demo_weight=1.0)

    b = Estimator(nodes, probe, tmp_path / "resumed", "q", params={"demo_weight": 1.0})
    b.feed(records[:35])
    stop(b, probe)
    b.params = {}                                    # the node's own default, ¼
    b.start()
    probe.wait_for(lambda: b.records() == 35, 60, "35 records reloaded")
    b.feed(records[35:])
    got = b.update()
    # a restored estimator plans its first fit from cold: θ to the optimiser's tolerance (docs/GUIDE.md, "Each estimator its own log")
    np.testing.assert_allclose(got["theta"], expected["theta"], rtol=0, atol=1e-7)
    assert "demo_weight 1.0 (this node: 0.25)" in nodes.log(b.proc)
    # ... and the default ¼ would have given another θ on these records
    assert not np.allclose(uninterrupted(records)["theta"], expected["theta"], atol=1e-3)


def test_reset_rotates_to_a_new_session_log_and_keeps_the_old_one(nodes, probe, tmp_path):
    est = Estimator(nodes, probe, tmp_path / "logs", "r")
    est.feed(session_records()[:5])
    first = xlog.latest_session(tmp_path / "logs")
    reply = probe.call_trigger(topics.RESET)
    assert reply["closed"] == str(first) and reply["log"] != str(first)
    probe.wait_for(lambda: est.records() == 0, 30, "an empty new session")
    assert len(xlog.load(first).experience) == 5
    assert xlog.load(reply["log"]).experience == []
    assert xlog.load(reply["log"]).header["first_step"] == 5

    # resumed while still empty, the new session knows where it begins
    stop(est, probe)
    est.start()
    probe.wait_for(lambda: (probe.diag(est.diag, "/reward_estimator") or {}).get("next step") == "5", 60,
                   "the new session resumed at step 5")

    # the learner's numbering goes on in the new session: no gap, nothing held or missed
    est.feed(session_records()[5:10])
    values = probe.diag(est.diag, "/reward_estimator")
    assert values["next step"] == "10" and "records missed" not in values and values.get("records held", "0") == "0"
    assert [e.step for e in xlog.load(reply["log"]).experience] == list(range(5, 10))


def test_a_log_whose_first_step_is_not_a_step_number_resumes_without_it(nodes, probe, tmp_path):
    import json

    world = GridWorld()
    header = {"id": None, "domain": world.name, "domain_file": world.spec.source,
              "domain_sha256": world.spec.sha256, "first_step": "five"}
    xlog.ExperienceLog.create(tmp_path / "logs", header).close()
    session = probe.listen_topic(topics.SESSION)
    est = Estimator(nodes, probe, tmp_path / "logs", "f")
    record = json.loads(probe.wait_for(lambda: probe.messages(session), 60, "the session")[-1].data)
    assert "first_step" not in record and record["next_step"] == 0
    assert "first_step 'five' is not a step number: ignored" in nodes.log(est.proc)
    est.feed(session_records()[:3])                  # and it goes on as a session from step 0


def grid_header(**extra):
    world = GridWorld()
    return dict({"id": None, "domain": world.name, "domain_file": world.spec.source,
                 "domain_sha256": world.spec.sha256}, **extra)


def test_an_estimator_resumes_only_its_own_sessions_and_never_a_log_another_one_writes(nodes, probe, tmp_path):
    """Two robots' estimators on one log_dir: each resumes the newest log its own node name wrote (the header's
    ``node``); a log another process holds open (its lock) is left alone and a new session begins."""
    logs = tmp_path / "logs"
    own = xlog.ExperienceLog.create(logs, grid_header(node="/robot2/reward_estimator"))
    own.append_experience(m.Experience(0, 1, 0, 2, m.NO_CRITIQUE, m.DEMONSTRATION))
    own.close()
    other = xlog.ExperienceLog.create(logs, grid_header(node="/robot1/reward_estimator"))   # newer
    other.close()
    before = other.path.read_bytes()
    robot2 = nodes.start("reward_estimator", {"log_dir": str(logs), "resume": True}, namespace="/robot2", tag="r2")
    probe.wait_for(lambda: f"resumed {own.path}: 1 records" in nodes.log(robot2), 60, "robot2 resuming its own log")
    assert other.path.read_bytes() == before

    held = xlog.ExperienceLog.create(tmp_path / "shared", grid_header())        # a root estimator's, kept open
    held_bytes = held.path.read_bytes()
    root = nodes.start("reward_estimator", {"log_dir": str(tmp_path / "shared"), "resume": True}, tag="root")
    probe.wait_for(lambda: "new session log" in nodes.log(root), 60, "a new session")
    assert f"{held.path}: in use by another estimator" in nodes.log(root)
    assert held.path.read_bytes() == held_bytes
    held.close()
    assert len(list((tmp_path / "shared").glob("session-*.jsonl"))) == 2


@pytest.mark.parametrize("parameters, problem", [
    ({"batch": 0}, "parameters.batch: expected an integer in 1..100000, got 0"),
    ({"beta": "5"}, "parameters.beta: expected a number in 0.001..1000, got '5'"),
    ({"batch_mode": "hours"}, "parameters.batch_mode: expected one of steps, critiques, got 'hours'"),
])
def test_a_log_whose_header_parameters_cannot_be_fitted_with_is_left_and_a_new_session_begins(
        nodes, probe, tmp_path, parameters, problem):
    logs = tmp_path / "logs"
    bad = xlog.ExperienceLog.create(logs, grid_header(parameters=parameters))
    bad.append_experience(m.Experience(0, 1, 0, 2, m.NO_CRITIQUE, m.DEMONSTRATION))
    bad.close()
    before = bad.path.read_bytes()
    est = nodes.start("reward_estimator", {"log_dir": str(logs), "resume": True}, tag="h")
    probe.wait_for(lambda: "new session log" in nodes.log(est), 60, "a new session")
    assert f"{bad.path}: header not usable: {problem}: starting a new session" in nodes.log(est)
    assert est.poll() is None and bad.path.read_bytes() == before
