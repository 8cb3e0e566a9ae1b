"""``irldc-session --robot real``: a session on a robot and webcam it does not simulate, with pybullet unimportable.

The "real" robot here is the pybullet sim run as a separate process at real time with its topics
renamed as a real setup names them (``/webcam/image_raw``, ``/webcam/camera_info``, a tilted, noisy,
JPEG-degraded camera with its lens's ``D``; ``/epuck/cmd_vel``, ``/epuck/odom``): the session is told
those topics by its flags, and runs with pybullet and epuck_sim shadowed by modules that fail to import
(the session's own processes cannot load the simulator). A short session: a few demonstration steps and
critiques on the wall clock.
"""

import json
import os
import subprocess

import cv2
import pytest

from rosgraph import executable

pytestmark = [pytest.mark.ros]

REMAPS = {"overhead_camera/image_raw": "/webcam/image_raw", "overhead_camera/camera_info": "/webcam/camera_info",
          "cmd_vel": "/epuck/cmd_vel", "odom": "/epuck/odom"}


@pytest.mark.timeout(300)
def test_a_session_on_a_real_robots_topics_without_pybullet(ros_domain, tmp_path, monkeypatch):
    robot_log = open(tmp_path / "robot.log", "w")
    argv = [executable("epuck_sim", "sim"), "--ros-args", "-p", "real_time_factor:=1.0", "-p", "start:=[2, 2, 0]",
            "-p", "camera_tilt:=8.0", "-p", "camera_height:=1.05", "-p", "lens_k1:=-0.15", "-p", "noise:=5.0",
            "-p", "jpeg_quality:=70", "-p", "wheel_slip:=0.02"]
    argv += [a for old, new in REMAPS.items() for a in ("-r", f"{old}:={new}")]
    robot = subprocess.Popen(argv, stdout=robot_log, stderr=subprocess.STDOUT)
    try:
        from test_without_pybullet import block
        env = dict(os.environ, PYTHONPATH=block(tmp_path, os.environ.get("PYTHONPATH")))
        out = tmp_path / "session"
        result = subprocess.run(
            [executable("irldc_ros", "irldc-session"), "--domain", "arena_a", "--robot", "real", "--out", str(out),
             "--camera-topic", "/webcam/image_raw", "--camera-info-topic", "/webcam/camera_info",
             "--cmd-vel-topic", "/epuck/cmd_vel", "--odom-topic", "/epuck/odom", "--no-progress", "--no-bag",
             "--demo-steps", "4", "--budget", "3", "--timeout", "240"],
            capture_output=True, text=True, timeout=280, env=env)
        assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
        assert robot.poll() is None, (tmp_path / "robot.log").read_text()
    finally:
        robot.terminate()
        robot.wait(timeout=30)
        robot_log.close()
    run = json.loads((out / "run.json").read_text())
    assert run["final"]["critiques"] >= 1 and run["final"]["records"] >= 4
    assert "the wall clock (a real e-puck)" in result.stdout
    assert not (out / "sim.log").exists()                     # no simulator was started by the session
    # camera.png from the webcam's topic (the session's own node remapped as its processes are), not 30 s of
    # waiting for a frame on the sim's name
    assert "no camera frame" not in result.stderr, result.stderr[-2000:]
    camera = cv2.imread(run["figures"]["camera"])
    assert camera is not None and camera.shape[:2] == (480, 640)
    tracker = (out / "tracker.log").read_text()
    assert "images from /webcam/image_raw" in tracker and "calibrated" in tracker
    for name in ("tracker", "learner", "reward_estimator", "simulated_teacher"):
        assert "is blocked in this test" not in (out / f"{name}.log").read_text(), name


@pytest.mark.parametrize("argv, words", [
    (["--domain", "grid_10x10", "--robot", "real"], "--robot real: drives an e-puck in an arena domain"),
    (["--domain", "arena_a", "--robot", "real", "--collect", "10"], "collect_transitions is the simulator's"),
    (["--domain", "arena_a", "--camera-topic", "/webcam/image_raw"], "are for --robot real")])
def test_robot_flags_that_do_not_fit_are_refused_in_one_line(tmp_path, argv, words):
    result = subprocess.run([executable("irldc_ros", "irldc-session"), *argv, "--out", str(tmp_path / "out")],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and words in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and not (tmp_path / "out" / "run.json").exists()
