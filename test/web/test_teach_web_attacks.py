"""teach_web under attack (issue 29): a rebound page, a flood, slow and too many connections, EMFILE.

The web server alone where no graph is needed (WebServer in this process or a child with a low file
limit); teach_web over DDS for the flood, where a real message must still be published in time.
"""

import queue
import socket
import subprocess
import sys
import textwrap
import time
from urllib.parse import urlsplit

import pytest

from irldc_ros import web_server
from irldc_ros.web_server import WebServer
from irldc_ros_base import topics

from web_helpers import latencies, run_in_thread, start_flood, start_teach_web, timed_messages, web_diag


@pytest.fixture
def server():
    inbound = queue.SimpleQueue()
    web = WebServer(host="127.0.0.1", port=0, token="", inbound=inbound, wake=lambda: None, max_message_bytes=4096,
                    idle_timeout=2.0)
    web.start()
    yield web, inbound
    web.stop()


def upgrade(port, host, origin, fetch_site=None):
    """The status line of a websocket upgrade request with these headers."""
    lines = [f"GET /ws HTTP/1.1", f"Host: {host}", "Upgrade: websocket", "Connection: Upgrade",
             "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==", "Sec-WebSocket-Version: 13", f"Origin: {origin}"]
    if fetch_site:
        lines.append(f"Sec-Fetch-Site: {fetch_site}")
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        return s.recv(4096).decode(errors="replace").split("\r\n")[0]


def refusals(inbound):
    out = []
    while True:
        try:
            item = inbound.get_nowait()
        except queue.Empty:
            return out
        if item[0] == "refused":
            out.append(item[1])


@pytest.mark.parametrize("fetch_site", [None, "same-origin"])
def test_a_rebound_page_whose_origin_equals_its_host_is_refused_before_the_upgrade(server, fetch_site):
    web, inbound = server
    evil = f"127.0.0.1.evil.com:{web.port}"
    assert " 403 " in upgrade(web.port, evil, f"http://{evil}", fetch_site) + " "
    assert refusals(inbound) == ["host"]
    own = f"127.0.0.1:{web.port}"
    assert " 101 " in upgrade(web.port, own, f"http://{own}", fetch_site)           # the page's own: upgraded


def test_another_origin_is_refused_even_when_the_browser_says_same_site(server):
    web, inbound = server
    own = f"127.0.0.1:{web.port}"
    assert " 403 " in upgrade(web.port, own, "http://127.0.0.1:1", "same-site")
    assert refusals(inbound) == ["origin"]


def test_the_page_asks_browsers_not_to_send_its_url_elsewhere(server):
    import urllib.request
    web, _ = server
    with urllib.request.urlopen(f"http://127.0.0.1:{web.port}/", timeout=10) as reply:
        assert reply.headers["Referrer-Policy"] == "no-referrer"
        assert "frame-ancestors 'none'" in reply.headers["Content-Security-Policy"]


def test_a_slow_connection_is_closed_after_the_idle_timeout(server):
    web, _ = server
    with socket.create_connection(("127.0.0.1", web.port), timeout=30) as s:
        s.sendall(b"GET / HTTP/1.1\r\nHost: 127.0.0.1")           # headers never finished
        start = time.monotonic()
        assert s.recv(4096) == b""                              # closed by the server
        assert time.monotonic() - start < 2.0 + 5.0


def test_more_than_the_most_connections_are_closed_on_accept_and_reported(server):
    web, inbound = server
    held = [socket.create_connection(("127.0.0.1", web.port), timeout=10) for _ in range(web_server.MAX_CONNECTIONS)]
    try:
        time.sleep(0.3)
        extra = socket.create_connection(("127.0.0.1", web.port), timeout=10)
        assert extra.recv(16) == b""                            # closed at once
        extra.close()
        deadline = time.monotonic() + 5
        reports = []
        while time.monotonic() < deadline and not reports:
            try:
                item = inbound.get(timeout=0.5)
            except queue.Empty:
                continue
            if item[0] == "dropped":
                reports.append(item)
        assert reports and reports[0][2] >= 1
    finally:
        for s in held:
            s.close()


async def flood_then_connect(port, n):
    """An open page, then a connection that floods ``n`` messages until it is cut off, a message from the page,
    then one more connection: the seconds that one waited to open."""
    import asyncio
    from tornado.websocket import WebSocketClosedError, websocket_connect
    url = f"ws://127.0.0.1:{port}/ws"
    page = await websocket_connect(url)
    flooder = await websocket_connect(url)
    try:
        for i in range(n):
            flooder.write_message('{"type": "mode", "mode": "pause"}')
            if i % 100 == 0:
                await asyncio.sleep(0.001)
        while await asyncio.wait_for(flooder.read_message(), 10) is not None:
            pass
    except WebSocketClosedError:
        pass
    # here the server has closed the flooder (one it had not would have timed out above)
    await page.write_message('{"type": "mode", "mode": "learn"}')
    t0 = time.monotonic()
    late = await websocket_connect(url)
    waited = time.monotonic() - t0
    late.close()
    page.close()
    return waited


def test_a_flooder_is_cut_off_and_nothing_new_is_accepted_for_a_while_while_open_pages_are_served(server):
    web, inbound = server
    waited = run_in_thread(flood_then_connect(web.port, 2000))
    assert waited >= web_server.FLOOD_PAUSE * 0.8, waited           # the next connection waited in the backlog
    assert waited < web_server.FLOOD_PAUSE * 3, waited              # ... and was accepted once the pause ended
    taken = []
    while True:
        batch, more = web.take()
        taken += [raw for _, raw in batch]
        if not more:
            break
    assert '{"type": "mode", "mode": "learn"}' in taken             # the open page's message was taken
    assert taken.count('{"type": "mode", "mode": "pause"}') <= web_server.BURST   # the flood at most its burst


def test_messages_are_taken_a_round_at_a_time_one_from_each_connection(server):
    web, _ = server
    flooder, page = object(), object()
    for i in range(int(web_server.BURST) + 10):
        web.enqueue(flooder, f"flood {i}")
    web.enqueue(page, "click")
    batch, more = web.take()
    assert batch == [(flooder, "flood 0"), (page, "click")] and more    # the click waits behind one message
    assert web.dropped == 10                                           # a connection queues its burst at most
    while more:
        batch, more = web.take()
    assert web.queues == {}                 # neither is an open page: gone once all their messages were taken


EMFILE_SCRIPT = textwrap.dedent("""
    import queue, resource, socket, sys, time
    from irldc_ros.web_server import WebServer
    resource.setrlimit(resource.RLIMIT_NOFILE, (64, 64))
    web = WebServer(host="127.0.0.1", port=0, token="", inbound=queue.SimpleQueue(), wake=lambda: None,
                    max_message_bytes=4096, idle_timeout=3.0)
    web.start()
    clients = []
    for _ in range(80):                                  # more than this process has descriptors for
        try:
            clients.append(socket.create_connection(("127.0.0.1", web.port), timeout=5))
        except OSError:
            break
    time.sleep(2.0)
    for c in clients:
        c.close()
    time.sleep(1.5)
    import urllib.request
    with urllib.request.urlopen(f"http://127.0.0.1:{web.port}/", timeout=10) as reply:
        print("page", reply.status)
    web.stop()
""")


def test_running_out_of_file_descriptors_pauses_accepting_with_one_warning_and_recovers():
    result = subprocess.run([sys.executable, "-c", EMFILE_SCRIPT], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "page 200" in result.stdout                      # serving again once descriptors are free
    assert "Traceback" not in result.stderr
    assert result.stderr.count("out of file descriptors") <= 3, result.stderr[-2000:]




@pytest.mark.ros
def test_a_flood_from_one_connection_does_not_stop_another_ones_messages(nodes, probe):
    """Every message of a second connection is published while one floods at 10 000 messages a second; the
    flood is dropped and counted. (Its latency is benchmarks/bench_web_flood.py's: speed is not a test.)"""
    from std_msgs.msg import String
    heard = []
    probe.node.create_subscription(String, topics.MODE.name, lambda msg: heard.append((msg.data, time.time())),
                                   topics.MODE.qos)
    web, url = start_teach_web(nodes, probe)
    port = urlsplit(url).port
    flood = start_flood(port, 5.0, 10_000)
    time.sleep(0.5)
    sent = run_in_thread(timed_messages(port, 3.5))
    out, err = flood.communicate(timeout=60)
    time.sleep(1.0)
    assert flood.returncode == 0, err[-2000:]
    assert int(out.split()[0]) > 1000, out       # the flood did flood (then waited in teach_web's accept pause)
    late = latencies(sent, list(heard))
    assert None not in late, f"{late.count(None)} of {len(late)} real messages never published"
    probe.wait_for(lambda: int(web_diag(probe).get("websocket dropped (rate limit)", 0)) > 0, 30,
                   "the dropped messages counted")
    assert web.poll() is None
