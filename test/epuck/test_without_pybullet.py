"""A real arena needs no simulator: irldc_ros's robot parts run with pybullet and epuck_sim unimportable.

``irldc_ros`` (the learner's arena body, the tracker node, the web page's camera overlay, the
session's figures and ``--robot real``) imports neither; ``epuck_sim`` is only the pybullet
stand-in for the robot and its camera. The processes here are started with a ``PYTHONPATH``
whose first entry shadows ``pybullet`` and ``epuck_sim`` with modules that raise ImportError,
and fed a frame rendered by pybullet in this (unblocked) test process.
"""

import os
import subprocess
import sys
import textwrap
import urllib.request

import numpy as np
import pytest

BLOCKED = ("pybullet", "pybullet_data", "epuck_sim")
MODULES = ("irldc_ros.bodies", "irldc_ros.teach_web", "irldc_ros.session", "irldc_ros.session_figures",
           "irldc_ros.session_robot", "irldc_ros.epuck.tracker_node", "irldc_ros.epuck.arena_body",
           "irldc_ros.epuck.figures", "irldc_ros.learner")


def block(folder, pythonpath):
    """``pythonpath`` with a first entry in ``folder`` on which importing pybullet or epuck_sim fails."""
    root = folder / "blocked"
    for name in BLOCKED:
        (root / name).mkdir(parents=True, exist_ok=True)
        (root / name / "__init__.py").write_text(f"raise ImportError('{name} is blocked in this test')\n")
    return os.pathsep.join([str(root)] + [p for p in [pythonpath] if p])


@pytest.fixture
def blocked(tmp_path, monkeypatch):
    """pybullet and epuck_sim unimportable in the child processes (their PYTHONPATH)."""
    monkeypatch.setenv("PYTHONPATH", block(tmp_path, os.environ.get("PYTHONPATH")))


def test_irldc_ros_imports_and_builds_its_arena_body_without_pybullet(blocked, ros_domain):
    script = textwrap.dedent(f"""
        import importlib, sys
        for name in {BLOCKED!r}:
            try:
                importlib.import_module(name)
            except ImportError:
                pass
            else:
                sys.exit(name + ' was importable: the test blocks nothing')
        for name in {MODULES!r}:
            importlib.import_module(name)
        import rclpy
        from irldc_core import ArenaWorld
        from irldc_ros.bodies import make_body
        rclpy.init()
        node = rclpy.create_node('no_pybullet_probe')
        body = make_body('epuck', ArenaWorld('arena_a'), node)
        assert body.n_states == ArenaWorld('arena_a').n_states and body.state() is None
        names = {{n for n, _ in node.get_topic_names_and_types()}}
        loaded = sorted(m for m in sys.modules if m.split('.')[0] in {BLOCKED!r})
        print('OK', loaded)
    """)
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.strip().splitlines()[-1] == "OK []"


@pytest.mark.ros
def test_the_tracker_and_the_page_run_without_pybullet(blocked, nodes, probe, tmp_path, arena_sim):
    from sensor_msgs.msg import CameraInfo, Image

    from irldc_ros_base import topics
    arena_sim.place(0.30, 0.42, 0.5)
    arena_sim.step(0.02)
    truth, rgb = arena_sim.ground_truth(), arena_sim.render()
    tracker = nodes.start("tracker", {"domain_file": "arena_a"})
    web = nodes.start("teach_web", {"domain_file": "arena_a", "port": 0})
    probe.listen_topic(topics.POSE)
    pub_image, pub_info = probe.publisher(topics.IMAGE), probe.publisher(topics.CAMERA_INFO)
    info = CameraInfo(width=rgb.shape[1], height=rgb.shape[0], k=arena_sim.camera.K.ravel().tolist())
    image = Image(width=rgb.shape[1], height=rgb.shape[0], encoding="rgb8", step=3 * rgb.shape[1],
                  data=rgb.tobytes())

    def poses():
        pub_info.publish(info)
        pub_image.publish(image)
        return probe.messages(topics.POSE.name)
    probe.wait_for(lambda: poses(), 60, "a pose from the tracker")
    p = probe.messages(topics.POSE.name)[-1].pose.position
    assert np.hypot(p.x - truth.x, p.y - truth.y) < 0.003
    url = probe.wait_for(lambda: _page_url(nodes.log(web)), 60, "teach_web's URL in its log")
    with urllib.request.urlopen(url, timeout=10) as reply:
        assert reply.status == 200 and b"<html" in reply.read().lower()
    for proc in (tracker, web):
        assert proc.poll() is None, nodes.log(proc)
        assert "is blocked in this test" not in nodes.log(proc)


def _page_url(log):
    import re
    found = re.findall(r"(http://127\.0\.0\.1:\d+/\S*)", log)
    return found[-1] if found else None
