"""The arena on the page: the overhead camera's frames arrive in chromium with the tracked pose.

Real sim (pybullet, TinyRenderer camera at 640 × 480) and tracker processes at real time, teach_web
on the arena, the page in Debian's chromium.
"""

import pytest

from web_helpers import open_page, screenshot, start_teach_web, web_diag

pytestmark = pytest.mark.ros


def test_the_page_shows_the_overhead_camera_with_the_tracked_pose(nodes, probe, browser_page):
    nodes.start("sim", {"domain_file": "arena_a", "real_time_factor": 1.0, "start": "[1, 1, 0]"}, package="epuck_sim")
    nodes.start("tracker", {"domain_file": "arena_a", "use_sim_time": True}, package="irldc_ros")
    web, url = start_teach_web(nodes, probe, {"domain_file": "arena_a", "use_sim_time": True})
    page = browser_page
    open_page(page, url)
    page.wait_for_function("teach.frames >= 10 && teach.pose !== null", timeout=60_000)
    assert page.evaluate("teach.frameSize") == [640, 480]
    pose = page.evaluate("teach.pose")
    assert abs(pose["x"] - 0.18) < 0.02 and abs(pose["y"] - 0.18) < 0.02        # cell (1, 1): its centre
    assert "tracked pose" in page.inner_text("#where")
    screenshot(page, "teach_web_arena.png")
    probe.wait_for(lambda: int(web_diag(probe).get("camera frames sent", "0")) >= 10, 30, "the frames counted")
    assert web_diag(probe).get("pages connected") == "1"
    assert page.errors == []
    assert web.poll() is None
