"""Message layouts and their validation (irldc_ros.messages): plain functions, no DDS."""

import json
import math

import numpy as np
import pytest
from std_msgs.msg import Float64MultiArray, Int32MultiArray, String

from irldc_ros import messages as m


def test_records_round_trip_with_the_contract_labels():
    e = m.Experience(4, 12, 3, 13, m.BAD, m.OWN)
    msg = m.pack_experience(e)
    assert msg.layout.dim[0].label == "step,state,action,next_state,critique,source"
    assert m.unpack_experience(msg, 100, 5) == e
    assert m.unpack_decision(m.pack_decision(m.Decision(1, 2, 3)), 100, 5) == (1, 2, 3)
    assert m.unpack_critique(m.pack_critique(m.Critique(m.LATEST, m.GOOD))) == (-1, 1)


def test_the_policy_carries_state_and_action_dims():
    pi = np.full((100, 5), 0.2)
    msg = m.pack_policy(pi)
    assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [("state", 100, 500), ("action", 5, 5)]
    np.testing.assert_array_equal(m.unpack_policy(msg, 100, 5), pi)


def test_the_policy_carries_its_fits_stamp_before_the_table_and_an_unstamped_one_still_reads():
    pi = np.full((100, 5), 0.2)
    msg = m.pack_policy(pi, fitted_through=41)
    assert msg.layout.data_offset == 1 and msg.data[0] == 41.0 and len(msg.data) == 501
    assert [(d.label, d.size) for d in msg.layout.dim] == [("state", 100), ("action", 5)]   # the layout as before
    got, through = m.unpack_stamped_policy(msg, 100, 5)
    np.testing.assert_array_equal(got, pi)
    assert through == 41 and m.unpack_stamped_policy(m.pack_policy(pi), 100, 5)[1] is None   # a tool's, an old bag's
    for offset, data, reason in ((2, [0.0] * 502, "bad_layout"), (1, [0.5] + [0.2] * 500, "bad_value"),
                                 (1, [-2.0] + [0.2] * 500, "bad_value"), (1, [0.2] * 500, "wrong_length")):
        bad = m.pack_policy(pi)
        bad.data, bad.layout.data_offset = data, offset
        with pytest.raises(m.MessageError) as err:
            m.unpack_stamped_policy(bad, 100, 5)
        assert err.value.reason == reason


def test_the_query_carries_the_information_beside_the_table_and_a_table_alone_still_reads():
    rng = np.random.default_rng(0)
    U, info = rng.random((100, 5)) + 1.0, rng.random((100, 5))
    msg = m.pack_query(U, info, fitted_through=7)
    assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [
        ("query,information", 2, 1000), ("state", 100, 500), ("action", 5, 5)]
    q = m.unpack_query_tables(msg, 100, 5)
    np.testing.assert_array_equal(q.table, U)
    np.testing.assert_array_equal(q.info, info)
    assert q.fitted_through == 7
    np.testing.assert_array_equal(m.unpack_query(msg, 100, 5), U)
    old = m.unpack_query_tables(m.pack_query(U), 100, 5)           # an older estimator's: U only, unstamped
    assert old.info is None and old.fitted_through is None
    np.testing.assert_array_equal(old.table, U)
    bad = m.pack_query(U, -info, fitted_through=7)
    with pytest.raises(m.MessageError, match="negative"):
        m.unpack_query_tables(bad, 100, 5)
    bad = m.pack_query(U, info)
    bad.layout.dim[0].label = "query,guess"
    with pytest.raises(m.MessageError, match="layout"):
        m.unpack_query_tables(bad, 100, 5)


def test_the_reward_is_labelled_with_the_feature_names():
    msg = m.pack_reward([1.0, -2.0], ["grass", "goal"])
    assert msg.layout.dim[0].label == "grass,goal"
    np.testing.assert_array_equal(m.unpack_reward(msg, ["grass", "goal"]), [1.0, -2.0])
    with pytest.raises(m.MessageError, match="features"):
        m.unpack_reward(msg, ["goal", "grass"])


def test_a_hand_typed_message_without_a_layout_is_accepted():
    assert m.unpack_critique(Int32MultiArray(data=[7, -1])) == m.Critique(7, m.BAD)


@pytest.mark.parametrize("values, reason", [
    ([1], "wrong_length"), ([1, 1, 1], "oversized"), ([0, 0], "bad_value"), ([0, 2], "bad_value"),
    ([-2, 1], "bad_step"),
])
def test_bad_critiques_are_refused_with_a_reason(values, reason):
    with pytest.raises(m.MessageError) as err:
        m.unpack_critique(Int32MultiArray(data=values))
    assert err.value.reason == reason


@pytest.mark.parametrize("values, reason", [
    ([0, 100, 0, 1, 0, 1], "out_of_range"), ([0, 1, 5, 1, 0, 1], "out_of_range"),
    ([0, 1, 0, -1, 0, 1], "out_of_range"), ([0, 1, 0, 1, 3, 1], "bad_value"), ([0, 1, 0, 1, 0, 2], "bad_value"),
    ([-1, 1, 0, 1, 0, 1], "bad_step"), ([0, 1, 0, 1, 0], "wrong_length"),
])
def test_bad_experience_is_refused_with_a_reason(values, reason):
    with pytest.raises(m.MessageError) as err:
        m.unpack_experience(Int32MultiArray(data=values), 100, 5)
    assert err.value.reason == reason


@pytest.mark.parametrize("data, reason", [
    ([0.2] * 499, "wrong_length"), ([math.nan] + [0.2] * 499, "not_finite"), ([math.inf] + [0.2] * 499, "not_finite"),
    ([0.2] * 5000, "oversized"), ([0.5] * 500, "out_of_range"), ([-0.2, 0.6, 0.2, 0.2, 0.2] + [0.2] * 495, "out_of_range"),
])
def test_bad_policies_are_refused_with_a_reason(data, reason):
    with pytest.raises(m.MessageError) as err:
        m.unpack_policy(Float64MultiArray(data=data), 100, 5)
    assert err.value.reason == reason


def test_an_unknown_mode_is_refused_and_a_known_one_passes():
    assert m.unpack_mode(String(data="learn")) == "learn"
    with pytest.raises(m.MessageError, match="not one of"):
        m.unpack_mode(String(data="fly"))


def test_the_estimator_status_round_trips_and_a_bad_one_is_refused_with_a_reason():
    counts = {"records": 12, "demonstrations": 5, "critiques": 3, "updates": 2, "next_step": 13, "records_missed": 0}
    msg = m.pack_estimator_status(session="s1", counts=counts, mode="learn", fitted_through=11,
                                  theta=[0.5, -1.0], log_likelihood=-3.25)
    status = m.unpack_estimator_status(msg, 2)
    assert {k: status[k] for k in counts} == counts
    assert (status["mode"], status["fitted_through"], status["theta"], status["log_likelihood"]) == \
        ("learn", 11, [0.5, -1.0], -3.25)
    good = json.loads(msg.data)
    for change, reason in (({"records": -1}, "bad_value"), ({"fitted_through": -2}, "bad_value"),
                           ({"theta": [0.5]}, "bad_value"), ({"theta": [0.5, float("nan")]}, "bad_value"),
                           ({"log_likelihood": "x"}, "bad_value"), ({"mode": "dance"}, "bad_value"),
                           ({"updates": True}, "bad_value")):
        with pytest.raises(m.MessageError) as refused:
            m.unpack_estimator_status(String(data=json.dumps(dict(good, **change))), 2)
        assert refused.value.reason == reason, change
    for data, reason in (("not json", "not_json"), ("[1]", "bad_layout"), ("x" * 10 ** 5, "oversized")):
        with pytest.raises(m.MessageError) as refused:
            m.unpack_estimator_status(String(data=data), 2)
        assert refused.value.reason == reason
