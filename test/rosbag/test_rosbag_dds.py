"""The recorder and the player over real DDS, and offline re-estimation against the live estimator."""

import json
import signal
import time

import numpy as np
import pytest

from bag_helpers import BAGS, spin_until, wait_recorded

pytestmark = pytest.mark.ros


def experience_msgs(n):
    from irldc_ros import messages as m
    # demonstrations along the bottom row of the 10x10 grid, then critiqued own steps
    return [m.pack_experience(m.Experience(i, i % 10, 3, (i + 1) % 10, 0 if i < n // 2 else (1 if i % 3 else -1),
                                           0 if i < n // 2 else 1)) for i in range(n)]


def publish_session(node, n_records):
    from std_msgs.msg import String
    from irldc_ros import messages as m
    from irldc_ros_base import topics
    pubs = {t.name: topics.publisher(node, t) for t in (topics.SESSION, topics.MODE, topics.EXPERIENCE, topics.REWARD)}
    assert spin_until(node, lambda: all(p.get_subscription_count() > 0 for p in pubs.values())), \
        "the recorder never subscribed"
    pubs[topics.SESSION.name].publish(String(data=json.dumps({"id": "test", "domain": "grid_10x10"})))
    pubs[topics.MODE.name].publish(m.pack_mode("demonstrate"))
    for msg in experience_msgs(n_records):
        pubs[topics.EXPERIENCE.name].publish(msg)
    pubs[topics.REWARD.name].publish(m.pack_reward(np.arange(5.0), ["ground", "puddle", "grass", "obstacle", "goal"]))
    return pubs


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_recorder_writes_the_session_topics_with_their_jazzy_type_hashes(node, processes, tmp_path, storage):
    from irldc_ros.bagio import open_bag
    bag_path = tmp_path / "bag"
    rec = processes("recorder", "-o", bag_path, "-s", storage, log=tmp_path / "recorder.log")
    pubs = publish_session(node, 20)
    live_hash = str(node.get_publishers_info_by_topic("/irldc/experience")[0].topic_type_hash)
    assert wait_recorded(node, 20 + 3), "the recorder never counted the 23 messages sent"
    assert rec.stop() == 0
    bag = open_bag(bag_path)
    counts = {t: sum(msg.topic == t for msg in bag.messages) for t in bag.topics}
    assert bag.storage == storage and bag.finished
    assert counts["/irldc/experience"] == 20 and counts["/irldc/session"] == 1 and counts["/irldc/reward"] == 1
    meta = (bag_path / "metadata.yaml").read_text()
    assert "ros_distro: jazzy" in meta and f"type_description_hash: {live_hash}" in meta
    del pubs


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_killed_recorder_leaves_a_bag_readable_up_to_its_last_flush(node, processes, tmp_path, storage):
    from irldc_ros.bagio import BagError, deserialize, open_bag
    bag_path = tmp_path / "bag"
    rec = processes("recorder", "-o", bag_path, "-s", storage, log=tmp_path / "recorder.log")
    pubs = publish_session(node, 30)

    def recorded():
        try:
            return sum(msg.topic == "/irldc/experience" for msg in open_bag(bag_path).messages)
        except BagError:
            return 0

    deadline = time.monotonic() + 15
    while recorded() < 30 and time.monotonic() < deadline:   # flushed as it goes, while recording
        time.sleep(0.2)
    rec.stop(signal.SIGKILL)
    bag = open_bag(bag_path)
    assert not bag.finished
    steps = [int(deserialize(bag.path, msg).data[0]) for msg in bag.messages if msg.topic == "/irldc/experience"]
    assert steps == list(range(30))
    del pubs


def test_player_replays_every_record_in_order_under_a_remapped_name(node, processes, tmp_path):
    from irldc_ros_base import topics
    from irldc_ros.bagio import deserialize, open_bag
    got = []
    node.create_subscription(topics.EXPERIENCE.type, "replayed/experience", lambda msg: got.append(list(msg.data)),
                             topics.EXPERIENCE.qos)
    player = processes("player", BAGS / "grid_short", "--as-fast-as-possible", "--remap",
                       "irldc/experience:=replayed/experience", "--wait-for", "replayed/experience",
                       log=tmp_path / "player.log")
    bag = open_bag(BAGS / "grid_short")
    want = [deserialize(bag.path, msg).data.tolist() for msg in bag.messages if msg.topic == "/irldc/experience"]
    assert spin_until(node, lambda: len(got) >= len(want), timeout=30), (tmp_path / "player.log").read_text()
    assert got == want
    assert player.proc.wait(timeout=15) == 0


def test_player_keeps_the_recorded_timing_scaled_by_rate_from_the_start_offset(node, processes, tmp_path):
    from irldc_ros_base import topics
    from irldc_ros.bagio import deserialize, open_bag
    bag = open_bag(BAGS / "grid_short")
    t0 = bag.messages[0].t_ns
    exp = [msg.t_ns for msg in bag.messages if msg.topic == "/irldc/experience"]
    mode_times = [msg.t_ns for msg in bag.messages if msg.topic == "/irldc/mode"]
    set_before = max(t for t in mode_times if t < exp[0])
    offset = ((set_before + exp[0]) / 2 - t0) / 1e9     # after the mode was set, before the first record
    later_modes = [deserialize(bag.path, msg).data for msg in bag.messages
                   if msg.topic == "/irldc/mode" and msg.t_ns > set_before]
    rate = 0.25
    arrivals, modes = [], []
    topics.subscription(node, topics.EXPERIENCE, lambda msg: arrivals.append(time.monotonic()))
    topics.subscription(node, topics.MODE, lambda msg: modes.append(msg.data))
    processes("player", BAGS / "grid_short", "--rate", rate, "--start-offset", offset,
              "--wait-for", "irldc/experience", log=tmp_path / "player.log")
    assert spin_until(node, lambda: len(arrivals) == len(exp), timeout=30), (tmp_path / "player.log").read_text()
    span, recorded = arrivals[-1] - arrivals[0], (exp[-1] - exp[0]) / 1e9
    assert 0.8 * recorded / rate <= span <= 1.5 * recorded / rate + 0.5
    assert modes == later_modes     # the mode set before the offset is not played, those after it are


# (bag, playback rate): the arena session ran on sim time, faster than the wall clock; the order of the
# experience stream (records and the learner's mode changes) is all that decides the updates, so any rate works.
LIVE_REPLAYS = [("grid_good", 1.0), ("arena_a", 4.0)]


@pytest.mark.parametrize("name, rate", LIVE_REPLAYS)
def test_offline_estimate_equals_the_live_estimator_fed_the_same_bag(node, processes, tmp_path, replayed, name, rate):
    """Equal means: the same records, pairs, critiques and number of updates, and the same θ bit for bit —
    the live node and irldc-replay drive one Estimator (irldc_core.estimator) on the same ordered stream,
    with the fit's parameters (restarts, seed, ...) the session record names. The arena estimator plans
    on the §7 transition model the session record names, as offline."""
    from std_srvs.srv import Trigger
    from irldc_core.estimator import PARAMETERS
    from irldc_ros_base import topics
    from irldc_ros_base.diagnostics import status_values
    offline = replayed(BAGS / name)
    p = offline["parameters"]
    model = ["-p", f"transition_model:={offline['transition_model']}"] if offline["transition_model"] else []
    fit = [a for spec in PARAMETERS for a in ("-p", f"{spec.name}:={p[spec.name]}")]
    processes("reward_estimator", "--ros-args", "-p", f"domain_file:={offline['domain_file']}", *fit,
              "-p", f"log_dir:={tmp_path / 'logs'}", "-p", "resume:=false", *model, log=tmp_path / "estimator.log")
    from irldc_ros.bagio import open_bag
    bag = open_bag(BAGS / name)
    first_mode = next(msg.t_ns for msg in bag.messages if msg.topic == "/irldc/mode")
    # the idle start is not played (a recorder on sim time stamps what came before the first /clock 0)
    offset = max(0.0, (first_mode - bag.messages[0].t_ns) / 1e9 - 0.1)
    player = processes("player", BAGS / name, "--topics", "irldc/experience", "irldc/mode", "--rate", rate,
                       "--start-offset", offset, "--wait-for", "irldc/experience", log=tmp_path / "player.log")
    assert player.proc.wait(timeout=90) == 0, (tmp_path / "player.log").read_text()
    held = {}
    topics.subscription(node, topics.DIAGNOSTICS,
                        lambda msg: held.update(status_values(msg, "reward_estimator") or {}))
    assert spin_until(node, lambda: int(held.get("records", -1)) == offline["records"], timeout=120), held
    client = node.create_client(Trigger, topics.UPDATE_REWARD)      # the final update, on the full buffer
    assert client.wait_for_service(timeout_sec=20)
    future = client.call_async(Trigger.Request())
    assert spin_until(node, future.done, timeout=60)
    online = json.loads(future.result().message)
    assert (online["records"], online["pairs"], online["critiques"], online["updates"]) == \
        (offline["records"], offline["pairs"], offline["critiques"], offline["updates"])
    gap = np.max(np.abs(np.subtract(online["theta"], offline["theta"])))
    print(f"{name}: offline vs live estimator: max |Δθ| = {gap:.3g}")
    assert online["theta"] == offline["theta"]
