"""The built executables start, appear on the ROS graph (under a namespace) and answer."""

import json
import subprocess

import pytest
from rcl_interfaces.srv import DescribeParameters
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from graph_helpers import exe, ros_args
from irldc_ros import messages as m
from irldc_ros_base import topics

pytestmark = pytest.mark.ros
NS = "/robot1"


def test_executables_start_appear_on_the_graph_and_answer(nodes, probe, tmp_path):
    for name in ("reward_estimator", "learner", "simulated_teacher"):
        # The teacher must not start teaching here (records stay 0): a start delay longer than the test.
        params = {"reward_estimator": {"log_dir": tmp_path / "logs"}, "simulated_teacher": {"start_delay": 600.0}}
        nodes.start(name, params.get(name, {}), namespace=NS)
    diag = probe.listen_topic(topics.DIAGNOSTICS, NS)
    state = probe.listen_topic(topics.STATE, NS)
    policy = probe.listen_topic(topics.POLICY, NS)
    session = probe.listen_topic(topics.SESSION, NS)

    def on_graph():
        names = set(probe.node.get_node_names_and_namespaces())
        return {("learner", NS), ("reward_estimator", NS), ("simulated_teacher", NS)} <= names
    probe.wait_for(on_graph, 60, "the three nodes under /robot1")

    # relative names: every topic of the contract lives under the namespace
    probe.wait_for(lambda: all(probe.node.count_publishers(f"{NS}/{t.name}") for t in
                               (topics.STATE, topics.DECISION, topics.EXPERIENCE, topics.POLICY, topics.REWARD,
                                topics.REWARD_MAP, topics.SESSION, topics.MODE, topics.CRITIQUE)),
                   30, "the contract's publishers")
    info = probe.node.get_publishers_info_by_topic(f"{NS}/{topics.POLICY.name}")[0].qos_profile
    assert info.durability == DurabilityPolicy.TRANSIENT_LOCAL and info.reliability == ReliabilityPolicy.RELIABLE

    # they answer: latched state and policy, the session, a service, diagnostics from each node
    probe.wait_for(lambda: probe.messages(state), 30, "irldc/state")
    assert 0 <= probe.messages(state)[-1].data < 100
    pi = m.unpack_policy(probe.wait_for(lambda: probe.messages(policy), 30, "irldc/policy")[-1], 100, 5)
    assert pi.shape == (100, 5)
    header = json.loads(probe.wait_for(lambda: probe.messages(session), 30, "irldc/session")[-1].data)
    assert header["domain"] == "grid_10x10" and len(header["domain_sha256"]) == 64
    reply = probe.call_trigger(f"{NS}/{topics.UPDATE_REWARD}")
    assert reply["records"] == 0 and len(reply["theta"]) == 5
    for node in ("learner", "reward_estimator", "simulated_teacher"):
        probe.wait_for(lambda: probe.diag(diag, f"{NS}/{node}"), 30, f"diagnostics of {node}")
    est = probe.wait_for(lambda: (probe.diag(diag, f"{NS}/reward_estimator") or {}).get("solve seconds")
                         and probe.diag(diag, f"{NS}/reward_estimator"), 30, "the estimator's update diagnostics")
    assert {"records", "critiques", "log-likelihood", "updates", "rejected total"} <= set(est)

    # parameters are declared with descriptions and ranges
    client = probe.node.create_client(DescribeParameters, f"{NS}/learner/describe_parameters")
    assert client.wait_for_service(timeout_sec=30)
    future = client.call_async(DescribeParameters.Request(names=["critique_window", "exploration"]))
    probe.wait_for(future.done, 30, "describe_parameters")
    window, exploration = future.result().descriptors
    assert window.description and window.floating_point_range[0].to_value == 60.0
    assert "greedy" in exploration.additional_constraints


def test_a_bad_domain_file_stops_a_node_with_one_line_naming_it(ros_domain, tmp_path):
    bad = tmp_path / "broken.yaml"
    bad.write_text("name: x\nkind: grid\nrows: [\n")
    result = subprocess.run([exe("learner")] + ros_args({"domain_file": str(bad)}), capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2
    assert str(bad) in result.stderr and "not valid YAML" in result.stderr
    assert "Traceback" not in result.stderr
