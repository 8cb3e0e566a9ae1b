"""QoS as rosbag2 stores, requests and offers it (rosbag2_storage qos.cpp of Jazzy), without DDS."""

import pytest
import yaml
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import QosDurability, QosHistory, QosReliability

from bag_helpers import BAGS

from irldc_ros import bag_qos
from irldc_ros_base import topics

RE, BE = ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT
TL, VO = DurabilityPolicy.TRANSIENT_LOCAL, DurabilityPolicy.VOLATILE


def offer(reliability, durability, history=HistoryPolicy.UNKNOWN, depth=0):
    return QoSProfile(history=history, depth=depth, reliability=reliability, durability=durability)


def stored(name, topic):
    meta = yaml.safe_load((BAGS / "rosbag2" / name / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    tm, = [t["topic_metadata"] for t in meta["topics_with_message_count"] if t["topic_metadata"]["name"] == topic]
    return tm["offered_qos_profiles"]


def test_offers_parse_in_every_format_rosbag2_wrote():
    v4 = bag_qos.parse_offers(stored("mcap_talker", "/rosout"))            # a YAML string of enum numbers
    assert [(q.history, q.reliability, q.durability, q.lifespan) for q in v4] == [
        (QosHistory.UNKNOWN, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, (10, 0))]
    assert bag_qos.parse_offers(stored("mcap_wbag", "AAA")) == []          # '': no offers
    v8, = bag_qos.parse_offers(stored("mcap_bag_with_topics_and_service_events", "/test_topic1"))
    assert v8.deadline == bag_qos.INFINITE
    v9 = yaml.safe_load((BAGS / "grid_good" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    experience, = [t["topic_metadata"]["offered_qos_profiles"] for t in v9["topics_with_message_count"]
                   if t["topic_metadata"]["name"] == "/irldc/experience"]
    parsed = bag_qos.parse_offers(experience)                               # a list with the policies' names
    assert parsed[0].history == QosHistory.KEEP_ALL and bag_qos.dump_offers(parsed) == experience


def test_foxy_infinite_durations_are_infinite():
    foxy = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 2147483647\n" \
           "    nsec: 4294967295\n  lifespan:\n    sec: 0\n    nsec: 0\n  liveliness: 1\n" \
           "  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n  avoid_ros_namespace_conventions: false"
    q, = bag_qos.parse_offers(foxy)
    assert q.deadline == bag_qos.INFINITE and q.lifespan == bag_qos.ZERO


@pytest.mark.parametrize("bad, problem", [
    ("- history: 7\n", "history: 7 is not a QoS history policy"), ("[1]", "expected a list of QoS profiles"),
    ("- {history: keep_last}", "a profile has no reliability"), ("{[", "not valid YAML")])
def test_a_bad_offer_says_what(bad, problem):
    with pytest.raises(bag_qos.QosError, match=problem):
        bag_qos.parse_offers(bad)


@pytest.mark.parametrize("offers, want", [
    ([], (RE, VO)), ([offer(RE, VO)], (RE, VO)), ([offer(RE, TL)], (RE, TL)), ([offer(BE, VO)], (BE, VO)),
    ([offer(BE, TL)], (BE, TL)), ([offer(RE, TL), offer(BE, TL)], (BE, TL)), ([offer(RE, TL), offer(RE, VO)], (RE, VO)),
    ([offer(RE, TL), offer(BE, VO)], (BE, VO))])
def test_the_recorder_requests_what_matches_every_offer(offers, want):
    q = bag_qos.adapt_request_to_offers(offers)
    assert (q.reliability, q.durability) == want and q.depth >= bag_qos.READER_DEPTH


def test_a_keep_all_contract_topic_is_requested_keep_all_whatever_dds_reports():
    q = bag_qos.adapt_request_to_offers([offer(RE, VO)], topics.EXPERIENCE.qos)
    assert q.history == HistoryPolicy.KEEP_ALL
    assert bag_qos.adapt_request_to_offers([offer(RE, VO)]).history == HistoryPolicy.KEEP_LAST


def test_the_player_offers_the_recorded_profile_when_the_offers_agree_else_the_default():
    same = [bag_qos.bag_qos(offer(BE, TL)), bag_qos.bag_qos(offer(BE, TL))]
    q, warning = bag_qos.adapt_offer_to_recorded_offers(same)
    assert (q.reliability, q.durability, q.history, q.depth) == (BE, TL, HistoryPolicy.KEEP_LAST, 10) and not warning
    q, warning = bag_qos.adapt_offer_to_recorded_offers(bag_qos.parse_offers(stored("mcap_convert_a", "a_empty")))
    assert (q.reliability, q.durability) == (RE, VO) and "different QoS" in warning
    q, _ = bag_qos.adapt_offer_to_recorded_offers([bag_qos.bag_qos(offer(RE, VO))], topics.EXPERIENCE.qos)
    assert q.history == HistoryPolicy.KEEP_ALL             # the contract's history where DDS did not tell it
    assert bag_qos.adapt_offer_to_recorded_offers([])[0].reliability == RE


def test_the_player_republishes_a_foreign_bag_with_its_recorded_offer_and_a_session_with_the_contracts_history():
    from irldc_ros import bagio, player
    talker = bagio.open_bag(BAGS / "rosbag2" / "mcap_talker")
    q, warning = player.publisher_qos(talker, "/rosout", "rcl_interfaces/msg/Log")
    assert (q.reliability, q.durability, q.history, q.depth, q.lifespan.nanoseconds) == (
        RE, TL, HistoryPolicy.KEEP_LAST, 10, 10 * 10**9) and warning is None
    wbag = bagio.open_bag(BAGS / "rosbag2" / "mcap_wbag")          # no offers stored: rosbag2's default offer
    q, _ = player.publisher_qos(wbag, "AAA", "std_msgs/msg/String")
    assert (q.reliability, q.durability, q.depth) == (RE, VO, 10)
    session = bagio.open_bag(BAGS / "grid_good")
    q, _ = player.publisher_qos(session, "/irldc/experience", "std_msgs/msg/Int32MultiArray")
    assert q.history == HistoryPolicy.KEEP_ALL and q.reliability == RE
    q, _ = player.publisher_qos(session, "/irldc/session", "std_msgs/msg/String")
    assert q.durability == TL
