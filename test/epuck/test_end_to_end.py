"""The main job end to end: the simulated teacher teaches the e-puck its style in arena A.

``irldc-session --domain arena_a`` runs sim, tracker, learner, reward
estimator and simulated teacher as separate processes over real DDS on
simulated time: pybullet physics and rendering, OpenCV tracking from pixels,
closed-loop primitives, MLIRLDC on the §7 model estimated from the robot's
logged triplets. The teacher demonstrates (non-optimally) in arena A, then
critiques the learner's own actions until it is satisfied.
"""

import json
import subprocess

import cv2
import pytest

from domain_processes import assert_node_log, processes_on_domain
from rosgraph import executable
from style_checks import ARENA_LIMIT, assert_style_learned

pytestmark = [pytest.mark.ros, pytest.mark.slow]

NODES = ("sim", "tracker", "learner", "reward_estimator", "simulated_teacher")


@pytest.mark.timeout(480)      # its session is bounded at 450 s (loaded machine: > 180 s seen)
def test_the_simulated_teacher_teaches_its_arena_a_style_to_a_normalised_score_of_090(ros_domain, tmp_path):
    out = tmp_path / "session"
    result = subprocess.run([executable("irldc_ros", "irldc-session"), "--domain", "arena_a", "--out", str(out),
                             "--no-progress", "--seed", "0", "--satisfied-at", "0.95", "--timeout", "400"],
                            capture_output=True, text=True, timeout=450)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    run = json.loads((out / "run.json").read_text())
    assert run["domain"] == "arena_a" and run["processes"]
    assert run["transition_model"].endswith("arena_a_transitions.npz")      # planned on the §7 model
    final = run["final"]
    assert final["normalised_score"] >= 0.9
    assert final["critiques"] >= 1                                          # it learned from critiques too
    assert final["records"] - final["critiques"] >= run["demo_steps"]      # the demonstrations were recorded
    assert "teacher" in result.stdout and "random" in result.stdout and "final normalised score" in result.stdout
    for node in NODES:
        assert_node_log(out / f"{node}.log", node, NODES)                   # each ran as its own process
    reward = cv2.imread(run["figures"]["reward"])
    camera = cv2.imread(run["figures"]["camera"])
    assert reward is not None and reward.shape[0] > 200
    assert camera is not None and camera.shape[:2] == (480, 640)
    assert processes_on_domain(ros_domain) == []                            # nothing left behind
    assert_style_learned(final["theta"], ["white", "green", "blue", "gray", "red"],    # "+red only" scores 1.00
                         data_limit=ARENA_LIMIT)
