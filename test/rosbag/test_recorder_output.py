"""What the recorder writes, read back without irldc_ros.bagio (ARCHITECTURE.md "Topics", irldc_ros_base.topics).

A bag recorded during the test from live publishers, checked against the contract and
against what the live graph reports: every session topic with its publisher's offered QoS
(the contract's reliability and durability), its type and the RIHS01 type hash rclpy announces; metadata.yaml
as Jazzy's rosbag2 writes it (version 9, ros_distro jazzy, counts, times, files); the
storage itself read by an independent reader (the sqlite3 tables by the stdlib, MCAP by
Foxglove's ``mcap``), its messages decoded by rclpy to what was sent.
"""

import json
import sqlite3
import time

import pytest
import yaml

from bag_helpers import spin_until, wait_recorded

pytestmark = pytest.mark.ros

SENT = {"irldc/experience": 12, "irldc/critique": 4, "irldc/decision": 5, "irldc/teacher_action": 3,
        "cmd_vel": 3, "irldc/mode": 1, "irldc/state": 1, "irldc/reward": 1, "irldc/policy": 1,
        "irldc/session": 1, "irldc/reward_map": 1}
BEST_EFFORT = ("odom", "epuck/pose")      # sensor data: published once, counted only if delivered


def contract_qos(topic):
    """The reliability and durability the contract gives ``topic``, as rosbag2 writes them."""
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    q = topic.qos
    return {"reliability": "best_effort" if q.reliability == ReliabilityPolicy.BEST_EFFORT else "reliable",
            "durability": "transient_local" if q.durability == DurabilityPolicy.TRANSIENT_LOCAL else "volatile"}


def offered(info):
    """A live publisher's offer (rclpy TopicEndpointInfo) as rosbag2 stores it (DDS reports no history: unknown)."""
    from irldc_ros import bag_qos
    return bag_qos.dump_offers([bag_qos.bag_qos(info.qos_profile)])[0]


def messages_for(name):
    import numpy as np
    from geometry_msgs.msg import PoseStamped, Twist
    from nav_msgs.msg import Odometry
    from std_msgs.msg import Int32, String, UInt8
    from visualization_msgs.msg import MarkerArray
    from irldc_ros import messages as m
    feats = ["ground", "puddle", "grass", "obstacle", "goal"]
    make = {
        "irldc/experience": lambda i: m.pack_experience(m.Experience(i, i, i % 5, i + 1, (1, -1, 0)[i % 3], 1)),
        "irldc/critique": lambda i: m.pack_critique(m.Critique(i, (1, -1)[i % 2])),
        "irldc/decision": lambda i: m.pack_decision(m.Decision(i, 10 + i, i % 5)),
        "irldc/teacher_action": lambda i: UInt8(data=i),
        "cmd_vel": lambda i: Twist(),
        "irldc/mode": lambda i: m.pack_mode("demonstrate"),
        "irldc/state": lambda i: Int32(data=42),
        "irldc/reward": lambda i: m.pack_reward(np.arange(5.0), feats),
        "irldc/policy": lambda i: m.pack_policy([[0.2] * 5] * 100),
        "irldc/session": lambda i: String(data=json.dumps({"id": "recorder-test", "domain": "grid_10x10"})),
        "irldc/reward_map": lambda i: MarkerArray(),
        "odom": lambda i: Odometry(),
        "epuck/pose": lambda i: PoseStamped(),
    }[name]
    return [make(i) for i in range(SENT.get(name, 1))]


def record(node, processes, tmp_path, storage):
    """Publish every session topic once matched, stop the recorder; (bag dir, live info, sent, t0, t1)."""
    from irldc_ros_base import topics
    bag_path = tmp_path / "bag"
    rec = processes("recorder", "-o", bag_path, "-s", storage, "--flush-period", "0.1",
                    log=tmp_path / "recorder.log")
    session = [t for t in topics.ALL if t is not topics.DIAGNOSTICS]
    pubs = {t.name: topics.publisher(node, t) for t in session}
    assert spin_until(node, lambda: all(p.get_subscription_count() > 0 for p in pubs.values()), 30), \
        "the recorder never subscribed: " + (tmp_path / "recorder.log").read_text()
    t0 = time.time_ns()
    sent = {}
    for t in session:
        sent[t.name] = messages_for(t.name)
        for msg in sent[t.name]:
            pubs[t.name].publish(msg)
    assert wait_recorded(node, sum(SENT.values())), "the recorder's diagnostics never counted every message sent"
    live = {t.name: node.get_publishers_info_by_topic("/" + t.name)[0] for t in session}
    assert rec.stop() == 0, (tmp_path / "recorder.log").read_text()
    # The contract's publishers offer what the recorder asked for from the start: nothing to re-adapt.
    assert "re-subscribing" not in (tmp_path / "recorder.log").read_text()
    return bag_path, live, sent, t0, time.time_ns()


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_recorded_bag_has_the_contract_qos_the_live_type_hashes_and_jazzy_metadata(node, processes, tmp_path,
                                                                                     storage):
    from irldc_ros_base import topics
    bag_path, live, sent, t0, t1 = record(node, processes, tmp_path, storage)
    info = yaml.safe_load((bag_path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == storage and info["ros_distro"] == "jazzy"
    by_name = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    session = [t for t in topics.ALL if t is not topics.DIAGNOSTICS]
    assert set(by_name) == {"/" + t.name for t in session}
    for t in session:
        entry = by_name["/" + t.name]
        meta = entry["topic_metadata"]
        module, cls = t.type.__module__.split(".")[0], t.type.__name__
        assert meta["type"] == f"{module}/msg/{cls}" and meta["serialization_format"] == "cdr", t.name
        assert meta["type_description_hash"] == str(live[t.name].topic_type_hash), t.name
        qos, = meta["offered_qos_profiles"]         # one publisher: its offer, as Jazzy's recorder stores it
        assert qos == offered(live[t.name]) and qos["history"] == "unknown", t.name
        assert {k: qos[k] for k in ("reliability", "durability")} == contract_qos(t), t.name
        if t.name in BEST_EFFORT:
            assert entry["message_count"] <= 1
        else:
            assert entry["message_count"] == SENT[t.name], t.name
    total = sum(t["message_count"] for t in by_name.values())
    assert info["message_count"] == total >= sum(SENT.values())
    start, duration = info["starting_time"]["nanoseconds_since_epoch"], info["duration"]["nanoseconds"]
    assert t0 <= start <= start + duration <= t1                  # reception times on the node clock
    file, = info["files"]
    assert info["relative_file_paths"] == [file["path"]] and (bag_path / file["path"]).is_file()
    assert file["message_count"] == total and file["starting_time"]["nanoseconds_since_epoch"] == start


def test_an_sqlite3_bag_read_by_sqlite_holds_jazzys_tables_and_the_sent_messages(node, processes, tmp_path):
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Int32MultiArray
    bag_path, live, sent, _, _ = record(node, processes, tmp_path, "sqlite3")
    info = yaml.safe_load((bag_path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    db = sqlite3.connect(f"file:{bag_path / info['relative_file_paths'][0]}?mode=ro", uri=True)
    try:
        (schema_version, distro), = db.execute("SELECT schema_version, ros_distro FROM schema").fetchall()
        assert distro == "jazzy" and schema_version >= 4
        topics = {name: (tid, typ, fmt, yaml.safe_load(qos), digest) for tid, name, typ, fmt, qos, digest in
                  db.execute("SELECT id, name, type, serialization_format, offered_qos_profiles, "
                             "type_description_hash FROM topics")}
        for t in info["topics_with_message_count"]:
            meta = t["topic_metadata"]
            _, typ, fmt, qos, digest = topics[meta["name"]]
            assert (typ, fmt, digest) == (meta["type"], "cdr", meta["type_description_hash"])
            assert qos == meta["offered_qos_profiles"]
        (stored,), = db.execute("SELECT metadata FROM metadata").fetchall()
        assert yaml.safe_load(stored)["ros_distro"] == "jazzy"
        rows = db.execute("SELECT timestamp, data FROM messages WHERE topic_id = ? ORDER BY id",
                          (topics["/irldc/experience"][0],)).fetchall()
    finally:
        db.close()
    got = [list(deserialize_message(bytes(data), Int32MultiArray).data) for _, data in rows]
    assert got == [list(msg.data) for msg in sent["irldc/experience"]]
    stamps = [ts for ts, _ in rows]
    assert stamps == sorted(stamps)


def test_an_mcap_bag_read_by_foxglove_mcap_has_indexed_chunks_and_the_contract_per_channel(node, processes,
                                                                                          tmp_path):
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Int32MultiArray
    bag_path, live, sent, _, _ = record(node, processes, tmp_path, "mcap")
    info = yaml.safe_load((bag_path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    with open(bag_path / info["relative_file_paths"][0], "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        by_topic = {c.topic: c for c in summary.channels.values()}
        for t in info["topics_with_message_count"]:
            meta = t["topic_metadata"]
            if not t["message_count"]:
                assert meta["name"] not in by_topic      # a channel is written with its first message
                continue
            channel = by_topic[meta["name"]]
            assert channel.message_encoding == "cdr" and summary.schemas[channel.schema_id].name == meta["type"]
            assert yaml.safe_load(channel.metadata["offered_qos_profiles"]) == meta["offered_qos_profiles"]
            assert channel.metadata.get("topic_type_hash") == meta["type_description_hash"], meta["name"]
        assert summary.statistics.message_count == info["message_count"]
        for chunk in summary.chunk_indexes:      # every chunk indexes its messages (readable in time order)
            assert chunk.message_index_offsets, f"a chunk without messages or message index: {chunk}"
        embedded = {m.name: m.metadata for m in reader.iter_metadata()}
        assert yaml.safe_load(embedded["rosbag2"]["serialized_metadata"])["ros_distro"] == "jazzy"
        experience = [list(deserialize_message(msg.data, Int32MultiArray).data)
                      for _, channel, msg in reader.iter_messages(topics=["/irldc/experience"], log_time_order=True)]
    assert experience == [list(msg.data) for msg in sent["irldc/experience"]]
