"""The session bag writer and reader: rosbag2 metadata a Jazzy ``ros2 bag info`` reads, flushing, recovery."""

import os
import subprocess
import sys

import pytest
import yaml

from bag_helpers import BAGS

WRITE_AND_DIE = """
import os, sys
from rclpy.serialization import serialize_message
from irldc_ros import bagio, messages as m
bag = bagio.SessionBagWriter(sys.argv[1], sys.argv[2])
qos = bagio.bag_qos(bagio.CONTRACT["irldc/experience"].qos)
bag.add_topic("/irldc/experience", "std_msgs/msg/Int32MultiArray", qos)
for i in range(25):
    bag.write("/irldc/experience", 1000 + i, serialize_message(m.pack_experience(m.Experience(i, i, 0, i, 0, 0))))
    if i % 10 == 9:
        bag.flush(sync=i == 9)          # records 0..9 fully flushed, 10..19 handed to the OS
os._exit(9)                              # killed: 20..24 were never flushed
"""


def steps(bag):
    from irldc_ros.bagio import deserialize
    return [int(deserialize(bag.path, msg).data[0]) for msg in bag.messages if msg.topic == "/irldc/experience"]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_writer_killed_mid_session_leaves_every_flushed_record_readable(tmp_path, storage):
    from irldc_ros.bagio import open_bag
    path = tmp_path / "bag"
    proc = subprocess.run([sys.executable, "-c", WRITE_AND_DIE, str(path), storage], capture_output=True, text=True)
    assert proc.returncode == 9, proc.stderr
    bag = open_bag(path)
    assert not bag.finished and steps(bag) == list(range(20))


def test_metadata_is_version_9_with_the_fields_a_jazzy_ros2_bag_info_decodes():
    """rosbag2_storage's yaml.hpp reads these keys with these types (custom_data as a string map)."""
    info = yaml.safe_load((BAGS / "grid_good" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap" and info["ros_distro"] == "jazzy"
    assert info["relative_file_paths"] == ["grid_good.mcap"] and info["files"][0]["path"] == "grid_good.mcap"
    assert isinstance(info["custom_data"], dict) and all(isinstance(v, str) for v in info["custom_data"].values())
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    assert info["message_count"] == sum(t["message_count"] for t in info["topics_with_message_count"])
    for topic in info["topics_with_message_count"]:
        meta = topic["topic_metadata"]
        assert meta["serialization_format"] == "cdr" and meta["type_description_hash"].startswith("RIHS01_")
        qos, = meta["offered_qos_profiles"]
        assert qos["reliability"] in ("reliable", "best_effort") and qos["history"] in ("keep_last", "keep_all")
        assert set(qos) == {"history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
                            "liveliness_lease_duration", "avoid_ros_namespace_conventions"}


def test_type_hashes_in_the_bag_are_those_of_the_jazzy_interfaces():
    from irldc_ros.bagio import typestore
    store = typestore()
    info = yaml.safe_load((BAGS / "grid_good" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    for topic in info["topics_with_message_count"]:
        meta = topic["topic_metadata"]
        assert meta["type_description_hash"] == store.hash_rihs01(meta["type"])


def test_the_contract_qos_is_what_the_bag_offers():
    from irldc_ros.bagio import open_bag
    from rosbags.interfaces import QosDurability, QosHistory
    bag = open_bag(BAGS / "grid_good")
    assert bag.qos["/irldc/experience"][0].history == QosHistory.KEEP_ALL
    assert bag.qos["/irldc/session"][0].durability == QosDurability.TRANSIENT_LOCAL


def test_a_truncated_finished_bag_is_reported_as_truncated():
    from irldc_ros.bagio import BagError, open_bag
    with pytest.raises(BagError, match=r"truncated: metadata.yaml lists 122 messages, the mcap file holds \d+"):
        open_bag(BAGS / "truncated")


def test_garbage_in_the_storage_file_is_a_bag_error_not_a_crash(tmp_path):
    from irldc_ros.bagio import BagError, open_bag
    import shutil
    bag = tmp_path / "grid_short_sqlite3"
    shutil.copytree(BAGS / "grid_short_sqlite3", bag)
    db = bag / "grid_short_sqlite3.db3"
    db.write_bytes(os.urandom(db.stat().st_size))
    with pytest.raises(BagError, match="unreadable sqlite3 storage"):
        open_bag(bag)


def test_an_mcap_cut_anywhere_reads_to_its_last_whole_chunk(tmp_path):
    """Killed at any byte: the reader keeps the messages of the chunks that are whole (a chunk per flush), never
    fewer as the cut moves on, never a traceback, and all of them once the last chunk is whole."""
    import shutil
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    from irldc_ros.bagio import SessionBagWriter, bag_qos, open_bag
    writer = SessionBagWriter(tmp_path / "live", "mcap")
    writer.add_topic("/chatter", "std_msgs/msg/String", bag_qos(10))
    for i in range(40):
        writer.write("/chatter", 10**9 + i, serialize_message(String(data="x" * (i % 7) * 50)))
        if i % 4 == 3:
            writer.flush(sync=i == 3)           # metadata.yaml: in progress, listing the first 4
    whole = (tmp_path / "live" / "live.mcap").read_bytes()     # as a kill would leave it: no summary, no footer
    bag = tmp_path / "cut"
    shutil.copytree(tmp_path / "live", bag)
    (bag / "live.mcap").unlink()
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())
    meta["rosbag2_bagfile_information"]["message_count"] = 0
    meta["rosbag2_bagfile_information"]["relative_file_paths"] = ["cut.mcap"]
    (bag / "metadata.yaml").write_text(yaml.safe_dump(meta))
    counts = []
    for cut in range(8, len(whole) + 1, 23):
        (bag / "cut.mcap").write_bytes(whole[:cut])
        read = open_bag(bag)
        assert not read.finished and all(m.t_ns == 10**9 + i for i, m in enumerate(read.messages))
        counts.append(len(read.messages))
    (bag / "cut.mcap").write_bytes(whole)
    assert len(open_bag(bag).messages) == 40
    assert counts == sorted(counts) and counts[0] == 0 and set(counts) == {0, 4, 8, 12, 16, 20, 24, 28, 32, 36, 40}
