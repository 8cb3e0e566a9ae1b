"""Fuzzing the live graph and the web server (issue 29): hostile input to running nodes over real DDS.

    ./project run python benchmarks/fuzz_live.py [--dds N] [--web N] [--seed S]

Starts the built executables on a private DDS domain — ``learner`` (grid, learn mode), ``reward_estimator``,
``simulated_teacher`` and ``teach_web`` — each its own process logging to a file. ``hypothesis`` then draws:

- **dds** (``N`` cases): one message on one topic some node subscribes to (``irldc/mode``, ``teacher_action``,
  ``critique``, ``policy``, ``session``, ``experience``, ``experience_again``, ``decision``, ``state``,
  ``reward``, ``critique_request``, ``diagnostics``): arrays of any length with int32 extremes, NaN, ±inf and
  1e308, labels of any text, strings of any text or JSON, published from this process at a few hundred a second;
- **web** (``N`` cases): a websocket message (JSON of any shape, the page's message kinds with values of any
  type, raw text and bytes, oversized) over connections kept under the rate limit, or a raw HTTP request
  (any method, path, headers, body; cut short).

Every 500 cases and at the end each node must still answer — the estimator its ``irldc/update_reward``
service, every node a fresh diagnostics message, teach_web its page over HTTP — within ``--hang`` seconds,
and no process may have exited (a node that died is reported with its log's last lines; the rest go on). At the end no node log may hold a traceback. Prints the counts and exits 1
if any node died, hung or logged a traceback. The test suite runs a few hundred cases
(``test/ros/test_fuzz_live.py``).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlsplit

from hypothesis import HealthCheck, Phase, given, seed as hypothesis_seed, settings, strategies as st

ROOT = Path(__file__).resolve().parents[1]
NODES = ("learner", "reward_estimator", "simulated_teacher", "teach_web")
PARAMS = {"learner": {"mode": "learn", "critique_window": 0.2, "step_period": 0.05, "seed": 1},
          "reward_estimator": {"batch": 1000, "resume": False},
          "simulated_teacher": {"budget": 10_000_000, "seed": 1},
          "teach_web": {"port": 0}}
CHECK_EVERY = 500
DDS_RATE = 400.0                # messages a second from this process
WEB_CONNECTIONS = 8             # each under teach_web's 20 messages a second
WEB_RATE = 120.0
INT32 = (-2 ** 31, 2 ** 31 - 1)
FLOATS = [0.0, -0.0, 1.0, -1.0, 0.2, 1e308, -1e308, 1e-308, math.nan, math.inf, -math.inf, 2.0 ** 53]
INTS = [0, 1, -1, 2, 4, 5, 99, 100, 101, 499, 500, INT32[0], INT32[1], 2 ** 31 - 8, -2]


TRACEBACK = "Traceback (most recent call last):"


@dataclass
class Tally:
    dds: int = 0
    web: int = 0
    checks: int = 0
    deaths: list = field(default_factory=list)      # (node, exit status)
    hangs: list = field(default_factory=list)       # what did not answer
    tracebacks: list = field(default_factory=list)  # (node, the log's lines around it)
    logs_of_dead: dict = field(default_factory=dict)  # node -> its log's last lines

    @property
    def ok(self):
        return not (self.deaths or self.hangs or self.tracebacks)


# ---------------------------------------------------------------------------------------------- strategies
ints = st.one_of(st.sampled_from(INTS), st.integers(*INT32))
floats = st.one_of(st.sampled_from(FLOATS), st.floats(allow_nan=True, allow_infinity=True, width=64))
texts = st.one_of(st.sampled_from(["", "learn", "demonstrate", "pause", "satisfied", "state,action",
                                   "step,state,action,next_state,critique,source", "step,value", "x" * 5000,
                                   "white,green,blue,gray,red"]), st.text(max_size=40))


@st.composite
def array(draw, cls, values):
    """A ``std_msgs`` multi-array of any length (some far too long) of ``values``, with up to two dims of any
    label, size and stride."""
    from std_msgs.msg import MultiArrayDimension
    n = draw(st.one_of(st.integers(0, 12), st.sampled_from([499, 500, 501, 100_000])))
    data = draw(st.lists(values, min_size=n, max_size=n)) if n <= 12 else [draw(values)] * n
    msg = cls(data=data)
    for _ in range(draw(st.integers(0, 2))):
        msg.layout.dim.append(MultiArrayDimension(label=draw(texts), size=draw(st.integers(0, 2 ** 32 - 1)),
                                                  stride=draw(st.integers(0, 2 ** 32 - 1))))
    return msg


json_values = st.recursive(st.one_of(st.none(), st.booleans(), ints, st.floats(allow_nan=False), texts),
                           lambda inner: st.lists(inner, max_size=4) | st.dictionaries(texts, inner, max_size=4),
                           max_leaves=10)


@st.composite
def string_msg(draw):
    from std_msgs.msg import String
    kind = draw(st.integers(0, 2))
    if kind == 0:
        return String(data=draw(texts))
    if kind == 1:
        return String(data=json.dumps(draw(json_values)))
    keys = ["id", "next_step", "domain_sha256", "parameters", "refresh", "log", "first_step", "batch"]
    return String(data=json.dumps({k: draw(json_values) for k in draw(st.lists(st.sampled_from(keys)))}))


@st.composite
def diagnostics_msg(draw):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    status = DiagnosticStatus(name="/fuzz" + draw(texts), level=bytes([draw(st.integers(0, 255))]),
                              message=draw(texts), hardware_id=draw(texts))
    status.values = [KeyValue(key=draw(st.sampled_from(["learner mode", "url", "mode", "records"]) | texts),
                              value=draw(texts)) for _ in range(draw(st.integers(0, 4)))]
    return DiagnosticArray(status=[status])


def dds_cases():
    from std_msgs.msg import Float64MultiArray, Int32, Int32MultiArray, UInt8
    from irldc_ros_base import topics as t
    int_array, float_array = (lambda: array(Int32MultiArray, ints)), (lambda: array(Float64MultiArray, floats))
    by_topic = [(t.MODE, string_msg()), (t.SESSION, string_msg()), (t.CRITIQUE, int_array()),
                (t.EXPERIENCE, int_array()), (t.EXPERIENCE_AGAIN, int_array()), (t.DECISION, int_array()),
                (t.CRITIQUE_REQUEST, int_array()), (t.POLICY, float_array()), (t.REWARD, float_array()),
                (t.DIAGNOSTICS, diagnostics_msg()),
                (t.TEACHER_ACTION, st.integers(0, 255).map(lambda v: UInt8(data=v))),
                (t.STATE, ints.map(lambda v: Int32(data=v)))]
    return st.one_of(*(msgs.map(lambda msg, topic=topic: (topic, msg)) for topic, msgs in by_topic))


WS_KINDS = ["mode", "critique", "action", "demonstrate", "satisfied", "hello", "ping", ""]


def web_cases():
    fields = st.dictionaries(st.sampled_from(["type", "mode", "value", "step", "action", "token", "x"]),
                             json_values, max_size=5)
    shaped = st.builds(lambda kind, rest: json.dumps({"type": kind, **rest}), st.sampled_from(WS_KINDS) | texts,
                       fields)
    ws = st.one_of(shaped, json_values.map(json.dumps), st.text(max_size=200), st.binary(max_size=200),
                   st.just("{" * 10_000), st.just("x" * 70_000))
    methods = st.sampled_from(["GET", "POST", "PUT", "DELETE", "OPTIONS", "HEAD", "CONNECT", "BREW", ""])
    paths = st.sampled_from(["/", "/ws", "/teach.js", "/teach.css", "/favicon.ico", "/../etc/passwd", "/%00",
                             "/" + "a" * 9000, "*"]) | st.text(max_size=30).map(lambda s: "/" + s)
    headers = st.lists(st.tuples(st.sampled_from(["Host", "Origin", "Upgrade", "Connection", "Content-Length",
                                                  "Sec-WebSocket-Key", "Sec-WebSocket-Version", "Cookie"])
                                 | st.text(min_size=1, max_size=10), st.text(max_size=40)), max_size=6)
    http = st.builds(lambda m, p, h, body, cut: ("http", m, p, h, body, cut), methods, paths, headers,
                     st.binary(max_size=300), st.booleans())
    return st.one_of(ws.map(lambda text: ("ws", text)), http)


# ---------------------------------------------------------------------------------------------- the graph
class Graph:
    """The node processes (built executables), their logs in ``folder``."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self.procs = {}

    def start(self):
        for name in NODES:
            params = dict(PARAMS[name])
            if name == "reward_estimator":
                params["log_dir"] = str(self.folder / "logs")
            exe = ROOT / "install" / "irldc_ros" / "lib" / "irldc_ros" / name
            argv = [str(exe), "--ros-args"] + [a for k, v in params.items() for a in ("-p", f"{k}:={v}")]
            log = open(self.folder / f"{name}.log", "w")
            self.procs[name] = (subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT,
                                                 stdin=subprocess.DEVNULL), log)

    def dead(self):
        return [(name, p.returncode) for name, (p, _) in self.procs.items() if p.poll() is not None]

    def tracebacks(self):
        out = []
        for name in self.procs:
            text = (self.folder / f"{name}.log").read_text(errors="replace")
            if TRACEBACK in text:             # Python's own header (a fuzzed URL may hold the word)
                i = text.index(TRACEBACK)
                out.append((name, text[max(0, i - 300):i + 1500]))
        return out

    def stop(self):
        for p, _ in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p, log in self.procs.values():
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
            log.close()


class Probe:
    """This process's node: publishers for every fuzzed topic, the nodes' diagnostics, the update service."""

    def __init__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from std_srvs.srv import Trigger
        from irldc_ros_base import topics as t
        from irldc_ros_base.node_main import BackgroundSpin
        rclpy.init()
        self.node = Node("fuzz_live")
        self.pubs = {}
        self.heard = {}                       # node name -> monotonic time of its last diagnostics
        self.url = None
        self.lock = threading.Lock()
        self.node.create_subscription(t.DIAGNOSTICS.type, t.DIAGNOSTICS.name, self.on_diag, t.DIAGNOSTICS.qos)
        self.update = self.node.create_client(Trigger, t.UPDATE_REWARD)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.spin = BackgroundSpin(self.executor).start()

    def on_diag(self, msg):
        for status in msg.status:
            name = status.name.rsplit("/", 1)[-1]
            if name in NODES and not status.name.startswith("/fuzz"):
                with self.lock:
                    self.heard[name] = time.monotonic()
                if name == "teach_web":
                    self.url = next((kv.value for kv in status.values if kv.key == "url"), self.url)

    def publish(self, topic, msg):
        if topic.name not in self.pubs:
            self.pubs[topic.name] = self.node.create_publisher(topic.type, topic.name, topic.qos)
        self.pubs[topic.name].publish(msg)

    def answers(self, hang, skip=()):
        """What did not answer within ``hang`` seconds (each node's fresh diagnostics, the update service,
        teach_web's page)."""
        from std_srvs.srv import Trigger
        asked = time.monotonic()
        missing = []
        if "reward_estimator" in skip:
            pass
        elif not self.update.wait_for_service(timeout_sec=hang):
            missing.append("reward_estimator: irldc/update_reward not offered")
        else:
            future = self.update.call_async(Trigger.Request())
            deadline = asked + hang
            while not future.done() and time.monotonic() < deadline:
                time.sleep(0.05)
            if not future.done():
                missing.append(f"reward_estimator: no reply from irldc/update_reward in {hang:g} s")
        deadline = asked + hang
        while time.monotonic() < deadline:
            with self.lock:
                late = [n for n in NODES if self.heard.get(n, 0) < asked and n not in skip]
            if not late:
                break
            time.sleep(0.1)
        missing += [f"{n}: no diagnostics for {hang:g} s" for n in late]
        if self.url is not None and "teach_web" not in skip and not page_answers(self.url, hang):
            missing.append(f"teach_web: its page did not answer in {hang:g} s")
        return missing

    def close(self):
        import rclpy
        self.spin.stop()
        self.node.destroy_node()
        rclpy.try_shutdown()


def page_answers(url, timeout):
    import urllib.request
    try:
        with urllib.request.urlopen(url, timeout=timeout) as reply:
            return reply.status == 200
    except OSError:
        return False


# ---------------------------------------------------------------------------------------------- the web
class Web:
    """Websocket connections kept open (opened again when teach_web closes one) and raw HTTP requests, on an
    event loop in a thread of its own."""

    def __init__(self, url):
        parts = urlsplit(url)
        self.host, self.port, self.query = parts.hostname, parts.port, parts.query
        self.loop = asyncio.new_event_loop()
        threading.Thread(target=self.loop.run_forever, daemon=True).start()
        self.sockets = [None] * WEB_CONNECTIONS
        self.next = 0
        self.errors = 0              # cases teach_web answered by closing the connection (expected for bad input)

    def run(self, case, timeout=10.0):
        return asyncio.run_coroutine_threadsafe(self._case(case), self.loop).result(timeout)

    async def _case(self, case):
        if case[0] == "ws":
            await self._ws(case[1])
        else:
            await self._http(*case[1:])

    async def _ws(self, message):
        from tornado.httpclient import HTTPRequest
        from tornado.websocket import websocket_connect
        i = self.next = (self.next + 1) % WEB_CONNECTIONS
        ws = self.sockets[i]
        if ws is None or ws.protocol is None:
            url = f"ws://{self.host}:{self.port}/ws" + (f"?{self.query}" if self.query else "")
            ws = self.sockets[i] = await websocket_connect(HTTPRequest(
                url, headers={"Origin": f"http://{self.host}:{self.port}"}, connect_timeout=5.0))
        try:
            await ws.write_message(message, binary=isinstance(message, bytes))
        except Exception:            # noqa: BLE001 — closed by teach_web (too big, too many): a new one next
            self.sockets[i] = None
            self.errors += 1

    async def _http(self, method, path, headers, body, cut):
        request = (f"{method} {path} HTTP/1.1\r\nHost: {self.host}:{self.port}\r\n".encode("utf-8", "replace")
                   + b"".join(f"{k}: {v}\r\n".encode("utf-8", "replace") for k, v in headers) + b"\r\n" + body)
        if cut:
            request = request[:len(request) // 2]
        reader, writer = await asyncio.wait_for(asyncio.open_connection(self.host, self.port), 5.0)
        try:
            writer.write(request)
            await writer.drain()
            if not cut:
                await asyncio.wait_for(reader.read(65536), 5.0)
        except (OSError, asyncio.TimeoutError):
            self.errors += 1
        finally:
            writer.close()

    def close(self):
        for ws in self.sockets:
            if ws is not None:
                self.loop.call_soon_threadsafe(ws.close)
        time.sleep(0.1)
        self.loop.call_soon_threadsafe(self.loop.stop)


# ---------------------------------------------------------------------------------------------- the run
def fuzz(n_dds, n_web, *, seed=0, hang=30.0, out=sys.stdout):
    """Run ``n_dds`` + ``n_web`` cases against a fresh graph; the :class:`Tally`."""
    from irldc_ros.domain_ids import claim_domain_id
    if "ROS_DOMAIN_ID" not in os.environ:
        domain_id, _lock = claim_domain_id()
        os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    tally = Tally()
    with tempfile.TemporaryDirectory(prefix="fuzz_live-") as tmp:
        graph, probe, web = Graph(tmp), Probe(), None
        try:
            graph.start()
            missing = probe.answers(60.0)            # up: every node heard from, the page served
            if missing or probe.url is None:
                raise SystemExit(f"fuzz_live: the graph did not come up: {missing or 'no teach_web url'}")
            web = Web(probe.url)

            def check():                           # a dead node is counted once, and the others go on
                tally.checks += 1
                tally.deaths = graph.dead()
                gone = {name for name, _ in tally.deaths}
                tally.hangs += [h for h in probe.answers(hang, skip=gone) if h.split(":")[0] not in gone]

            run_cases(dds_cases(), n_dds, seed, lambda case: send_dds(probe, case), tally, "dds", check,
                      1.0 / DDS_RATE)
            run_cases(web_cases(), n_web, seed + 1, web.run, tally, "web", check, 1.0 / WEB_RATE)
            check()
        finally:
            if web is not None:
                web.close()
            probe.close()
            time.sleep(0.5)
            tally.deaths = graph.dead()
            graph.stop()
            tally.tracebacks = graph.tracebacks()
            tally.logs_of_dead = {name: "".join((Path(tmp) / f"{name}.log").read_text(errors="replace")
                                                .splitlines(True)[-8:]) for name, _ in tally.deaths}
    print(f"fuzz_live: {tally.dds} DDS messages on 12 topics and {tally.web} web requests "
          f"({tally.dds + tally.web} cases), {tally.checks} liveness checks: {len(tally.deaths)} node deaths, "
          f"{len(tally.hangs)} hangs, {len(tally.tracebacks)} logs with a traceback", file=out)
    for what in tally.deaths:
        print(f"  died: {what[0]} (exit status {what[1]})", file=out)
    for what in tally.hangs:
        print(f"  hang: {what}", file=out)
    for name, text in tally.logs_of_dead.items():
        print(f"  the last lines of {name}'s log:\n{text}", file=out)
    for name, text in tally.tracebacks[:3]:
        print(f"  traceback in {name}'s log:\n{text}", file=out)
    return tally


def send_dds(probe, case):
    topic, msg = case
    probe.publish(topic, msg)


def run_cases(strategy, n, seed, send, tally, kind, check, period):
    if n <= 0:
        return
    done = [0]

    @settings(max_examples=n, deadline=None, database=None, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))
    @hypothesis_seed(seed)
    @given(strategy)
    def one(case):
        if done[0] >= n:
            return
        t0 = time.monotonic()
        try:
            send(case)
        except Exception:           # noqa: BLE001 — a case the server refused by closing: counted, not fatal
            pass
        done[0] += 1
        setattr(tally, kind, getattr(tally, kind) + 1)
        if done[0] % CHECK_EVERY == 0:
            check()
        time.sleep(max(0.0, period - (time.monotonic() - t0)))

    one()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dds", type=int, default=3000, help="DDS messages (default: %(default)s)")
    ap.add_argument("--web", type=int, default=2000, help="websocket and HTTP requests (default: %(default)s)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--hang", type=float, default=30.0, help="seconds a node may take to answer")
    args = ap.parse_args()
    return 0 if fuzz(args.dds, args.web, seed=args.seed, hang=args.hang).ok else 1


if __name__ == "__main__":
    sys.exit(main())
