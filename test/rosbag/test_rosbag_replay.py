"""``irldc-replay`` on the recorded fixtures: θ and its score from a bag alone, clear errors on bad bags."""

import json

import numpy as np
import pytest

from bag_helpers import BAGS, run_tool
from style_checks import ARENA_LIMIT, assert_style_learned, grid_scorer


def test_a_good_teachers_session_re_estimates_to_a_normalised_score_of_at_least_0_9(replayed):
    result = replayed(BAGS / "grid_good")
    assert result["normalised_score"] >= 0.9
    assert result["records"] == 220 and result["critiques"] == 120
    assert_style_learned(result["theta"], result["features"], scorer=grid_scorer())


def test_a_session_whose_critiques_are_all_flipped_does_not_reach_0_9(replayed):
    result = replayed(BAGS / "grid_flipped")
    assert result["normalised_score"] < 0.9


@pytest.mark.parametrize("name", ["grid_good", "arena_a"])
def test_offline_theta_equals_the_last_theta_the_live_estimator_published_in_the_recording(replayed, name):
    """The recording ends with the estimator's reply to irldc/update_reward on the full buffer
    (equal to the optimiser's resolution, 1e-3: see test_rosbag_dds)."""
    from irldc_ros.bagio import deserialize, open_bag
    bag = open_bag(BAGS / name)
    live = [deserialize(bag.path, msg).data for msg in bag.messages if msg.topic == "/irldc/reward"][-1]
    result = replayed(BAGS / name)
    np.testing.assert_allclose(result["theta"], live, rtol=0, atol=1e-3)


def test_an_arena_session_re_estimates_on_its_transition_model_to_at_least_0_9(replayed):
    """The e-puck arena session (pybullet sim, camera tracker, the whole graph): θ from the bag
    alone, planned and scored on the §7 model the estimator used (found by the session record)."""
    result = replayed(BAGS / "arena_a")
    assert result["domain"] == "arena_a" and result["features"] == ["white", "green", "blue", "gray", "red"]
    assert result["transition_model"].endswith("arena_a_transitions.npz")
    assert result["records"] == 41 and result["critiques"] == 21
    assert result["normalised_score"] >= 0.9
    assert_style_learned(result["theta"], result["features"], data_limit=ARENA_LIMIT)
    nominal = replayed(BAGS / "arena_a", "--transition-model", "nominal")
    assert nominal["transition_model"] is None
    assert nominal["teacher_score"] != pytest.approx(result["teacher_score"])      # another MDP was planned on


def test_arena_bag_holds_the_camera_localisation(replayed):
    from irldc_ros.bagio import open_bag
    bag = open_bag(BAGS / "arena_a")
    poses = [msg for msg in bag.messages if msg.topic == "/epuck/pose"]
    assert len(poses) > 100 and poses[0].msgtype == "geometry_msgs/msg/PoseStamped"


def test_a_missing_transition_model_is_one_line_naming_the_bag_and_the_file():
    proc = run_tool("irldc-replay", BAGS / "arena_a", "--transition-model", "/no/such/model.npz",
                    "--json", "-", "--no-progress")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    line, = proc.stderr.strip().splitlines()
    assert line.startswith(f"irldc-replay: {BAGS / 'arena_a'}: ") and "/no/such/model.npz (not found)" in line


def test_replay_prints_theta_per_feature_and_the_score_and_writes_json(tmp_path):
    out = tmp_path / "r.json"
    proc = run_tool("irldc-replay", BAGS / "grid_short", "--json", out, "--no-progress")
    assert proc.returncode == 0, proc.stderr
    for name in ("ground", "puddle", "grass", "obstacle", "goal", "normalised"):
        assert name in proc.stdout
    result = json.loads(out.read_text())
    assert result["features"] == ["ground", "puddle", "grass", "obstacle", "goal"] and len(result["theta"]) == 5
    assert result["domain_sha256"] and result["parameters"]["beta"] == 5.0


def test_sqlite3_and_mcap_recordings_of_the_same_session_give_the_same_theta(replayed):
    a = replayed(BAGS / "grid_short")
    b = replayed(BAGS / "grid_short_sqlite3")
    assert b["storage"] == "sqlite3" and a["theta"] == b["theta"]


def test_unknown_extra_topics_are_ignored(replayed):
    a = replayed(BAGS / "grid_short")
    b = replayed(BAGS / "grid_short_extra_topics")
    assert a["theta"] == b["theta"] and a["records"] == b["records"]


@pytest.mark.parametrize("bag, problem", [
    ("truncated", "truncated: metadata.yaml lists 122 messages, the mcap file holds"),
    ("wrong_type", "/irldc/experience has type std_msgs/msg/Float64MultiArray; the contract says "
                   "std_msgs/msg/Int32MultiArray"),
    ("no_experience", "no experience: /irldc/experience holds no messages"),
    ("state_out_of_range", "experience record 25"),
    ("unknown_source", "source 7, expected 0 (demonstration), 1 (own) or 2 (mode change)"),
    ("does_not_exist", "no such bag directory"),
])
def test_a_bad_recording_is_one_line_naming_the_bag_and_the_problem(bag, problem):
    proc = run_tool("irldc-replay", BAGS / bag, "--json", "-", "--no-progress")
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr
    line, = proc.stderr.strip().splitlines()
    assert line.startswith(f"irldc-replay: {BAGS / bag}: ") and problem in line


def test_out_of_range_state_names_the_state_and_the_range():
    proc = run_tool("irldc-replay", BAGS / "state_out_of_range", "--json", "-", "--no-progress")
    assert "state 100 outside 0..99" in proc.stderr


def test_skip_invalid_drops_the_bad_record_as_the_live_estimator_does(replayed):
    result = replayed(BAGS / "state_out_of_range", "--skip-invalid")
    assert result["records"] == 38 and len(result["rejected"]) == 1      # grid_short: 39 records and a mode change


def test_a_directory_without_metadata_is_not_a_bag(tmp_path):
    (tmp_path / "empty").mkdir()
    proc = run_tool("irldc-replay", tmp_path / "empty", "--json", "-")
    assert proc.returncode == 1 and "not a rosbag2 directory (no metadata.yaml)" in proc.stderr


def test_a_domain_file_with_other_contents_than_recorded_is_refused(tmp_path):
    other = tmp_path / "grid_10x10.yaml"
    from irldc_core.domains.spec import builtin_domain_path
    other.write_text(builtin_domain_path("grid_10x10").read_text() + "\n# edited\n")
    proc = run_tool("irldc-replay", BAGS / "grid_short", "--domain", other, "--json", "-")
    assert proc.returncode == 1 and "the session's is" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize("flag, value, problem", [
    ("--epsilon", "1.5", "'1.5' is outside 0..0.99"),
    ("--epsilon", "nan", "'nan' is outside 0..0.99"),
    ("--beta", "x", "'x' is not a β"),
])
def test_an_override_outside_the_estimators_range_is_refused_before_the_bag_is_read(flag, value, problem):
    proc = run_tool("irldc-replay", BAGS / "grid_short", flag, value, "--json", "-", "--no-progress")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith(f"irldc-replay: error: argument {flag}: {problem}")
