"""teach_web's defaults keep other pages and other hosts out, and bad messages are counted, not fatal.

Each test runs teach_web alone over real DDS and talks to it from Debian's chromium (or, for the
token, over plain HTTP on 127.0.0.1).
"""

import http.server
from collections import Counter
import threading
import urllib.error
import urllib.request
from urllib.parse import urlsplit

import pytest

from irldc_ros_base import topics

from web_helpers import open_page, start_teach_web, web_diag

pytestmark = pytest.mark.ros

OPEN_SOCKET = """url => new Promise(resolve => {
    const ws = new WebSocket(url);
    ws.onopen = () => { resolve("open"); ws.close(); };
    ws.onclose = () => resolve("refused");
})"""


@pytest.fixture
def other_site():
    """A page of another origin (another port on this machine): what a malicious tab would be."""
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}/"
    server.shutdown()
    server.server_close()


def test_a_websocket_from_another_origin_or_host_is_refused(nodes, probe, browser_page, other_site):
    _, url = start_teach_web(nodes, probe)
    ws_url = url.replace("http://", "ws://") + "ws"
    page = browser_page
    page.goto(other_site)
    assert page.evaluate(OPEN_SOCKET, ws_url) == "refused"
    probe.wait_for(lambda: web_diag(probe).get("websocket refused origin") == "1", 30, "the refusal counted")
    open_page(page, url)                                    # the page's own origin is let in
    assert page.evaluate(OPEN_SOCKET, ws_url) == "open"
    assert web_diag(probe).get("websocket refused") == "1"

    # DNS rebinding: a name that resolves to 127.0.0.1 is still not this page's origin
    port = urlsplit(url).port
    request = urllib.request.Request(url, headers={"Host": f"attacker.example:{port}"})
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(request, timeout=10)
    assert refused.value.code == 403
    assert fetch(url) == 200


def test_garbage_over_the_websocket_is_rejected_counted_and_the_node_runs_on(nodes, probe, browser_page):
    web, url = start_teach_web(nodes, probe)
    mode = probe.listen_topic(topics.MODE)
    critique = probe.listen_topic(topics.CRITIQUE)
    page = browser_page
    open_page(page, url)
    garbage = [
        ("not_json", "'not json"),
        ("not_json", "[" * 3000),                                    # nested past the JSON parser's depth
        ("bad_layout", "[1, 2, 3]"),
        ("unknown_type", '{"type": "reboot"}'),
        ("bad_value", '{"type": "critique", "value": "great"}'),
        ("bad_value", '{"type": "critique", "value": ["good"]}'),
        ("out_of_range", '{"type": "action", "action": 99}'),
        ("unknown_step", '{"type": "critique", "value": "good", "step": 12345}'),
        ("oversized", '{"type": "mode", "mode": "learn", "pad": "' + "x" * 5000 + '"}'),
    ]
    for _, text in garbage:
        page.evaluate("text => teach.ws.send(text)", text)
    page.evaluate("() => teach.ws.send(new Uint8Array([0, 159, 146, 150]))")         # binary
    expected = Counter(reason for reason, _ in garbage) + Counter(["binary"])
    probe.wait_for(lambda: web_diag(probe).get("rejected total") == str(sum(expected.values())), 30,
                   "every bad message counted")
    values = web_diag(probe)
    for reason, count in expected.items():
        assert values.get(f"rejected websocket {reason}") == str(count), reason
    # the page shows each: a critique of a step never decided in a person's words, the rest as errors
    page.wait_for_function(f"teach.errors.length === {sum(expected.values()) - 1}", timeout=30_000)
    assert "step 12345 is not a decision waiting for a critique" in page.evaluate("teach.notices")

    # still alive, same connection: a good message is published
    assert web.poll() is None and page.evaluate("teach.connected")
    page.click("#mode-demonstrate")
    probe.wait_for(lambda: [x.data for x in probe.messages(mode)][-1:] == ["demonstrate"], 30, "mode demonstrate")
    assert probe.messages(critique) == []
    assert page.errors == []


def fetch(url):
    try:
        with urllib.request.urlopen(url, timeout=10) as reply:
            return reply.status
    except urllib.error.HTTPError as exc:
        return exc.code


def test_a_non_local_host_needs_the_token_the_printed_url_carries(nodes, probe, browser_page):
    web, url = start_teach_web(nodes, probe, {"host": "0.0.0.0"})
    port = urlsplit(url).port
    assert web_diag(probe).get("token required") == "True"
    line = probe.wait_for(lambda: next((x for x in nodes.log(web).splitlines() if "teach_web: open" in x), None),
                          30, "the URL with its token in the log")
    token = line.split("?token=")[1].strip()
    assert len(token) >= 16
    # the token is printed for the person once, never logged (the log and /rosout are the domain's to read)
    assert [x for x in nodes.log(web).splitlines() if token in x] == [line]
    base = f"http://127.0.0.1:{port}/"
    assert fetch(base) == 403
    assert fetch(base + "?token=wrong") == 403
    assert fetch(base + f"?token={token}") == 200
    assert fetch(base + "ws?token=wrong") == 403
    probe.wait_for(lambda: web_diag(probe).get("websocket refused token") == "1", 30, "the refusal counted")
    open_page(browser_page, base + f"?token={token}")             # the printed URL works in a browser
    assert browser_page.errors == []
