"""The page's camera from a webcam that sends only JPEG (``image_raw/compressed``), through a tilted, distorted lens.

Frames rendered by pybullet as the suite's "webcam" condition (epuck_sim.webcam), published by this test
as sensor_msgs/CompressedImage with the lens's ``D`` in camera_info, as usb_cam does over a network;
teach_web shows them in Debian's chromium (it reads whichever of the raw and compressed topics speaks).
"""

import cv2
import pytest
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import CameraInfo, CompressedImage

from irldc_ros_base import topics
from irldc_ros_base.conversions import yaw_quaternion
from web_helpers import open_page, start_teach_web, web_diag

pytestmark = pytest.mark.ros


def test_the_page_shows_a_compressed_webcam_stream(nodes, probe, browser_page):
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "epuck"))
    from test_webcam import render
    camera, first, shots = render("webcam", [(0.30, 0.45, 1.0)])
    truth, rgb = shots[0]
    ok, data = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 80])
    jpeg = CompressedImage(format="rgb8; jpeg compressed bgr8", data=data.tobytes())
    info = CameraInfo(width=640, height=480, k=camera.K.ravel().tolist(), d=camera.D.tolist(),
                      distortion_model="plumb_bob")
    pose = PoseStamped()
    pose.header.frame_id = topics.ARENA_FRAME
    pose.pose.position.x, pose.pose.position.y = truth.x, truth.y
    pose.pose.orientation = yaw_quaternion(truth.yaw)
    web, url = start_teach_web(nodes, probe, {"domain_file": "arena_a"})
    pubs = (probe.node.create_publisher(CompressedImage, topics.IMAGE.name + "/compressed", topics.IMAGE.qos),
            probe.publisher(topics.CAMERA_INFO), probe.publisher(topics.POSE))
    page = browser_page
    open_page(page, url)

    def send():
        for pub, msg in zip(pubs, (jpeg, info, pose)):
            pub.publish(msg)
        return int(web_diag(probe).get("camera frames sent", "0")) >= 5
    probe.wait_for(send, 60, "five camera frames sent to the page")
    page.wait_for_function("teach.frames >= 3", timeout=30_000)
    assert page.evaluate("teach.frameSize") == [640, 480]
    assert "not calibrated" not in nodes.log(web)        # the lens undistorted with D, the arena found
    assert page.errors == [] and web.poll() is None
