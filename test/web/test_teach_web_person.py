"""What the page says a person should know: no learner listening, the robot paused while no page is
open, and the session's end with where its results are (real chromium, teach_web over DDS)."""

import signal

import pytest

from irldc_ros import messages as m
from irldc_ros_base import topics

from web_helpers import open_page, screenshot, start_teach_web

pytestmark = pytest.mark.ros


def test_with_no_learner_listening_the_page_says_so_and_a_key_sends_nothing(nodes, probe, browser_page):
    _, url = start_teach_web(nodes, probe)
    page = browser_page
    open_page(page, url)
    page.wait_for_function("teach.listening === false", timeout=30_000)
    assert "no learner is listening" in page.inner_text("#link")
    mode = probe.publisher(topics.MODE)
    probe.wait_matched(mode)
    mode.publish(m.pack_mode(m.DEMONSTRATE))
    page.wait_for_function("teach.mode === 'demonstrate'", timeout=30_000)
    assert page.is_disabled("#action-0")
    page.keyboard.press("ArrowUp")
    page.wait_for_function("teach.notice && teach.notice.text === 'no learner is listening: nothing was sent'",
                           timeout=30_000)
    screenshot(page, "teach_web_no_learner.png")


def test_the_robot_pauses_when_the_last_page_closes_and_the_page_says_so_on_return(nodes, probe, chromium):
    modes = probe.listen_topic(topics.MODE)
    _, url = start_teach_web(nodes, probe)
    context = chromium.new_context(bypass_csp=True)
    page = context.new_page()
    open_page(page, url)
    page.keyboard.press("2")
    probe.wait_for(lambda: [x.data for x in probe.messages(modes)][-1:] == ["learn"], 30, "mode learn")
    page.close()
    probe.wait_for(lambda: [x.data for x in probe.messages(modes)][-1:] == ["pause"], 30,
                   "mode pause once no page is open")
    page = context.new_page()
    open_page(page, url)
    page.wait_for_function("teach.mode === 'pause'", timeout=30_000)
    page.wait_for_function("teach.notice && teach.notice.text.startsWith('paused while no page was open')",
                           timeout=30_000)
    context.close()


def test_when_the_session_ends_the_page_says_where_its_results_are(nodes, probe, browser_page, tmp_path):
    web, url = start_teach_web(nodes, probe, {"results_dir": str(tmp_path / "run 3")})
    page = browser_page
    open_page(page, url)
    web.send_signal(signal.SIGINT)
    assert web.wait(timeout=30) == 0
    page.wait_for_function("teach.connected === false", timeout=30_000)
    assert page.inner_text("#link") == f"session ended — results in {tmp_path / 'run 3'}"
    assert page.inner_text("#notice") == f"session ended — results in {tmp_path / 'run 3'}"
    assert page.inner_text("#next") == (f"The session has ended; its results are in {tmp_path / 'run 3'}. "
                                        "Start a new session to teach on.")
    screenshot(page, "teach_web_session_ended.png")
    page.keyboard.press("2")                 # a key after the end: said in words, not sent
    assert page.inner_text("#notice") == "the session has ended: nothing was sent"
