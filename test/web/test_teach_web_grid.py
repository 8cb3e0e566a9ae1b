"""teach_web in a real browser over a real graph (grid): what the person clicks reaches the estimator.

learner, reward_estimator and teach_web are the built executables over real DDS on a private
domain; the page is Debian's chromium. The learner waits for each critique (a long
``critique_window``), so every decision on the page is one the person answers.
"""

import json

import numpy as np
import pytest
from std_msgs.msg import Int32MultiArray

from irldc_core import GridWorld
from irldc_core import experience_log as xlog
from irldc_ros import messages as m
from irldc_ros.reward_map import cell_rewards
from irldc_ros_base import topics

from web_helpers import demonstrate_until_recorded, open_page, screenshot, start_teach_web, web_diag

pytestmark = pytest.mark.ros

LEARNER = {"mode": "pause", "critique_window": 60.0, "step_period": 0.05, "seed": 0, "exploration": "greedy"}


def read(page):
    """A person reads the decision before answering: past the reaction time (irldc_core.teaching.REACTION),
    an answer names the decision on screen, not the one before it."""
    page.wait_for_function("performance.now() - teach.shownAt > teach.config.reaction_ms", timeout=30_000)


def estimator_diag(probe):
    return probe.diag(topics.DIAGNOSTICS.name, "/reward_estimator") or {}


def test_clicks_and_keys_on_the_page_are_the_critiques_the_estimator_records(nodes, probe, browser_page, tmp_path):
    world = GridWorld()
    page = browser_page
    logs = tmp_path / "logs"
    nodes.start("reward_estimator", {"log_dir": str(logs), "resume": False, "batch": 1000})
    nodes.start("learner", LEARNER)
    web, url = start_teach_web(nodes, probe)
    probe.wait_for(lambda: estimator_diag(probe).get("records") == "0", 60, "the estimator's diagnostics")
    open_page(page, url)
    page.wait_for_function("teach.state !== null && teach.estimate !== null", timeout=30_000)
    # θ = 0 prefers no move: no arrows drawn (not "up" everywhere, the first of five tied actions)
    assert page.evaluate("teach.estimate.moves === undefined")

    # demonstrate: the mode button, then an arrow key (→ is 'right' on a grid)
    page.click("#mode-demonstrate")
    page.wait_for_function("teach.mode === 'demonstrate'", timeout=30_000)
    start = page.evaluate("teach.state.state")
    demonstrate_until_recorded(page, probe, "ArrowRight", lambda: estimator_diag(probe).get("demonstrations") == "1")
    draws = page.evaluate("teach.mapDraws")

    # learn: the estimator refits on the demonstration and the page redraws the map with that θ
    page.keyboard.press("2")
    page.wait_for_function("teach.mode === 'learn'", timeout=30_000)
    page.wait_for_function(f"teach.mapDraws > {draws}", timeout=30_000)
    page.wait_for_function("teach.decision !== null", timeout=30_000)
    first = page.evaluate("teach.decision")
    assert first["words"] in page.inner_text("#decision")
    page.click("#good")
    page.wait_for_function(f"teach.critiqued[{first['step']}] === 1", timeout=30_000)
    page.wait_for_function(f"teach.decision.step > {first['step']}", timeout=30_000)
    second = page.evaluate("teach.decision")
    read(page)
    page.keyboard.press("b")
    page.wait_for_function(f"teach.critiqued[{second['step']}] === -1", timeout=30_000)
    probe.wait_for(lambda: estimator_diag(probe).get("critiques") == "2", 30, "both critiques at the estimator")
    screenshot(page, "teach_web_grid.png")

    # exactly those critiques, for those decisions, in the estimator's durable session log
    loaded = xlog.load(xlog.latest_session(logs))
    critiqued = [(e.step, e.state, e.action, e.critique) for e in loaded.experience if e.critique != m.NO_CRITIQUE]
    assert critiqued == [(first["step"], first["state"], first["action"], m.GOOD),
                         (second["step"], second["state"], second["action"], m.BAD)]
    demo = loaded.experience[0]
    assert (demo.state, demo.action, demo.source) == (start, 3, m.DEMONSTRATION)

    # an update redraws the reward map with the new θ: the values drawn are R_θ per cell
    draws = page.evaluate("teach.mapDraws")
    reply = probe.call_trigger(topics.UPDATE_REWARD)
    page.wait_for_function(f"teach.mapDraws > {draws}", timeout=30_000)
    page.wait_for_function(f"teach.progress && teach.progress.updates === {reply['updates']}", timeout=30_000)
    drawn = np.array(page.evaluate("teach.mapValues"))
    np.testing.assert_allclose(drawn, cell_rewards(world, reply["theta"]), atol=1e-9)
    page.wait_for_function("teach.estimate.moves !== undefined", timeout=30_000)   # a fitted θ prefers moves
    assert page.evaluate("teach.progress.curve.length") >= 2          # a point per update since learn mode
    # the page node's diagnostics come once a period: wait for the one that counts both critiques
    probe.wait_for(lambda: web_diag(probe).get("critiques") == "2", 30, "the page node's diagnostics")
    assert web_diag(probe).get("rejected total") == "0"
    assert page.errors == []
    assert web.poll() is None


def test_without_a_true_reward_the_curve_is_the_estimators_log_likelihood(nodes, probe, browser_page, tmp_path):
    from irldc_core.domains.spec import builtin_domain_path
    text = builtin_domain_path("grid_10x10").read_text()
    domain = tmp_path / "no_truth.yaml"
    domain.write_text("\n".join(line for line in text.splitlines() if not line.startswith("true_theta")) + "\n")
    nodes.start("reward_estimator", {"domain_file": str(domain), "log_dir": str(tmp_path / "logs"), "resume": False})
    nodes.start("learner", dict(LEARNER, domain_file=str(domain)))
    _, url = start_teach_web(nodes, probe, {"domain_file": str(domain)})
    page = browser_page
    open_page(page, url)
    assert page.evaluate("teach.config.curve") == "log-likelihood"
    page.wait_for_function("teach.state !== null", timeout=30_000)
    probe.wait_for(lambda: estimator_diag(probe).get("records") is not None, 60, "the estimator's diagnostics")
    page.keyboard.press("1")
    page.wait_for_function("teach.mode === 'demonstrate'", timeout=30_000)
    demonstrate_until_recorded(page, probe, "ArrowUp", lambda: estimator_diag(probe).get("demonstrations") == "1")
    page.keyboard.press("2")
    page.wait_for_function("teach.progress && teach.progress.curve.length >= 1", timeout=30_000)
    first = page.evaluate("teach.progress.curve[0]")
    values = probe.wait_for(lambda: estimator_diag(probe) if estimator_diag(probe).get("updates") == "1" else None,
                            30, "the estimator's update")
    assert first == [0, pytest.approx(float(values["log-likelihood"]), rel=1e-5)]
    assert "log-likelihood" in page.inner_text("#counts")


def test_budget_mode_the_page_says_whether_a_decision_asks_and_takes_no_critique_where_it_does_not(
        nodes, probe, browser_page):
    """irldc/critique_request [step, 0]: "not asking", Good / Bad disabled, g refused in the page and a
    critique sent anyway refused by teach_web; [step, 1] (before or after its decision): "asking"."""
    critique = probe.listen_topic(topics.CRITIQUE)
    web, url = start_teach_web(nodes, probe)
    page = browser_page
    open_page(page, url)
    mode, decisions, requests = (probe.publisher(t) for t in (topics.MODE, topics.DECISION, topics.CRITIQUE_REQUEST))
    for pub in (mode, decisions, requests):
        probe.wait_matched(pub)
    mode.publish(m.pack_mode(m.LEARN))
    page.wait_for_function("teach.mode === 'learn'", timeout=30_000)

    requests.publish(m.pack_critique_request(m.CritiqueRequest(5, False)))
    decisions.publish(m.pack_decision(m.Decision(5, 23, 3)))
    page.wait_for_function("teach.decision && teach.decision.step === 5 && teach.requests[5] === false",
                           timeout=30_000)
    assert page.inner_text("#asking") == "not asking — acting on"
    assert page.is_disabled("#good") and page.is_disabled("#bad")
    screenshot(page, "teach_web_not_asking.png")
    page.keyboard.press("g")                                    # refused in the page: nothing is sent
    step5 = json.dumps({"type": "critique", "value": "good", "step": 5})
    page.evaluate("text => teach.ws.send(text)", step5)          # sent anyway: refused by teach_web
    probe.wait_for(lambda: web_diag(probe).get("rejected websocket not_requested") == "1", 30,
                   "the critique of a decision that did not ask refused")
    page.wait_for_function("teach.notices.some((t) => t.includes('did not ask'))", timeout=30_000)
    assert "step 5 did not ask for a critique" in page.inner_text("#notice")

    decisions.publish(m.pack_decision(m.Decision(6, 23, 4)))    # its request after it: wait, then the label follows
    page.wait_for_function("teach.decision.step === 6", timeout=30_000)
    assert page.inner_text("#asking") == "waiting for the learner: asking or not"
    assert page.is_disabled("#good") and page.is_disabled("#bad")
    requests.publish(m.pack_critique_request(m.CritiqueRequest(6, True)))
    page.wait_for_function("document.getElementById('asking').textContent === 'asking: Good / Bad'",
                           timeout=30_000)
    assert not page.is_disabled("#good")
    read(page)
    page.click("#good")
    page.wait_for_function("teach.critiqued[6] === 1", timeout=30_000)

    # a learner restarted in budget mode: its first request (before its decision) survives the new numbering
    requests.publish(m.pack_critique_request(m.CritiqueRequest(2, False)))
    decisions.publish(m.pack_decision(m.Decision(2, 23, 1)))
    page.wait_for_function("teach.decision.step === 2", timeout=30_000)
    assert page.inner_text("#asking") == "not asking — acting on" and page.is_disabled("#good")

    # a learner restarted without budget mode: the steps start over, the old requests are forgotten
    # and every decision asks
    decisions.publish(m.pack_decision(m.Decision(0, 23, 0)))
    page.wait_for_function("teach.decision.step === 0", timeout=30_000)
    assert page.inner_text("#asking") == ""
    read(page)
    page.keyboard.press("b")
    page.wait_for_function("teach.critiqued[0] === -1", timeout=30_000)
    probe.wait_for(lambda: len(probe.messages(critique)) == 2, 30, "two critiques")
    assert [m.unpack_critique(x) for x in probe.messages(critique)] == [m.Critique(6, m.GOOD), m.Critique(0, m.BAD)]

    # malformed requests are rejected and counted, as teleop_key does; the page keeps the last good word
    for data in ([8], [8, 2], [-1, 1]):
        requests.publish(Int32MultiArray(data=data))
    probe.wait_for(lambda: web_diag(probe).get("rejected irldc/critique_request") == "3", 30,
                   "three malformed requests counted")
    values = web_diag(probe)
    assert (values.get("rejected irldc/critique_request wrong_length"),
            values.get("rejected irldc/critique_request bad_step"),
            values.get("rejected irldc/critique_request bad_value")) == ("1", "1", "1")
    assert values.get("rejected total") == "4" and values.get("critiques") == "2"
    assert page.inner_text("#asking") == "" and page.errors == []
    assert web.poll() is None
