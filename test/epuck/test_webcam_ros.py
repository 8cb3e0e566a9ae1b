"""The webcam over real DDS: the sim renders as a webcam would, the tracker finds its compressed stream.

- The ``sim`` with ``camera_tilt``, ``lens_k1``, ``light``, ``noise``, ``blur`` and ``jpeg_quality``
  publishes the degraded frames and the lens's ``D``; the ``tracker`` follows the robot within a few
  mm of the ground truth from them.
- The ``tracker`` (``transport: auto``) takes a JPEG ``CompressedImage`` stream on
  ``<image_topic>/compressed`` with a distorted camera's ``camera_info``; a bump of the camera is
  re-calibrated at once and said in one line, and no pose from the stale calibration is published.
"""

import math

import cv2
import numpy as np
import pytest
from sensor_msgs.msg import CameraInfo, CompressedImage

from irldc_ros_base import topics

pytestmark = pytest.mark.ros


def test_the_sim_as_a_webcam_is_tracked_within_a_few_mm(nodes, probe):
    sim = nodes.start("sim", {"real_time_factor": 1.0, "start": "[2, 3, 1]", "wheel_slip": 0.0, "camera_tilt": 10.0,
                              "camera_height": 1.05, "lens_k1": -0.2, "light": 0.7, "noise": 8.0, "blur": 5.0,
                              "jpeg_quality": 60}, package="epuck_sim")
    tracker = nodes.start("tracker", {"use_sim_time": True})
    info, pose, truth = (probe.listen_topic(t) for t in (topics.CAMERA_INFO, topics.POSE, topics.GROUND_TRUTH))

    def errors():
        """mm, each tracked pose against the ground truth of its stamp."""
        truths = {(m.header.stamp.sec, m.header.stamp.nanosec): m.pose.position for m in probe.messages(truth)}
        return [1000 * math.hypot(p.pose.position.x - t.x, p.pose.position.y - t.y) for p in probe.messages(pose)
                if (t := truths.get((p.header.stamp.sec, p.header.stamp.nanosec))) is not None]
    probe.wait_for(lambda: len(errors()) >= 5, 60, "five tracked poses with their ground truth")
    probe.wait_for(lambda: probe.messages(info), 30, "camera_info")        # best effort: it may come late
    assert list(probe.messages(info)[-1].d) == pytest.approx([-0.2, 0, 0, 0, 0])
    assert max(errors()) <= 5.0, errors()
    for proc in (sim, tracker):
        assert proc.poll() is None, nodes.log(proc)


@pytest.mark.parametrize("params, words", [({"webcam": "fisheye"}, "webcam 'fisheye': expected one of"),
                                           ({"colour_cast": [1.0, 9.0, 1.0]}, "cast:")])
def test_a_webcam_the_sim_does_not_know_is_refused_in_one_line(params, words):
    import subprocess
    from rosgraph import executable
    argv = [executable("epuck_sim", "sim"), "--ros-args"] + [a for k, v in params.items() for a in
                                                             ("-p", f"{k}:={v}".replace(" ", ""))]
    run = subprocess.run(argv, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and words in run.stderr and "Traceback" not in run.stderr, run.stderr


def test_the_sim_as_the_suites_webcam_publishes_its_lens(nodes, probe):
    nodes.start("sim", {"real_time_factor": 1.0, "webcam": "webcam"}, package="epuck_sim")
    info = probe.listen_topic(topics.CAMERA_INFO)
    probe.wait_for(lambda: probe.messages(info), 60, "camera_info")
    assert list(probe.messages(info)[-1].d) == pytest.approx([-0.2, 0, 0, 0, 0])


def test_a_compressed_stream_is_found_on_the_topic_and_a_bump_is_recalibrated(nodes, probe):
    from test_webcam import render
    camera, first, shots = render("webcam", [(0.30, 0.45, 1.0)])
    truth, rgb = shots[0]
    bumped = cv2.warpAffine(rgb, np.float32([[1, 0, 8], [0, 1, -6]]), (640, 480), borderMode=cv2.BORDER_REPLICATE)
    tracker = nodes.start("tracker", {"domain_file": "arena_a"})
    pose, diag = probe.listen_topic(topics.POSE), probe.listen_topic(topics.DIAGNOSTICS)
    pub_info = probe.publisher(topics.CAMERA_INFO)
    pub_jpeg = probe.node.create_publisher(CompressedImage, topics.IMAGE.name + "/compressed", topics.IMAGE.qos)
    info = CameraInfo(width=640, height=480, k=camera.K.ravel().tolist(), d=camera.D.tolist(),
                      distortion_model="plumb_bob")

    def send(frame, stamp):
        ok, data = cv2.imencode(".jpg", cv2.cvtColor(frame, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 80])
        msg = CompressedImage(format="rgb8; jpeg compressed bgr8", data=data.tobytes())
        msg.header.stamp.sec = stamp
        pub_info.publish(info)
        pub_jpeg.publish(msg)

    probe.wait_for(lambda: send(rgb, 1) or probe.messages(pose), 60, "a pose from the compressed stream")
    p = probe.messages(pose)[-1].pose.position
    assert 1000 * math.hypot(p.x - truth.x, p.y - truth.y) <= 5.0

    def after_bump():
        return [m.pose.position for m in probe.messages(pose) if m.header.stamp.sec == 2]
    probe.wait_for(lambda: send(bumped, 2) or "the camera moved" in nodes.log(tracker), 60, "the bump said")
    probe.wait_for(lambda: send(bumped, 2) or len(after_bump()) >= 3, 30, "poses after the bump")
    assert "images from overhead_camera/image_raw/compressed" in nodes.log(tracker)
    # Every pose of a bumped frame is the robot's (the new calibration; the image moved ~14 mm): none read
    # through the old calibration. Without D (it no longer fits) within 8 mm.
    for q in after_bump():
        assert 1000 * math.hypot(q.x - truth.x, q.y - truth.y) <= 8.0
    assert tracker.poll() is None, nodes.log(tracker)
