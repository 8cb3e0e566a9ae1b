"""Benchmark: answers timed as a person's land on the decision the person meant (page and keyboard).

The target (the issue "A person's timing"): through the page in Chromium, answers timed as a
person's — uniform over 4.5–5.6 s after a decision appears, and over 0.2–1.5 s; a key pressed less
than 0.5 s (``irldc_core.teaching.REACTION``) after the next decision appeared was meant for the one
before — give **0 answers credited to a decision the person had not yet read** and **0 critiques no
answer meant**, over ≥ 40 answers, **at least half accepted**. The same through ``teleop_key``.

The graph is a person's session's: the real ``learner`` (grid_10x10, ``critique_window`` 5.0, the
default ``critique_grace``, ``step_period`` 1.0: ``session_plan.PACE["person"]``) and
``reward_estimator`` (a fresh ``log_dir``), with ``teach_web`` and Debian's chromium
(``--teacher web``) or ``teleop_key`` in a pseudo-terminal (``--teacher keyboard``).

For each answer the script draws a delay (half of the answers from each range, shuffled), takes the
newest decision after the one the last key was meant for whose appearance plus that delay is still
ahead (a person answers each decision once), waits until that
long after the decision **appeared as the person saw it** (the page: a MutationObserver on the
decision's words; the terminal: the moment its ``step N: cell …`` line came out of the pty), presses
``g`` or ``b`` at random (a real key press: Playwright's keyboard, bytes on the pty master) and
records the step meant by the rule above, from the decisions seen and the key's time (the page:
the key event's ``timeStamp``; the terminal: when the byte was written) — computed here, not by the
code under test. At the end it reads the estimator's session log (``xlog.load(xlog.latest_session)``)
and counts: answers whose critique is on a step other than the one meant (or with the other value),
critiques in the log that no answer meant, and the share of answers the log holds.

    ./project run nice python benchmarks/bench_person_timing.py [--teacher web|keyboard|both] [--answers 48]
        [--seed 1] [--out result.json]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import select
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_teach_web import CHROMIUM, FLAGS, Graph, free_port, ros_argv  # noqa: E402

LATE = (4.5, 5.6)          # s after a decision appeared: answering near the end of its window
EARLY = (0.2, 1.5)         # s: answering quickly
WINDOW, STEP_PERIOD = 5.0, 1.0       # session_plan.PACE["person"]


def meant(seen, t, reaction):
    """The step a key pressed at ``t`` was meant for: ``seen`` is ``[(step, appeared_at)]`` in order of
    appearance (one clock with ``t``). The decision on screen at ``t``, or the one before it if it had
    appeared less than ``reaction`` seconds earlier. ``(meant, on_screen, shown_for)``."""
    shown = [(s, a) for s, a in seen if a <= t]
    if not shown:
        return None, None, None
    step, at = shown[-1]
    if t - at < reaction and len(shown) > 1:
        return shown[-2][0], step, t - at
    return step, step, t - at


def delays(n, rng):
    half = [rng.uniform(*LATE) for _ in range(n - n // 2)] + [rng.uniform(*EARLY) for _ in range(n // 2)]
    rng.shuffle(half)
    return half


def start_graph(graph, logs, seed):
    graph.start("reward_estimator", ros_argv("reward_estimator", {
        "domain_file": "grid_10x10", "log_dir": str(logs), "resume": False, "batch": 5, "batch_mode": "steps",
        "publish_warm": True}))
    graph.start("learner", ros_argv("learner", {
        "domain_file": "grid_10x10", "mode": "pause", "critique_window": WINDOW, "step_period": STEP_PERIOD,
        "seed": seed}))


def logged_critiques(logs, timeout=30.0, expect=None):
    """``{step: critique}`` of the estimator's session log (waiting until it holds ``expect`` records)."""
    from irldc_core import experience_log as xlog
    from irldc_ros import messages as m
    deadline = time.monotonic() + timeout
    while True:
        session = xlog.latest_session(logs)
        loaded = xlog.load(session) if session else None
        steps = {} if loaded is None else {e.step: e.critique for e in loaded.experience}
        if expect is None or all(s in steps for s in expect) or time.monotonic() > deadline:
            return {s: c for s, c in steps.items() if c != m.NO_CRITIQUE}, steps
        time.sleep(0.5)


# ---------------------------------------------------------------- the page
OBSERVE = """() => {
  window.seen = []; window.keys = [];
  const el = document.getElementById('decision');
  const look = () => {
    const m = /^step (\\d+):/.exec(el.textContent);
    if (!m) return;
    const step = Number(m[1]);
    if (!seen.length || seen[seen.length - 1][0] !== step) seen.push([step, performance.now()]);
  };
  new MutationObserver(look).observe(el, {childList: true, characterData: true, subtree: true});
  look();
  document.addEventListener('keydown', (e) => keys.push([e.key, e.timeStamp]), true);
}"""

# resolves once a decision newer than `after` has been on screen `delay` s; [step, appeared, now] or
# null when the newest one's moment has passed already (the caller aims at the next)
AIM = """async ([after, delay, timeout]) => {
  const t0 = performance.now();
  for (;;) {
    const last = seen.length ? seen[seen.length - 1] : null;
    if (last && last[0] > after) {
      const due = last[1] + 1000 * delay;
      if (performance.now() > due) return [last[0], last[1], null];
      while (performance.now() < due - 4) {
        await new Promise((r) => setTimeout(r, Math.min(20, due - 4 - performance.now())));
      }
      while (performance.now() < due) {}
      return [last[0], last[1], performance.now()];
    }
    if (performance.now() - t0 > timeout) return null;
    await new Promise((r) => setTimeout(r, 5));
  }
}"""


def run_web(args, tmp, rng):
    from playwright.sync_api import sync_playwright
    from irldc_core.teaching import REACTION
    logs, port = tmp / "web-logs", free_port()
    graph = Graph(tmp)
    answers, pressed_at = [], []
    try:
        start_graph(graph, logs, args.seed)
        graph.start("teach_web", ros_argv("teach_web", {"domain_file": "grid_10x10", "port": port}))
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
            page = browser.new_context(bypass_csp=True, viewport={"width": 1200, "height": 1000}).new_page()
            errors = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            deadline = time.monotonic() + 90
            while True:
                try:
                    page.goto(f"http://127.0.0.1:{port}/")
                    break
                except Exception:
                    if time.monotonic() > deadline:
                        raise
                    time.sleep(0.3)
            page.wait_for_function("window.teach && teach.connected && teach.config !== null && "
                                   "teach.state !== null && teach.listening === true && teach.estimate !== null",
                                   timeout=90_000)
            page.evaluate(OBSERVE)
            page.keyboard.press("2")
            page.wait_for_function("teach.mode === 'learn'", timeout=30_000)
            after = -1
            for i, delay in enumerate(delays(args.answers, rng)):
                while True:
                    got = page.evaluate(AIM, [after, delay, 60_000])
                    if got is None:
                        raise RuntimeError(f"no decision after step {after} within 60 s")
                    step, appeared, due = got
                    if due is not None:
                        break
                    after = step           # too late to aim at this one with this delay: the next one
                key = rng.choice("gb")
                page.keyboard.press(key)
                # the next answer is for a decision after the one this key was meant for (by the rule)
                seen_now, (_, t_key) = page.evaluate("[seen, keys[keys.length - 1]]")
                got_meant = meant([(s, a / 1000.0) for s, a in seen_now], t_key / 1000.0, REACTION)[0]
                after = max(step, got_meant if got_meant is not None else step)
                answers.append({"i": i, "aimed": step, "delay": delay, "key": key})
            time.sleep(WINDOW + 3)          # the last decisions' windows and graces end
            seen = page.evaluate("seen")
            keys = page.evaluate("keys")
            notices = page.evaluate("teach.notices")
            events = page.evaluate("teach.events")
            shot = Path(args.shots) if args.shots else None
            if shot:
                shot.mkdir(parents=True, exist_ok=True)
                page.screenshot(path=str(shot / "bench_web_end.png"), full_page=True)
            page.keyboard.press(" ")
            page.wait_for_function("teach.mode === 'pause'", timeout=30_000)
            browser.close()
    finally:
        graph.stop()
    presses = [k for k in keys if k[0] in "gb"]
    if len(presses) != len(answers):
        raise RuntimeError(f"{len(answers)} keys pressed but the page saw {len(presses)}: {keys}")
    seen_s = [(s, a / 1000.0) for s, a in seen]
    for a, (k, t) in zip(answers, presses):
        a["meant"], a["on_screen"], a["shown_for"] = meant(seen_s, t / 1000.0, REACTION)
        appeared = dict(seen_s)[a["aimed"]]
        a["actual_delay"] = t / 1000.0 - appeared
    return answers, logs, {"notices": notices[-20:], "page_errors": errors,
                           "learner_verdicts": _verdicts(events)}


def _verdicts(events):
    out = {}
    for e in events:
        if e.get("event") == "verdict" and e.get("input") == "critique":
            out[e["reason"]] = out.get(e["reason"], 0) + 1
    return out


# ---------------------------------------------------------------- the terminal
DECISION_LINE = re.compile(r"step (\d+): cell \(\d+, \d+\) on ")


class Pty:
    """The master side of teleop_key's terminal; every ``step N: cell …`` line timestamped as it came out."""

    def __init__(self):
        self.master, self.slave = os.openpty()
        self.text, self.seen, self._scanned = "", [], 0

    def read(self, seconds):
        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            ready, _, _ = select.select([self.master], [], [], max(0.0, min(left, 0.005)))
            if ready:
                try:
                    data = os.read(self.master, 65536).decode(errors="replace")
                except OSError:
                    return
                now = time.monotonic()
                self.text += data
                for mt in DECISION_LINE.finditer(self.text, max(0, self._scanned - 40)):
                    step = int(mt.group(1))
                    if not self.seen or step > self.seen[-1][0]:
                        self.seen.append((step, now))
                self._scanned = len(self.text)
            if left <= 0:
                return

    def wait_for(self, text, timeout=60):
        end = time.monotonic() + timeout
        while text not in self.text:
            if time.monotonic() > end:
                raise RuntimeError(f"{text!r} never appeared on teleop_key's terminal:\n{self.text[-2000:]}")
            self.read(0.05)

    def press(self, key):
        os.write(self.master, key.encode())
        return time.monotonic()


def run_keyboard(args, tmp, rng):
    from irldc_core.teaching import REACTION
    logs = tmp / "key-logs"
    graph = Graph(tmp)
    term = Pty()
    answers = []
    try:
        start_graph(graph, logs, args.seed)
        graph.start("teleop_key", ros_argv("teleop_key", {"domain_file": "grid_10x10"}),
                    stdin=term.slave, stdout=term.slave, stderr=term.slave, close_fds=True)
        term.wait_for("critique the robot's last decision")
        time.sleep(5.0)                     # discovery: its publishers matched by the learner
        term.press("2")
        term.wait_for("mode: learn")
        after = -1
        for i, delay in enumerate(delays(args.answers, rng)):
            t_end = time.monotonic() + 60
            while True:
                term.read(0.0)
                last = term.seen[-1] if term.seen else None
                if last and last[0] > after:
                    due = last[1] + delay
                    if time.monotonic() > due:
                        after = last[0]
                        continue
                    while time.monotonic() < due - 0.006:
                        term.read(min(0.005, due - 0.006 - time.monotonic()))
                    while time.monotonic() < due:
                        pass
                    break
                if time.monotonic() > t_end:
                    raise RuntimeError(f"no decision after step {after} within 60 s:\n{term.text[-2000:]}")
                term.read(0.005)
            key = rng.choice("gb")
            t = term.press(key)
            got_meant = meant(term.seen, t, REACTION)[0]       # the next answer: for a decision after this one's
            after = max(last[0], got_meant if got_meant is not None else last[0])
            answers.append({"i": i, "aimed": last[0], "delay": delay, "key": key, "t": t})
        term.read(WINDOW + 3)
        term.press(" ")
        term.read(1.0)
    finally:
        graph.stop()
        term.read(0.5)
        os.close(term.master)
        os.close(term.slave)
    for a in answers:
        a["meant"], a["on_screen"], a["shown_for"] = meant(term.seen, a["t"], REACTION)
        a["actual_delay"] = a["t"] - dict(term.seen)[a["aimed"]]
        del a["t"]
    (tmp / "teleop_key.terminal.txt").write_text(term.text)
    refused = re.findall(r"(?:not sent|refused): ([^\r\n]*)", term.text)
    return answers, logs, {"terminal_refusals": refused[-20:]}


# ---------------------------------------------------------------- the score
def score(answers, logs):
    from irldc_ros import messages as m
    meant_steps = [a["meant"] for a in answers if a["meant"] is not None]
    critiques, steps = logged_critiques(logs, expect=meant_steps)
    value = {"g": m.GOOD, "b": m.BAD}
    by_step = {}
    for a in answers:
        a["logged"] = critiques.get(a["meant"])
        by_step.setdefault(a["meant"], []).append(a)
    wrong = []
    for step, group in by_step.items():
        got = critiques.get(step)
        if got is None:
            continue
        match = next((a for a in group if value[a["key"]] == got), None)
        if match is None:
            wrong.extend(group)          # the meant step holds the other value: no answer of these gave it
        else:
            match["credited"] = step
    accepted = sum(1 for a in answers if a.get("credited") is not None)
    # a critique no answer meant: on a step no answer was meant for
    unmeant = {s: c for s, c in critiques.items() if s not in by_step}
    # an answer credited elsewhere: not credited on its meant step, while a critique with its value
    # sits on a step no answer meant, next to the one it was pressed on
    for a in answers:
        if a.get("credited") is None:
            near = [s for s in (a["on_screen"], a["aimed"], (a["on_screen"] or 0) - 1, (a["on_screen"] or 0) + 1)
                    if unmeant.get(s) == value[a["key"]]]
            if near:
                a["credited_instead"] = near[0]
    elsewhere = [a for a in answers if a.get("credited_instead") is not None] + wrong
    late = [a for a in answers if a["delay"] >= LATE[0]]
    early = [a for a in answers if a["delay"] < LATE[0]]
    return {"answers": len(answers), "accepted": accepted, "accepted_share": accepted / max(1, len(answers)),
            "credited_elsewhere": len(elsewhere), "unmeant_critiques": len(unmeant),
            "unmeant_steps": sorted(unmeant), "logged_records": len(steps), "logged_critiques": len(critiques),
            "accepted_late_range": sum(1 for a in late if a.get("credited") is not None), "late_range": len(late),
            "accepted_early_range": sum(1 for a in early if a.get("credited") is not None), "early_range": len(early),
            "meant_previous": sum(1 for a in answers if a["meant"] != a["on_screen"]),
            "met": len(answers) >= 40 and not elsewhere and not unmeant and accepted * 2 >= len(answers)}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--teacher", choices=("web", "keyboard", "both"), default="both")
    p.add_argument("--answers", type=int, default=48, help="answers per teacher (default %(default)s; ≥ 40)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", default=None, help="JSON of the figures and every answer")
    p.add_argument("--shots", default=None, help="folder for a screenshot of the page at the end")
    args = p.parse_args(argv)
    teachers = ("web", "keyboard") if args.teacher == "both" else (args.teacher,)
    if "web" in teachers and not os.access(CHROMIUM, os.X_OK):
        print("bench_person_timing: --teacher web needs Debian's chromium (apt-get install chromium)", file=sys.stderr)
        return 2
    from irldc_ros.domain_ids import claim_domain_id
    domain_id, lock = claim_domain_id()
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    tmp = Path(tempfile.mkdtemp(prefix="irldc-bench-person-"))
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; logs in {tmp}", flush=True)
    results = {}
    for i, teacher in enumerate(teachers):
        rng = random.Random(args.seed * 100 + i)
        run = run_web if teacher == "web" else run_keyboard
        t0 = time.monotonic()
        answers, logs, extra = run(args, tmp, rng)
        figures = score(answers, logs)
        figures["seconds"] = round(time.monotonic() - t0, 1)
        results[teacher] = {"figures": figures, "answers": answers, **extra}
        print(f"{teacher}: {figures['answers']} answers in {figures['seconds']} s, {figures['accepted']} accepted",
              flush=True)
    print()
    print(f"{'teacher':<9} {'answers':>7} {'credited elsewhere':>18} {'critiques unmeant':>17} "
          f"{'accepted':>13} {'4.5–5.6 s':>10} {'0.2–1.5 s':>10}  target")
    for teacher, r in results.items():
        f = r["figures"]
        print(f"{teacher:<9} {f['answers']:>7} {f['credited_elsewhere']:>18} {f['unmeant_critiques']:>17} "
              f"{f['accepted']:>4} ({f['accepted_share']:>5.0%}) {f['accepted_late_range']:>4}/{f['late_range']:<5}"
              f"{f['accepted_early_range']:>4}/{f['early_range']:<5}  {'met' if f['met'] else 'MISSED'}")
    print("target: 0 credited elsewhere, 0 critiques no answer meant, ≥ 40 answers, ≥ 50 % accepted")
    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    if args.out:
        Path(args.out).write_text(json.dumps({"target": {"late": LATE, "early": EARLY, "window": WINDOW,
                                                         "step_period": STEP_PERIOD}, **results}, indent=1))
    lock.close()
    return 0 if all(r["figures"]["met"] for r in results.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
