"""Benchmark: the teaching page's two targets, in Debian's chromium over real DDS.

1. **Camera frames on the page** (target ≥ 10 frames/s at 640 × 480 while a session runs):
   ``irldc-session --teacher web --domain arena_a`` (sim, tracker, learner, reward_estimator,
   teach_web as separate processes, real time) with the page open; a scripted person demonstrates,
   switches to learn and answers every decision (good where the domain's true reward's greedy
   policy agrees, bad elsewhere) while the page counts the JPEG frames it decodes and draws.
2. **Click → critique at the estimator** (target: median ≤ 50 ms on a quiet machine): learner,
   reward_estimator and teach_web on the 10 × 10 grid; for each decision the script clicks Good or
   Bad; the click's time is the browser event's (``performance.timeOrigin + event.timeStamp``), the
   arrival is when a probe node receives the ``irldc/critique`` teach_web published and the
   ``irldc/experience`` record carrying it (the learner ends the step as soon as the critique
   comes; the estimator subscribes to that same record).

With ``--screenshots DIR`` it also keeps the arena page mid-session and a highway page
(learner ``domain_mode: highway``, reward_estimator, teach_web), for docs/GUIDE.md.

    ./project run python benchmarks/bench_teach_web.py [--clicks 40] [--seconds 20] [--screenshots docs/figures]
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait(page, expression, timeout=60):
    page.wait_for_function(expression, timeout=timeout * 1000)


def ros_argv(name, params, package="irldc_ros"):
    from irldc_ros.packages import executable
    from irldc_ros.supervisor import ros_argv as argv
    return argv(executable(name, package), ["--ros-args"], params)


class Graph:
    """Child processes, stopped with SIGINT (then SIGKILL) at the end."""

    def __init__(self, folder):
        self.folder, self.procs = Path(folder), []

    def start(self, name, argv, **popen):
        log = open(self.folder / f"{name}.log", "w")
        opts = {"stdout": log, "stderr": subprocess.STDOUT, "stdin": subprocess.DEVNULL, **popen}
        proc = subprocess.Popen(argv, **opts)
        self.procs.append(proc)
        return proc

    def stop(self):
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in self.procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def judge(policy, decision):
    """A scripted person: good where the true reward's greedy policy takes the same action."""
    return "good" if policy[decision["state"]] == decision["action"] else "bad"


def answer(page, policy, last_step, timeout=30):
    """Wait for a decision after ``last_step``, read it for a reaction time (an answer sooner is meant for
    the one before: irldc_core.teaching.meant_step) and click its verdict; its step, or None on timeout."""
    try:
        wait(page, f"teach.decision && teach.decision.step > {last_step} && teach.mode === 'learn' && "
                   "performance.now() - teach.shownAt >= teach.config.reaction_ms", timeout)
    except Exception:                    # playwright's TimeoutError: no new decision came
        return None
    d = page.evaluate("teach.decision")
    page.click("#" + judge(policy, d))
    return d["step"]


def arena_frames(browser, args, tmp, shots):
    from irldc_core.domains.arena import ArenaWorld
    from irldc_core.evaluation import greedy_policy
    world = ArenaWorld("arena_a")
    policy = greedy_policy(world.mdp, world.true_theta)
    port = free_port()
    out = tmp / "arena"
    session = subprocess.Popen(["irldc-session", "--teacher", "web", "--domain", "arena_a", "--web-port", str(port),
                                "--batch", "5", "--out", str(out)],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    try:
        for line in session.stdout:
            lines.append(line)
            if "teach at http://" in line:
                break
        page = new_page(browser)
        page.goto(f"http://127.0.0.1:{port}/")
        wait(page, "window.teach && teach.connected && teach.frames > 0 && teach.state !== null", 120)
        page.keyboard.press("1")
        wait(page, "teach.mode === 'demonstrate'")
        for _ in range(4):                       # a few demonstrations, each once the last has ended
            state = page.evaluate("teach.state.state")
            page.click(f"#action-{policy[state]}")
            try:
                wait(page, f"teach.state.state !== {state}", 15)
            except Exception:
                pass
        page.keyboard.press("2")
        step, t_start = -1, time.monotonic()
        f0, c0 = page.evaluate("[teach.frames, performance.now()]")
        answered = 0
        while time.monotonic() - t_start < args.seconds:
            got = answer(page, policy, step, timeout=max(1.0, args.seconds - (time.monotonic() - t_start)))
            if got is not None:
                step, answered = got, answered + 1
        f1, c1, size = page.evaluate("[teach.frames, performance.now(), teach.frameSize]")
        fps = (f1 - f0) / ((c1 - c0) / 1000.0)
        if shots:
            wait(page, "teach.progress !== null && teach.progress.updates > 0", 60)
            page.screenshot(path=str(Path(shots) / "teach_web_arena.png"), full_page=True)
        page.click("#mode-satisfied")
        try:
            lines.append(session.communicate(timeout=120)[0])
        except subprocess.TimeoutExpired:
            print("   (the session had not ended 120 s after 'satisfied': stopped with Ctrl-C)")
        page.context.close()
    finally:
        if session.poll() is None:
            session.send_signal(signal.SIGINT)
            session.communicate(timeout=60)
    print(f"1. arena_a session at real time, page in chromium: {f1 - f0} frames of {size[0]}×{size[1]} "
          f"in {(c1 - c0) / 1000:.1f} s = {fps:.1f} frames/s (target ≥ 10); {answered} decisions answered")
    table = "".join(lines).split("critiques  normalised")
    if len(table) > 1:
        print("   the session's score table:\n   critiques  normalised" + table[1].rstrip().replace("\n", "\n   "))
    return fps


def grid_latency(browser, args, tmp):
    import rclpy
    from rclpy.node import Node

    from irldc_core import GridWorld
    from irldc_core.evaluation import greedy_policy
    from irldc_ros import messages as m
    from irldc_ros_base import topics
    world = GridWorld()
    policy = greedy_policy(world.mdp, world.true_theta)
    port = free_port()
    graph = Graph(tmp)
    rclpy.init()
    node = Node("latency_probe")
    lock = threading.Lock()
    critiques, experience = {}, {}

    def on_critique(msg):
        t = time.time()
        with lock:
            critiques.setdefault(int(msg.data[0]), t)

    def on_experience(msg):
        t = time.time()
        if len(msg.data) != len(m.EXPERIENCE_FIELDS) or msg.data[-1] not in (m.DEMONSTRATION, m.OWN):
            return                       # not a step (the learner's mode-change records, source 2)
        e = m.unpack_experience(msg, world.n_states, world.n_actions)
        if e.critique != m.NO_CRITIQUE:
            with lock:
                experience[e.step] = t

    node.create_subscription(topics.CRITIQUE.type, topics.CRITIQUE.name, on_critique, topics.CRITIQUE.qos)
    node.create_subscription(topics.EXPERIENCE.type, topics.EXPERIENCE.name, on_experience, topics.EXPERIENCE.qos)
    spinner = threading.Thread(target=rclpy.spin, args=(node,), daemon=True)
    spinner.start()
    try:
        graph.start("reward_estimator", ros_argv("reward_estimator", {"log_dir": str(tmp / "logs"), "resume": False}))
        graph.start("learner", ros_argv("learner", {"mode": "pause", "critique_window": 30.0, "step_period": 0.3,
                                                    "seed": 0}))
        graph.start("teach_web", ros_argv("teach_web", {"port": port}))
        page = open_when_up(browser, port)
        wait(page, "teach.connected && teach.state !== null && teach.estimate !== null")
        time.sleep(1.0)                  # let the probe's subscriptions match the publishers
        page.keyboard.press("2")
        step = -1
        for _ in range(args.clicks):
            got = answer(page, policy, step)
            if got is None:
                break
            step = got
        wait(page, f"teach.critiqued[{step}] !== undefined")
        time.sleep(1.0)
        clicks = page.evaluate("teach.clicks")
        page.context.close()
    finally:
        graph.stop()
        node.destroy_node()
        rclpy.try_shutdown()
    with lock:
        to_critique = [critiques[c["step"]] * 1e3 - c["t"] for c in clicks if c["step"] in critiques]
        to_estimator = [experience[c["step"]] * 1e3 - c["t"] for c in clicks if c["step"] in experience]
    a, b = np.array(to_critique), np.array(to_estimator)
    print(f"2. grid_10x10, {len(clicks)} clicks on Good/Bad in chromium "
          f"({len(b)} reached the estimator's topic):")
    print(f"   click → irldc/critique published by teach_web: median {np.median(a):.1f} ms, "
          f"95th percentile {np.percentile(a, 95):.1f} ms")
    print(f"   click → irldc/experience with the critique (what the estimator receives): median {np.median(b):.1f} ms, "
          f"95th percentile {np.percentile(b, 95):.1f} ms, max {b.max():.1f} ms (target: median ≤ 50 ms)")
    return float(np.median(b))


def highway_screenshot(browser, tmp, shots):
    from irldc_core.domains.highway import HighwayWorld
    from irldc_core.evaluation import greedy_policy
    world = HighwayWorld()
    policy = greedy_policy(world.mdp, world.true_theta)
    port = free_port()
    graph = Graph(tmp)
    try:
        graph.start("reward_estimator", ros_argv("reward_estimator", {"domain_file": "highway", "batch": 5,
                                                                      "log_dir": str(tmp / "hw-logs"), "resume": False}))
        graph.start("learner", ros_argv("learner", {"domain_file": "highway", "domain_mode": "highway", "seed": 3,
                                                    "critique_window": 30.0, "step_period": 0.2}))
        graph.start("teach_web", ros_argv("teach_web", {"domain_file": "highway", "port": port}))
        page = open_when_up(browser, port)
        wait(page, "teach.connected && teach.state !== null && teach.estimate !== null")
        page.keyboard.press("1")
        wait(page, "teach.mode === 'demonstrate'")
        for _ in range(12):
            state = page.evaluate("teach.state.state")
            page.click(f"#action-{policy[state]}")
            time.sleep(0.4)
        page.keyboard.press("2")
        step = -1
        for _ in range(12):
            got = answer(page, policy, step)
            if got is None:
                break
            step = got
        wait(page, f"teach.critiqued[{step}] !== undefined && teach.decision.step > {step}")
        wait(page, "teach.progress !== null && teach.progress.updates > 1")
        page.screenshot(path=str(Path(shots) / "teach_web_highway.png"), full_page=True)
        page.context.close()
    finally:
        graph.stop()
    print(f"3. highway page kept in {Path(shots) / 'teach_web_highway.png'}")


def open_when_up(browser, port, timeout=60):
    """A page on teach_web's URL, once the node (just started) serves it."""
    page = new_page(browser)
    deadline = time.monotonic() + timeout
    while True:
        try:
            page.goto(f"http://127.0.0.1:{port}/")
            return page
        except Exception:                # playwright's Error: connection refused, not up yet
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def new_page(browser):
    # Playwright's waits evaluate JavaScript, which the page's Content-Security-Policy forbids.
    return browser.new_context(bypass_csp=True, viewport={"width": 1200, "height": 1000}).new_page()


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--clicks", type=int, default=40, help="critiques clicked on the grid (default: %(default)s)")
    p.add_argument("--seconds", type=float, default=20.0,
                   help="seconds of the arena session over which the frame rate is counted (default: %(default)s)")
    p.add_argument("--screenshots", default=None, help="folder for the arena and highway screenshots")
    p.add_argument("--only", choices=("arena", "grid", "highway"), default=None, help="run one part")
    args = p.parse_args(argv)
    if not os.access(CHROMIUM, os.X_OK):
        print("bench_teach_web: needs Debian's chromium (apt-get install chromium)", file=sys.stderr)
        return 2
    from playwright.sync_api import sync_playwright

    from irldc_ros.domain_ids import claim_domain_id
    domain_id, lock = claim_domain_id()
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    tmp = Path(tempfile.mkdtemp(prefix="irldc-bench-web-"))
    if args.screenshots:
        Path(args.screenshots).mkdir(parents=True, exist_ok=True)
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; logs in {tmp}")
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        try:
            if args.only in (None, "arena"):
                arena_frames(browser, args, tmp, args.screenshots)
            if args.only in (None, "grid"):
                grid_latency(browser, args, tmp)
            if args.screenshots and args.only in (None, "highway"):
                highway_screenshot(browser, tmp, args.screenshots)
        finally:
            browser.close()
    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    lock.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
