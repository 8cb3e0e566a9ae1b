"""A person's timing through the page (real chromium, real learner, estimator and teach_web over DDS).

The rules are irldc_core.teaching's (tested there without DDS on an injected clock); here the
boundary cases go through the whole path: an answer begun just after the next decision appeared is
credited to the decision the person was reading, one a little later to the new one; a second quick
press is not sent; an answer past the grace is shown as "too late for step N", never moved on; a
key whose button is greyed out sends nothing and says why. The estimator's log holds exactly the
answers that were meant.
"""

import json

import pytest

from irldc_core import experience_log as xlog
from irldc_core.teaching import GRACE, REACTION
from irldc_ros import messages as m
from irldc_ros_base import topics

from web_helpers import open_page, screenshot, start_teach_web

pytestmark = pytest.mark.ros
WINDOW = 2.0
LEARNER = {"mode": "pause", "critique_window": WINDOW, "critique_grace": GRACE, "step_period": 0.0, "seed": 4,
           "exploration": "random"}


def after_shown(page, seconds, step_above=None):
    """Wait in the page until a decision (newer than ``step_above``) has been on screen ``seconds``."""
    cond = f"teach.decision && teach.decision.step > {step_above}" if step_above is not None else "teach.decision"
    page.wait_for_function(f"{cond} && performance.now() - teach.shownAt >= {1000 * seconds}", timeout=30_000,
                           polling=5)
    return page.evaluate("teach.decision.step")


def verdict(page, step):
    page.wait_for_function(f"teach.events.some((e) => e.event === 'verdict' && e.step === {step})", timeout=30_000)
    return page.evaluate(f"teach.events.find((e) => e.event === 'verdict' && e.step === {step})")


def test_each_answer_lands_on_the_decision_the_person_was_reading(nodes, probe, browser_page, tmp_path):
    logs = tmp_path / "logs"
    nodes.start("reward_estimator", {"log_dir": str(logs), "resume": False, "batch": 1000})
    nodes.start("learner", LEARNER)
    _, url = start_teach_web(nodes, probe)
    page = browser_page
    open_page(page, url)
    page.wait_for_function("teach.state !== null && teach.listening === true", timeout=30_000)
    assert "Press 1 (demonstrate)" in page.inner_text("#next")          # the first step, said on load

    page.keyboard.press("g")                  # paused: the greyed-out Good does nothing, and says why
    page.wait_for_function("teach.notice && teach.notice.text.includes('press 2 (learn)')", timeout=30_000)
    page.keyboard.press("ArrowUp")            # a move outside demonstrate mode: the same
    page.wait_for_function("teach.notice.text.includes('press 1 (demonstrate)')", timeout=30_000)

    page.keyboard.press("2")
    page.wait_for_function("teach.mode === 'learn'", timeout=30_000)
    d0 = after_shown(page, 0.0)
    page.wait_for_function("document.getElementById('countdown').textContent.includes('s left to answer')",
                           timeout=30_000)
    screenshot(page, "teach_web_countdown.png")

    # no answer in d0's window: d1 appears; 0.2 s later the person answers what they were reading, d0
    d1 = after_shown(page, 0.2, step_above=d0)
    page.keyboard.press("g")
    v0 = verdict(page, d0)
    assert v0["reason"] == "accepted" and v0["value"] == 1, v0
    assert page.evaluate(f"teach.critiqued[{d1}]") is None
    page.wait_for_function("teach.notice && teach.notice.text.includes('the decision you were answering')",
                           timeout=30_000)

    # later than a reaction time after d1 appeared: for d1 (still in its window)
    after_shown(page, REACTION + 0.2, step_above=d0)
    assert page.evaluate("teach.decision.step") == d1, "d1's window closed before a timely answer"
    page.keyboard.press("b")
    v1 = verdict(page, d1)
    assert v1["reason"] == "accepted" and v1["value"] == -1, v1

    # the answer advanced the learner: d2 appears at once; a second quick press is meant for d1 (answered)
    d2 = after_shown(page, 0.05, step_above=d1)
    page.keyboard.press("g")
    page.wait_for_function(f"teach.notice && teach.notice.text === 'step {d1} already has your answer'",
                           timeout=30_000)

    # an answer naming d2 once its window and grace are over: too late, shown so, never moved to a later step
    after_shown(page, 0.0, step_above=d2 + 1)
    page.wait_for_function(f"teach.decision.step >= {d2 + 2}", timeout=30_000)
    page.evaluate("text => teach.ws.send(text)", json.dumps({"type": "critique", "value": "good", "step": d2}))
    late = verdict(page, d2)
    assert late["reason"] == "late", late
    page.wait_for_function(f"teach.notice && teach.notice.text.startsWith('too late for step {d2}')", timeout=30_000)
    screenshot(page, "teach_web_too_late.png")

    page.keyboard.press(" ")                  # pause; a key now sends nothing
    page.wait_for_function("teach.mode === 'pause'", timeout=30_000)
    page.keyboard.press("b")
    page.wait_for_function("teach.notice && teach.notice.text.includes('paused; press 2')", timeout=30_000)

    # the estimator holds exactly the two answers meant, on the decisions meant
    def critiques():
        session = xlog.latest_session(logs)
        loaded = xlog.load(session) if session else None
        return None if loaded is None else [(e.step, e.critique) for e in loaded.experience
                                            if e.critique != m.NO_CRITIQUE]
    probe.wait_for(lambda: critiques() == [(d0, m.GOOD), (d1, m.BAD)], 30, "the two answers in the log")
    assert page.errors == []
