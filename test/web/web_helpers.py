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

async def main(port, seconds, rate):
    url, stop = f"ws://127.0.0.1:{port}/ws", time.monotonic() + seconds
    headers = {"Origin": f"http://127.0.0.1:{port}"}
    sent = connections = 0
    while time.monotonic() < stop:
        try:
            ws = await websocket_connect(HTTPRequest(url, headers=headers))
        except Exception:
            await asyncio.sleep(0.05)
            continue
        connections += 1
        t0, here = time.monotonic(), 0
        try:
            while time.monotonic() < stop:
                for _ in range(max(0, int((time.monotonic() - t0) * rate) - here)):
                    ws.write_message('{"type": "critique", "value": "good", "step": 1}')
                    here += 1
                await asyncio.sleep(0.001)
        except Exception:                  # closed by the server (1008): connect again and go on
            pass
        sent += here
    print(sent, connections, flush=True)

asyncio.run(main(int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])))
"""


def start_flood(port, seconds, rate):
    """A process that floods teach_web's websocket at ``rate`` messages a second for ``seconds``,
    connecting again whenever it is closed; it prints "sent connections" at the end."""
    import subprocess
    import sys
    return subprocess.Popen([sys.executable, "-c", FLOOD, str(port), str(seconds), str(rate)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


async def timed_messages(port, seconds, period=0.2):
    """Mode changes sent by a second connection every ``period`` s: ``[(mode, time.time() sent)]``."""
    import asyncio
    import json
    import time
    from tornado.httpclient import HTTPRequest
    from tornado.websocket import websocket_connect
    ws = await websocket_connect(HTTPRequest(f"ws://127.0.0.1:{port}/ws",
                                             headers={"Origin": f"http://127.0.0.1:{port}"}))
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
