"""Bags rosbag2 itself wrote (test/bags/rosbag2/, from ros2/rosbag2): read whole, played with the skips named.

Reading is checked against Foxglove's ``mcap`` reader (an independent reader of the same files); the player
runs in-process on a private ROS_DOMAIN_ID (publishers only: no subscriber needed to play).
"""

import yaml
import pytest
from mcap.reader import make_reader

from bag_helpers import BAGS

from irldc_ros import bagio, player

ROSBAG2 = BAGS / "rosbag2"
VENDORED = sorted(p.name for p in ROSBAG2.iterdir() if p.is_dir())
INSTALLED = {"std_msgs/msg/String", "rcl_interfaces/msg/Log", "rcl_interfaces/msg/ParameterEvent"}


def metadata(name):
    return yaml.safe_load((ROSBAG2 / name / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def test_the_vendored_bags_span_metadata_versions_4_to_8_both_storages_a_split_bag_and_service_events():
    infos = {name: metadata(name) for name in VENDORED}
    assert {i["version"] for i in infos.values()} == {4, 5, 6, 7, 8}
    assert {i["storage_identifier"] for i in infos.values()} == {"mcap", "sqlite3"}
    assert len(infos["mcap_wbag"]["relative_file_paths"]) == 5
    assert any("/srv/" in t["topic_metadata"]["type"] for t in infos["mcap_bag_with_topics_and_service_events"]
               ["topics_with_message_count"])


@pytest.mark.parametrize("name", VENDORED)
def test_every_vendored_bag_reads_every_message_its_metadata_lists(name):
    meta = metadata(name)
    bag = bagio.open_bag(ROSBAG2 / name)
    assert bag.finished and bag.version == meta["version"]
    assert len(bag.messages) == meta["message_count"] == bag.metadata_count
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert {t: sum(m.topic == t for m in bag.messages) for t in counts} == counts
    assert [m.t_ns for m in bag.messages] == sorted(m.t_ns for m in bag.messages)
    if bag.storage == "mcap":                       # the same messages as Foxglove's reader, file by file
        theirs = []
        for path in bag.files:
            with open(path, "rb") as f:
                theirs += [(c.topic, m.log_time, bytes(m.data)) for _s, c, m in make_reader(f).iter_messages()]
        assert sorted(theirs) == sorted((m.topic, m.t_ns, m.raw) for m in bag.messages)


def test_a_channel_qos_unlike_metadata_yaml_loses_no_message_and_the_foxy_infinity_is_infinite():
    bag = bagio.open_bag(ROSBAG2 / "mcap_talker")
    assert len(bag.messages) == 20
    with open(ROSBAG2 / "mcap_talker" / "talker.mcap", "rb") as f:
        channel = next(c for c in make_reader(f).get_summary().channels.values() if c.topic == "/topic")
    assert "2147483647" in channel.metadata["offered_qos_profiles"]
    bare = bagio.open_bag(ROSBAG2 / "mcap_talker" / "talker.mcap")        # its QoS from the channels
    assert bare.qos["/topic"][0].deadline == (9223372036, 854775807)      # Fast DDS' Foxy "infinite"


def test_a_bare_mcap_file_reads_as_its_bag_directory_does():
    for folder, file in ((ROSBAG2 / "mcap_talker", "talker.mcap"), (BAGS / "grid_short", "grid_short.mcap"),
                         (ROSBAG2 / "mcap_bag_with_topics_and_service_events",
                          "bag_with_topics_and_service_events.mcap")):
        whole, bare = bagio.open_bag(folder), bagio.open_bag(folder / file)
        assert bare.messages == whole.messages and set(bare.topics) <= set(whole.topics)
    assert bagio.open_bag(ROSBAG2 / "mcap_bag_with_topics_and_service_events" /
                          "bag_with_topics_and_service_events.mcap").version == 8      # its embedded metadata


def test_a_missing_file_of_a_split_bag_is_one_line_naming_it(tmp_path):
    import shutil
    bag = tmp_path / "wbag"
    shutil.copytree(ROSBAG2 / "mcap_wbag", bag)
    (bag / "wbag_3.mcap").unlink()
    with pytest.raises(bagio.BagError, match=r"wbag: storage file wbag_3.mcap is missing$"):
        bagio.open_bag(bag)


@pytest.mark.parametrize("name", VENDORED)
def test_every_vendored_bag_plays_its_installed_topics_and_names_each_skipped_one(name, ros_domain, capfd):
    bag = bagio.open_bag(ROSBAG2 / name)
    assert player.main(["player", str(ROSBAG2 / name), "--as-fast-as-possible", "--no-progress"]) == 0
    err = capfd.readouterr().err
    skips = sorted(line for line in err.splitlines() if line.startswith("player: skipping "))
    expected = sorted(t for t, msgtype in bag.topics.items() if bagio.normal_type(msgtype) not in INSTALLED)
    assert [line.split()[2].rstrip(":") for line in skips] == expected
    for line in skips:
        topic = line.split()[2].rstrip(":")
        assert ("service event" in line) == ("/srv/" in bag.topics[topic]) and bag.topics[topic] in line
    played = sum(bagio.normal_type(m.msgtype) in INSTALLED for m in bag.messages)
    assert f"played {played} messages on {len(bag.topics) - len(skips)} topics" in err
    assert "Traceback" not in err


def test_an_offset_past_the_end_says_so_and_fails(ros_domain, capfd):
    assert player.main(["player", str(ROSBAG2 / "mcap_wbag"), "--start-offset", "30", "--no-progress"]) == 1
    err = capfd.readouterr().err.strip().splitlines()
    assert err == [f"player: {ROSBAG2 / 'mcap_wbag'}: --start-offset 30 s selects no message: the bag is 0.000 s "
                   "long, its last message to play at 0.000 s"]


def test_irldc_replay_of_a_bag_without_irldc_topics_says_so_first(capsys):
    from irldc_ros import replay
    assert replay.main([str(ROSBAG2 / "mcap_wbag"), "--json", "-", "--no-progress"]) == 1
    assert capsys.readouterr().err.strip().splitlines() == [
        f"irldc-replay: {ROSBAG2 / 'mcap_wbag'}: no irldc/experience topic: not a teaching-session recording "
        "(its topics: AAA, BBB, CCC, DDD, EEE, ...)"]


@pytest.mark.parametrize("content, problem", [
    (b"\0" * 64, "garbage.mcap is not an MCAP file"),
    (b"\x89MCAP0\r\n" + bytes(range(256)) * 4, "no whole MCAP record after its magic"),
    (None, "garbage.mcap is missing")])
def test_a_bare_file_that_is_no_mcap_is_one_line(tmp_path, content, problem):
    path = tmp_path / "garbage.mcap"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(bagio.BagError, match=problem) as info:
        bagio.open_bag(path)
    assert str(info.value).startswith(f"{path}: ") and "\n" not in str(info.value)
