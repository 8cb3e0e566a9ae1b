"""The recorder's QoS adapts to the publishers offering (rosbag2_transport's adapt_request_to_offers), over DDS.

Publishers of every reliability × durability combination, on topics outside the contract (``--topics``) and
on contract topics offering other QoS than the contract's (a best-effort ``cmd_vel``, a volatile
``irldc/mode``: issue 31 found both recorded with 0 messages). Each loses no message, the bag stores
each publisher's offer, and a publisher joining with an incompatible offer makes the recorder
re-subscribe without losing or doubling a message.
"""

import time

import pytest
import yaml

from bag_helpers import spin_until, wait_recorded

pytestmark = pytest.mark.ros

N = 20


def profile(reliable, latched, depth=N):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def test_every_qos_combination_is_recorded_whole_with_its_offers_and_a_new_offer_re_adapts(node, processes,
                                                                                         tmp_path):
    from geometry_msgs.msg import Twist
    from std_msgs.msg import String
    from irldc_ros.bagio import open_bag
    combos = {f"/qos/{'re' if r else 'be'}_{'tl' if d else 'vo'}": (r, d) for r in (True, False) for d in (True, False)}
    pubs = {name: (node.create_publisher(String, name, profile(r, d)), r, d) for name, (r, d) in combos.items()}
    pubs["/cmd_vel"] = (node.create_publisher(Twist, "/cmd_vel", profile(False, False)), False, False)
    pubs["/irldc/mode"] = (node.create_publisher(String, "/irldc/mode", profile(True, False)), True, False)
    msg = {"/cmd_vel": lambda i: Twist()}
    make = (lambda name, i: msg[name](i) if name in msg else String(data=f"{name} {i}"))
    # Reliable and transient local: published before the recorder runs, its history must reach it. (A best-effort
    # writer sends no history to a late joiner, Fast DDS here: that one publishes once matched, as the volatile.)
    early = {name for name, (_, r, latched) in pubs.items() if r and latched}
    for name in early:
        for i in range(N):
            pubs[name][0].publish(make(name, i))
    bag_path = tmp_path / "bag"
    log = tmp_path / "recorder.log"
    rec = processes("recorder", "-o", bag_path, "--flush-period", "0.1", "--topics", *combos, log=log)
    volatile = {name: pub for name, (pub, _, _) in pubs.items() if name not in early}
    assert spin_until(node, lambda: all(p.get_subscription_count() for p in volatile.values()), 30), log.read_text()
    time.sleep(0.5)                              # the recorder's side of the match too (a volatile sample is lost else)
    for name, pub in volatile.items():
        for i in range(N):
            pub.publish(make(name, i))
    assert wait_recorded(node, N * len(pubs)), log.read_text()

    # A best-effort publisher joins the reliable one on /qos/re_vo: the recorder must re-subscribe best effort.
    reliable = pubs["/qos/re_vo"][0]
    joined = node.create_publisher(String, "/qos/re_vo", profile(False, False))
    assert spin_until(node, lambda: joined.get_subscription_count() > 0, 30), log.read_text()
    time.sleep(0.5)
    for i in range(N):
        joined.publish(String(data=f"joined {i}"))
        reliable.publish(String(data=f"/qos/re_vo {N + i}"))    # heard by the old and the new subscription
    assert wait_recorded(node, N * (len(pubs) + 2)), log.read_text()
    assert rec.stop() == 0, log.read_text()

    bag = open_bag(bag_path)
    counts = {name: sum(m.topic == name for m in bag.messages) for name in pubs}
    assert counts == {name: N * (3 if name == "/qos/re_vo" else 1) for name in pubs}, log.read_text()
    from rclpy.serialization import deserialize_message
    texts = [deserialize_message(m.raw, String).data for m in bag.messages if m.topic == "/qos/re_vo"]
    assert sorted(texts) == sorted([f"/qos/re_vo {i}" for i in range(2 * N)] + [f"joined {i}" for i in range(N)])
    assert "re-subscribing best_effort/volatile for its 2 publishers (was reliable/volatile)" in log.read_text()

    info = yaml.safe_load((bag_path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    stored = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
              for t in info["topics_with_message_count"]}
    for name, (_, r, d) in pubs.items():
        said = [(q["reliability"], q["durability"]) for q in stored[name]]
        want = [("reliable" if r else "best_effort", "transient_local" if d else "volatile")]
        assert said == want + ([("best_effort", "volatile")] if name == "/qos/re_vo" else []), name
