"""Helpers for the browser tests: start teach_web, find its page, wait in the page."""

from __future__ import annotations

from pathlib import Path

from irldc_ros_base import topics

ARTIFACTS = Path(__file__).resolve().parents[2] / "out" / "test-artifacts"     # screenshots kept from the run


def start_teach_web(nodes, probe, params=None):
    """Start teach_web on a free port; ``(process, url)`` once its diagnostics say where it serves."""
    diag = probe.listen_topic(topics.DIAGNOSTICS)
    proc = nodes.start("teach_web", {"port": 0, **(params or {})})
    values = probe.wait_for(lambda: probe.diag(diag, "/teach_web"), 60, "teach_web's diagnostics")
    return proc, values["url"]


def web_diag(probe):
    return probe.diag(topics.DIAGNOSTICS.name, "/teach_web") or {}


def open_page(page, url, timeout=30_000):
    page.goto(url)
    page.wait_for_function("window.teach && teach.connected && teach.config !== null", timeout=timeout)


def screenshot(page, name):
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / name
    page.screenshot(path=str(path), full_page=True)
    return path


FLOOD = """
import asyncio, sys, time
from tornado.httpclient import HTTPRequest
from tornado.websocket import websocket_connect

MESSAGE = '{"type": "critique", "value": "good", "step": 1}'

async def main(port, seconds, rate, width):
    # width connections at once, each connecting again at once when the server cuts it off, all sending
    # to one schedule (rate * elapsed in all): the offered rate is the one asked for, whatever the cuts
    url = f"ws://127.0.0.1:{port}/ws"
    headers = {"Origin": f"http://127.0.0.1:{port}"}
    t0 = time.monotonic()
    stop = t0 + seconds
    count = {"sent": 0, "connections": 0}

    async def one():
        while time.monotonic() < stop:
            try:
                ws = await websocket_connect(HTTPRequest(url, headers=headers, connect_timeout=2.0))
            except Exception:
                await asyncio.sleep(0.001)
                continue
            count["connections"] += 1
            try:
                while time.monotonic() < stop:
                    due = int((time.monotonic() - t0) * rate) - count["sent"]
                    for _ in range(min(max(0, due), 200)):   # a share at a time: the others send too
                        ws.write_message(MESSAGE)
                        count["sent"] += 1
                    await asyncio.sleep(0.0005)
            except Exception:                # closed by the server (1008): connect again at once
                pass
            ws.close()

    await asyncio.gather(*(one() for _ in range(width)))
    print(count["sent"], count["connections"], time.monotonic() - t0, flush=True)

asyncio.run(main(int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])))
"""


def start_flood(port, seconds, rate, width=4):
    """A process that floods teach_web's websocket at ``rate`` messages a second for ``seconds`` from ``width``
    connections at once, each connecting again at once whenever it is cut off; it prints "sent connections
    seconds" at the end (sent / seconds: the rate it offered)."""
    import subprocess
    import sys
    return subprocess.Popen([sys.executable, "-c", FLOOD, str(port), str(seconds), str(rate), str(width)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


async def timed_messages(port, seconds, period=0.2, after=0.0):
    """Mode changes sent by a second connection every ``period`` s, beginning ``after`` s once it is open (a
    page already open when something else begins): ``[(mode, time.time() sent)]``."""
    import asyncio
    import json
    import time
    from tornado.httpclient import HTTPRequest
    from tornado.websocket import websocket_connect
    ws = await websocket_connect(HTTPRequest(f"ws://127.0.0.1:{port}/ws",
                                             headers={"Origin": f"http://127.0.0.1:{port}"}))
    await asyncio.sleep(after)
    sent, stop = [], time.monotonic() + seconds
    while time.monotonic() < stop:
        await asyncio.sleep(period)
        mode = ("demonstrate", "pause")[len(sent) % 2]
        sent.append((mode, time.time()))
        await ws.write_message(json.dumps({"type": "mode", "mode": mode}))
    ws.close()
    return sent


def run_in_thread(coroutine):
    """``asyncio.run`` in a thread of its own: the session's Playwright already runs a loop in this one."""
    import asyncio
    import threading
    box = {}

    def target():
        try:
            box["value"] = asyncio.run(coroutine)
        except BaseException as exc:          # re-raised in the caller
            box["error"] = exc
    thread = threading.Thread(target=target)
    thread.start()
    thread.join()
    if "error" in box:
        raise box["error"]
    return box["value"]


def latencies(sent, heard):
    """Seconds from each ``(mode, t)`` sent to the first publish of that mode heard after it (None: never)."""
    out = []
    for mode, t_sent in sent:
        later = [t for m_, t in heard if m_ == mode and t >= t_sent - 0.001]
        out.append(min(later) - t_sent if later else None)
        if later:
            heard = [(m_, t) for m_, t in heard if t > min(later)]
    return out


def demonstrate_until_recorded(page, probe, key, recorded, timeout=30):
    """Press ``key`` on the page as a person would: again whenever the page says it was not taken yet (no
    learner or estimator listening: DDS still matching them), until ``recorded()`` holds."""
    import time
    page.wait_for_function("teach.listening === true", timeout=timeout * 1000)
    page.evaluate("teach.notices.length = 0")
    page.keyboard.press(key)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if recorded():
            return
        if page.evaluate("teach.notices.some((t) => t.includes('listening'))"):
            page.evaluate("teach.notices.length = 0")
            time.sleep(0.5)
            page.keyboard.press(key)
        time.sleep(0.1)
    raise AssertionError(f"the demonstration ({key}) was not recorded within {timeout} s: "
                         + str(page.evaluate("[teach.notices, teach.events, teach.listening, teach.mode]")))
