"""What real camera drivers send: every accepted encoding and compression tracks the same, the rest is refused.

One frame rendered by pybullet (the webcam condition: tilted, distorted, noisy), sent as each
``sensor_msgs/Image`` encoding a driver uses (usb_cam, v4l2_camera: rgb8, bgr8, yuv422, yuv422_yuy2,
mono8; rgba8/bgra8) and as ``sensor_msgs/CompressedImage`` (JPEG, PNG), checked by
:mod:`irldc_ros.epuck.inputs` and tracked.
"""

import math

import cv2
import numpy as np
import pytest
from sensor_msgs.msg import CameraInfo, CompressedImage, Image

from irldc_ros.epuck import inputs, tracking
from irldc_ros.epuck.inputs import InputError
from irldc_ros.epuck.robot import MARKER_HEIGHT


@pytest.fixture(scope="module")
def shot():
    from test_webcam import render
    camera, first, shots = render("webcam", [(0.30, 0.45, 1.0)])
    truth, rgb = shots[0]
    return camera, truth, rgb, tracking.calibrate(first, camera.K, (0.72, 0.72), camera.D)


def yuv(rgb, order):
    """``rgb`` as a camera packs 4:2:2 (BT.601, video range): UYVY (ROS yuv422) or YUYV (yuv422_yuy2)."""
    r, g, b = (rgb[:, :, i].astype(np.float64) for i in range(3))
    y = 16 + (65.481 * r + 128.553 * g + 24.966 * b) / 255
    u = 128 + (-37.797 * r - 74.203 * g + 112.0 * b) / 255
    v = 128 + (112.0 * r - 93.786 * g - 18.214 * b) / 255
    y = np.clip(np.round(y), 0, 255).astype(np.uint8)
    u2 = np.clip(np.round((u[:, 0::2] + u[:, 1::2]) / 2), 0, 255).astype(np.uint8)
    v2 = np.clip(np.round((v[:, 0::2] + v[:, 1::2]) / 2), 0, 255).astype(np.uint8)
    out = np.empty((rgb.shape[0], rgb.shape[1] * 2), np.uint8)
    if order == "uyvy":
        out[:, 0::4], out[:, 1::4], out[:, 2::4], out[:, 3::4] = u2, y[:, 0::2], v2, y[:, 1::2]
    else:
        out[:, 0::4], out[:, 1::4], out[:, 2::4], out[:, 3::4] = y[:, 0::2], u2, y[:, 1::2], v2
    return out


def as_image(rgb, encoding, pad=0):
    h, w = rgb.shape[:2]
    pixels = {"rgb8": rgb, "bgr8": rgb[:, :, ::-1], "rgba8": np.dstack([rgb, np.full((h, w), 255, np.uint8)]),
              "bgra8": np.dstack([rgb[:, :, ::-1], np.zeros((h, w), np.uint8)]),
              "mono8": cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), "yuv422": yuv(rgb, "uyvy"),
              "yuv422_yuy2": yuv(rgb, "yuyv")}[encoding]
    rows = np.ascontiguousarray(pixels).reshape(h, -1)
    rows = np.hstack([rows, np.zeros((h, pad), np.uint8)])
    return Image(width=w, height=h, encoding=encoding, step=rows.shape[1], data=rows.tobytes())


def compressed(rgb, fmt, quality=80):
    ext, flag = (".jpg", [cv2.IMWRITE_JPEG_QUALITY, quality]) if fmt == "jpeg" else (".png", [])
    ok, data = cv2.imencode(ext, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), flag)
    return CompressedImage(format=f"rgb8; {fmt} compressed bgr8", data=data.tobytes())


@pytest.mark.parametrize("encoding", ["rgb8", "bgr8", "rgba8", "bgra8", "yuv422", "yuv422_yuy2"])
def test_each_encoding_tracks_the_robot(shot, encoding):
    camera, truth, rgb, cal = shot
    got = inputs.check_image(as_image(rgb, encoding, pad=8))
    assert got.shape == rgb.shape
    if encoding.startswith("yuv"):            # chroma at half the width: close, not equal
        assert np.abs(got.astype(int) - rgb).mean() < 6
    else:
        assert np.array_equal(got, rgb)
    pose = tracking.estimate_pose(got, cal, MARKER_HEIGHT)
    assert 1000 * math.hypot(pose.x - truth.x, pose.y - truth.y) <= 5.0


def test_mono8_is_taken_but_has_no_colour_for_the_markers(shot):
    camera, truth, rgb, cal = shot
    grey = inputs.check_image(as_image(rgb, "mono8"))
    assert grey.shape == rgb.shape and (grey[:, :, 0] == grey[:, :, 2]).all()
    assert tracking.estimate_pose(grey, cal, MARKER_HEIGHT) is None      # lost, never a guess


@pytest.mark.parametrize("fmt", ["jpeg", "png"])
def test_compressed_images_track_the_robot(shot, fmt):
    camera, truth, rgb, cal = shot
    intrinsics = inputs.Intrinsics(camera.K, 640, 480)
    got = inputs.check_compressed(compressed(rgb, fmt), intrinsics)
    assert got.shape == rgb.shape
    pose = tracking.estimate_pose(got, cal, MARKER_HEIGHT)
    assert 1000 * math.hypot(pose.x - truth.x, pose.y - truth.y) <= 5.0


def reason(check, *args):
    with pytest.raises(InputError) as info:
        check(*args)
    return info.value.reason


def test_bad_compressed_images_are_refused_before_decoding(shot):
    camera, truth, rgb, cal = shot
    good = compressed(rgb[:48, :64], "png")
    assert reason(inputs.check_compressed, CompressedImage(format="tiff", data=good.data)) == "bad_format"
    assert reason(inputs.check_compressed, CompressedImage(format="jpeg", data=b"")) == "bad_size"
    assert reason(inputs.check_compressed, CompressedImage(format="jpeg", data=b"not an image" * 10)) == "undecodable"
    # A PNG whose header claims 100000 x 100000 px (a decompression bomb) is refused from the header alone.
    bomb = bytearray(good.data)
    bomb[16:24] = (100000).to_bytes(4, "big") * 2
    assert reason(inputs.check_compressed, CompressedImage(format="png", data=bytes(bomb))) == "bad_size"
    truncated = CompressedImage(format="jpeg", data=compressed(rgb, "jpeg").data[:400])
    assert reason(inputs.check_compressed, truncated) == "undecodable"
    assert reason(inputs.check_compressed, compressed(rgb, "jpeg"), inputs.Intrinsics(camera.K, 320, 240)) == \
        "size_mismatch"
    assert inputs.compressed_size(bytes(compressed(rgb, "jpeg").data)) == ("jpeg", 640, 480)
    assert inputs.compressed_size(bytes(good.data)) == ("png", 64, 48)


def test_camera_info_distortion_is_read_and_checked():
    from epuck_sim.webcam import suite_camera
    camera = suite_camera("webcam")
    info = CameraInfo(width=640, height=480, k=camera.K.ravel().tolist(), d=camera.D.tolist(),
                      distortion_model="plumb_bob")
    got = inputs.check_camera_info(info)
    assert np.array_equal(got.D, camera.D) and got.same(got) and not got.same(got._replace(D=None))
    info.d = [0.0] * 5
    assert inputs.check_camera_info(info).D is None
    for model, d, why in (("equidistant", [0.1, 0, 0, 0], "unsupported_distortion"),
                          ("plumb_bob", [0.1, 0, 0], "unsupported_distortion"),
                          ("plumb_bob", [1e6, 0, 0, 0, 0], "unsupported_distortion"),
                          ("plumb_bob", [math.nan, 0, 0, 0, 0], "not_finite")):
        info.distortion_model, info.d = model, d
        assert reason(inputs.check_camera_info, info) == why
