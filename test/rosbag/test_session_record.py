"""The irldc/session record of a bag (issue 12): one validator (messages.validate_session_record), one line."""

import json
import shutil
import sqlite3

import pytest

from bag_helpers import BAGS

from irldc_ros import messages as m


def with_session(tmp_path, change):
    """A copy of the sqlite3 fixture whose session record is changed by ``change(header)`` (or replaced by text)."""
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    bag = tmp_path / "grid_short_sqlite3"
    shutil.copytree(BAGS / "grid_short_sqlite3", bag)
    conn = sqlite3.connect(bag / "grid_short_sqlite3.db3")
    (tid,), = conn.execute("SELECT id FROM topics WHERE name = '/irldc/session'")
    (raw,) = conn.execute("SELECT data FROM messages WHERE topic_id = ?", (tid,)).fetchone()
    header = json.loads(store.deserialize_cdr(raw, "std_msgs/msg/String").data)
    text = change(header) if callable(change) else change
    text = json.dumps(header) if text is None else text
    String = store.types["std_msgs/msg/String"]
    conn.execute("UPDATE messages SET data = ? WHERE topic_id = ?",
                 (bytes(store.serialize_cdr(String(data=text), "std_msgs/msg/String")), tid))
    conn.commit()
    conn.close()
    return bag


def param(key, value):
    return lambda h: h["parameters"].update({key: value})


@pytest.mark.parametrize("change, problem", [
    (param("beta", "x"), "parameters.beta: expected a number in 0.001..1000, got 'x'"),
    (param("batch", "10"), "parameters.batch: expected an integer in 1..100000, got '10'"),
    (param("settle", "abc"), "parameters.settle: expected a number in 0..60, got 'abc'"),
    (param("beta", 1e400), "parameters.beta"),
    (param("epsilon", 1.5), "parameters.epsilon"),
    (param("batch_mode", "hours"), "parameters.batch_mode: expected one of steps, critiques"),
    (param("max_iter", 10 ** 30), "parameters.max_iter"),
    (lambda h: h.update(domain_file=5), "domain_file: expected a string, got 5"),
    (lambda h: h.update(domain_sha256="zz"), "domain_sha256: expected 64 hexadecimal digits"),
    (lambda h: h.update(id=[1]), "id: expected a string or a non-negative integer"),
    (lambda h: h.update(first_step=-1), "first_step: expected an integer in 0..2147483647, got -1"),
    (lambda h: h.update(next_step="5"), "next_step: expected an integer in 0..2147483647"),
    (lambda h: h.update(parameters=[1]), "parameters: expected a JSON object"),
    ("[1, 2]", "expected a JSON object, got list"),
    ("[" * 100000 + "]" * 100000, "nested too deeply"),
    ("{not json", "is not JSON"),
])
def test_a_bad_session_record_is_one_line_naming_the_field(tmp_path, capsys, change, problem):
    from irldc_ros import replay
    bag = with_session(tmp_path, change)
    assert replay.main([str(bag), "--json", "-", "--no-progress"]) == 1
    line, = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"irldc-replay: {bag}: /irldc/session at t=") and problem in line


def test_a_good_record_passes_with_numbers_normalised():
    header = {"id": "s", "domain_sha256": "a" * 64, "parameters": {"beta": 5, "batch": 10, "settle": 0, "extra": [1]}}
    checked = m.validate_session_record(header)
    assert checked["parameters"] == {"beta": 5.0, "batch": 10, "settle": 0.0, "extra": [1]}
    assert isinstance(checked["parameters"]["beta"], float) and m.validate_session_record({}) == {}
