"""teach_web's web side: tornado's HTTP server and websocket in a thread of their own.

:class:`WebServer` serves the page (``irldc_ros/web/``) and one websocket. Its loop runs in its own
thread; the ROS side calls the thread-safe :meth:`send` and :meth:`send_frame`, and what arrives
from a page waits in its connection's queue (:meth:`WebServer.take`: a round at a time, one of each
connection's), said on ``inbound`` with the refusals, then ``wake()``: nothing here publishes or counts.

The checks (token, Host against DNS rebinding, Origin) run on every handler and on the websocket
before its upgrade; each connection may send :data:`RATE` messages a second (a burst of
:data:`BURST`), a flooder is cut off (1008) and nothing new accepted for :data:`FLOOD_PAUSE` s
(doubled up to :data:`FLOOD_PAUSE_MAX`); at most :data:`MAX_CONNECTIONS` open, idle ones closed,
EMFILE a pause with one warning; camera frames go out the latest only (docs/GUIDE.md, "Security notes").
"""

from __future__ import annotations

import asyncio
import errno
import hmac
import ipaddress
import json
import logging
import threading
import time
from collections import deque
from pathlib import Path
from urllib.parse import urlsplit

from irldc_ros_base.params import ParameterError

WEB_DIR = Path(__file__).resolve().parent / "web"
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "[::1]", "::1")
RATE = 20.0                 # messages a second one connection may send (a person clicks a few a second)
BURST = 40.0                # ... in a burst
FLOOD_CLOSE = 2 * int(BURST)   # messages dropped from one connection within a second: it is cut off (1008)
FLOOD_PAUSE = 2.0           # s of not accepting after a flooder was cut off; doubled while floods follow ...
FLOOD_PAUSE_MAX = 30.0      # ... up to this; the pages already open keep working meanwhile
MAX_CONNECTIONS = 64        # open connections (pages, websockets, anything) at once
log = logging.getLogger("irldc_ros.teach_web")


def page_url(host, port):
    """The page's URL for ``host``; on every address (0.0.0.0, ::) by this machine's name."""
    if host in ("", "0.0.0.0", "::"):
        import socket
        host = socket.gethostname()
    return f"http://{f'[{host}]' if ':' in host else host}:{port}/"


def is_loopback(host):
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class WebServer:
    """The HTTP server and the websocket clients; every method but the thread-safe ones runs on its loop."""

    def __init__(self, *, host, port, token, inbound, wake, max_message_bytes, idle_timeout=10.0):
        import tornado.netutil
        self.host, self.token, self.inbound, self.wake = host, token, inbound, wake
        self.max_message_bytes = max_message_bytes
        self.idle_timeout = idle_timeout
        self.dropped = 0               # messages dropped by the rate limit since the last report (loop thread)
        self.refused_connections = 0   # connections closed on accept (too many open, or no descriptors)
        self.accept_paused_until = 0.0
        self.accepting = True
        self.flood_pause, self.flood_at = FLOOD_PAUSE, -1e9   # the next pause after a cut-off; the last cut
        self.check_host = is_loopback(host) and not token
        self.clients = set()
        self.queues = {}               # client -> its messages not yet taken, in order (at most BURST each)
        self.queue_lock = threading.Lock()
        self.n_clients = 0
        self.snapshot = {}             # kind -> JSON text: what a page that connects now is shown first
        self.snapshot_lock = threading.Lock()
        self.loop = None
        self.started = threading.Event()
        try:
            self.sockets = tornado.netutil.bind_sockets(port, address=host)
        except OSError as exc:
            raise ParameterError(f"cannot serve on {host}:{port}: {exc.strerror or exc}") from None
        self.port = self.sockets[0].getsockname()[1]
        self.thread = threading.Thread(target=self._run, name="teach_web-http", daemon=True)

    @property
    def url(self):
        return page_url(self.host, self.port)

    def start(self):
        self.thread.start()
        self.started.wait(10.0)

    def _run(self):
        asyncio.run(self._serve())

    async def _serve(self):
        import tornado.httpserver
        import tornado.ioloop
        import tornado.web
        import tornado.websocket
        server_self = self

        class Page(tornado.web.RequestHandler):
            def prepare(self):
                # The page needs the token; its script and style (self.path_args) hold no secret.
                if not self.path_args and not server_self.token_ok(self.get_query_argument("token", "")):
                    self.set_status(403)
                    self.finish("403: this page needs the token of the URL that teach_web printed\n")
                elif server_self.check_host and not server_self.host_ok(self.request.host):
                    self.set_status(403)
                    self.finish("403: unexpected Host (serve on a loopback address by name or number)\n")

            def set_default_headers(self):
                self.set_header("Cache-Control", "no-store")
                self.set_header("X-Frame-Options", "DENY")
                self.set_header("Referrer-Policy", "no-referrer")     # the token in the URL never leaves
                self.set_header("Content-Security-Policy",
                                "default-src 'self'; img-src 'self' blob: data:; connect-src 'self' ws: wss:; "
                                "style-src 'self'; script-src 'self'; frame-ancestors 'none'")

            def get(self, name="index.html"):
                path = WEB_DIR / name
                self.set_header("Content-Type", {"html": "text/html", "js": "text/javascript",
                                                 "css": "text/css"}[path.suffix[1:]] + "; charset=utf-8")
                self.finish(path.read_bytes())

        class NoIcon(tornado.web.RequestHandler):
            def get(self):
                self.set_status(204)

        class Socket(tornado.websocket.WebSocketHandler):
            def check_origin(self, origin):
                ok, reason = server_self.origin_ok(origin, self.request.host)
                if not ok:
                    server_self.inbound.put(("refused", reason))
                    server_self.wake()
                return ok

            def get(self, *args, **kwargs):
                # every check before the upgrade: tornado's cross-origin check alone lets a rebound page in
                reason = None
                if not server_self.token_ok(self.get_query_argument("token", "")):
                    reason = "token"
                elif server_self.check_host and not server_self.host_ok(self.request.host):
                    reason = "host"
                elif "Origin" in self.request.headers:
                    ok, why = server_self.origin_ok(self.request.headers["Origin"], self.request.host)
                    reason = None if ok else why
                if reason is not None:
                    server_self.inbound.put(("refused", reason))
                    server_self.wake()
                    self.set_status(403)
                    self.finish(f"403: {reason}\n")
                    return None
                return super().get(*args, **kwargs)

            def open(self):
                self.set_nodelay(True)
                self.frame_busy, self.frame_next = False, None
                self.credit, self.credit_at = BURST, time.monotonic()
                self.flood, self.flood_since = 0, time.monotonic()     # messages dropped in this second
                server_self.clients.add(self)
                server_self.n_clients = len(server_self.clients)
                server_self.inbound.put(("pages",))
                server_self.wake()
                with server_self.snapshot_lock:
                    first = list(server_self.snapshot.values())
                for text in first:
                    self.write_message(text).add_done_callback(_retrieve)

            def on_message(self, message):
                now = time.monotonic()
                self.credit = min(BURST, self.credit + (now - self.credit_at) * RATE)
                self.credit_at = now
                if self.credit < 1.0:          # over its rate: dropped here, counted once a second
                    server_self.dropped += 1
                    if now - self.flood_since >= 1.0:
                        self.flood, self.flood_since = 0, now
                    self.flood += 1
                    if self.flood >= FLOOD_CLOSE:
                        self.cut_off()
                        server_self.flooded(now)
                    return
                self.credit -= 1.0
                server_self.enqueue(self, message)

            def cut_off(self):
                """A flooding connection: say why (1008), then drop it at once, unread (no closing handshake)."""
                conn = self.ws_connection
                self.close(1008, "too many messages")
                if conn is not None and conn.stream is not None:
                    conn.stream.close()

            def on_close(self):
                server_self.clients.discard(self)       # its queued messages are still taken (then it goes)
                server_self.n_clients = len(server_self.clients)
                server_self.inbound.put(("pages",))
                server_self.wake()

        class Server(tornado.httpserver.HTTPServer):
            def handle_stream(self, stream, address):
                if len(self._connections) >= MAX_CONNECTIONS:      # tornado's set of open HTTP connections
                    server_self.refused_connections += 1
                    stream.close()
                    return None
                return super().handle_stream(stream, address)

        ping = min(10.0, self.idle_timeout)
        app = tornado.web.Application(
            [(r"/", Page), (r"/(teach\.js|teach\.css)", Page), (r"/ws", Socket), (r"/favicon\.ico", NoIcon)],
            websocket_max_message_size=64 * self.max_message_bytes, websocket_ping_interval=ping,
            websocket_ping_timeout=max(ping, self.idle_timeout))
        self.http = Server(app, idle_connection_timeout=self.idle_timeout, body_timeout=self.idle_timeout,
                           max_header_size=16384, max_body_size=65536)
        self.loop = tornado.ioloop.IOLoop.current()
        for sock in self.sockets:
            sock.setblocking(False)
            self.loop.add_handler(sock, self._accept, tornado.ioloop.IOLoop.READ)
        reporter = tornado.ioloop.PeriodicCallback(self._report, 1000)
        reporter.start()
        self.stopping = asyncio.Event()
        self.started.set()
        await self.stopping.wait()
        self.http.stop()
        for sock in self.sockets:
            if self.accepting:
                self.loop.remove_handler(sock)
            sock.close()
        for client in list(self.clients):
            client.close(1001, "teach_web stopped")
        await asyncio.sleep(0.05)

    # ---- accepting (loop thread)
    def _accept(self, sock, events):
        """Accept what is waiting (tornado's own accept loop logs a traceback per EMFILE, in a busy loop)."""
        for _ in range(128):
            try:
                conn, address = sock.accept()
            except (BlockingIOError, InterruptedError, ConnectionAbortedError):
                return
            except OSError as exc:
                if exc.errno not in (errno.EMFILE, errno.ENFILE, errno.ENOBUFS, errno.ENOMEM):
                    raise
                # out of descriptors: stop accepting for a second, one warning (the report says how often)
                self.refused_connections += 1
                if time.monotonic() >= self.accept_paused_until:
                    log.warning("teach_web: out of file descriptors (%s); not accepting for a second", exc.strerror)
                self.pause_accepting(1.0)
                return
            self.http._handle_connection(conn, address)     # TCPServer's per-connection entry (tornado 6.6)

    def enqueue(self, client, message):
        """A message within its connection's rate, for the node (loop thread); a connection's queue holds at most
        :data:`BURST` (more is dropped and counted, as over the rate)."""
        with self.queue_lock:
            q = self.queues.setdefault(client, deque())
            if len(q) >= BURST:
                self.dropped += 1
                return
            q.append(message)
        self.inbound.put(("messages",))
        self.wake()

    def take(self):
        """``([(client, message)], more)``: the oldest message of each connection that has one, and whether any
        is left (any thread). Taken a round at a time, a page's click waits behind one message of each other
        page at most, never behind a flooder's backlog."""
        with self.queue_lock:
            out = [(c, q.popleft()) for c, q in self.queues.items() if q]
            for c in [c for c, q in self.queues.items() if not q and c not in self.clients]:
                del self.queues[c]                   # a closed page, all its messages taken
            return out, any(self.queues.values())

    def pause_accepting(self, seconds):
        """Leave new connections in the kernel's backlog for ``seconds`` (loop thread)."""
        self.accept_paused_until = max(self.accept_paused_until, time.monotonic() + seconds)
        if self.accepting:
            self.accepting = False
            for sock in self.sockets:
                self.loop.remove_handler(sock)
            self.loop.call_later(seconds, self._resume_accepting)

    def _resume_accepting(self):
        wait = self.accept_paused_until - time.monotonic()
        if wait > 0.01:                              # paused again meanwhile: the longer pause holds
            self.loop.call_later(wait, self._resume_accepting)
            return
        self.accepting = True
        for sock in self.sockets:
            self.loop.add_handler(sock, self._accept, self.loop.READ)

    def flooded(self, now):
        """A flooding connection was cut off: accept nothing for a while, longer while floods follow."""
        if now < self.accept_paused_until:
            return                                       # paused already: the flooders still open are cut one by one
        if now - self.flood_at > 2 * FLOOD_PAUSE_MAX:
            self.flood_pause = FLOOD_PAUSE               # quiet for a while: start short again
        self.flood_at = now
        self.pause_accepting(self.flood_pause)
        self.flood_pause = min(FLOOD_PAUSE_MAX, 2 * self.flood_pause)

    def _report(self):
        """Once a second: the messages dropped by the rate limit and the connections refused, as counts."""
        if self.dropped or self.refused_connections:
            self.inbound.put(("dropped", self.dropped, self.refused_connections))
            self.dropped = self.refused_connections = 0
            self.wake()

    # ---- checks (loop thread)
    def token_ok(self, given):
        return not self.token or hmac.compare_digest(given.encode(), self.token.encode())

    def host_ok(self, host_header):
        name = urlsplit(f"//{host_header}").hostname or ""
        return is_loopback(name) or name in LOOPBACK_NAMES

    def origin_ok(self, origin, host_header):
        """``(ok, reason)``: the page's own origin only (and, local without a token, a loopback Host)."""
        if urlsplit(origin).netloc.lower() != host_header.lower():
            return False, "origin"
        if self.check_host and not self.host_ok(host_header):
            return False, "host"
        return True, ""

    # ---- thread-safe: called from the ROS side
    def send(self, kind, payload, *, keep=True):
        """Send one JSON message to every page; ``keep``: also show it to pages that connect later."""
        text = json.dumps(dict(payload, type=kind), separators=(",", ":"))
        if keep:
            with self.snapshot_lock:
                self.snapshot[kind] = text
        if self.loop is not None:
            self.loop.add_callback(self._send_all, text)

    def forget(self, kind):
        """A page that connects from now on is not shown the last ``kind`` message (it no longer applies)."""
        with self.snapshot_lock:
            self.snapshot.pop(kind, None)

    def send_to(self, client, kind, payload):
        """Send one JSON message to the page ``client`` only (the answer to what it sent)."""
        text = json.dumps(dict(payload, type=kind), separators=(",", ":"))
        if self.loop is not None:
            self.loop.add_callback(self._send_one, client, text)

    def send_frame(self, jpeg: bytes):
        if self.loop is not None:
            self.loop.add_callback(self._frame_all, jpeg)

    def stop(self):
        if self.loop is not None and self.thread.is_alive():
            self.loop.add_callback(self.stopping.set)
            self.thread.join(timeout=3.0)

    # ---- loop thread
    def _send_all(self, text, clients=None):
        for client in list(self.clients if clients is None else clients):
            try:
                client.write_message(text).add_done_callback(_retrieve)
            except Exception:          # tornado.websocket.WebSocketClosedError: it is going away
                self.clients.discard(client)

    def _send_one(self, client, text):
        if client in self.clients:
            self._send_all(text, (client,))

    def _frame_all(self, jpeg):
        for client in list(self.clients):
            if client.frame_busy:
                client.frame_next = jpeg         # the latest frame only: a slow page skips frames
            else:
                self._write_frame(client, jpeg)

    def _write_frame(self, client, jpeg):
        try:
            future = client.write_message(jpeg, binary=True)
        except Exception:
            self.clients.discard(client)
            return
        client.frame_busy = True

        def done(f):
            _retrieve(f)
            client.frame_busy = False
            nxt, client.frame_next = client.frame_next, None
            if nxt is not None and client in self.clients:
                self._write_frame(client, nxt)

        future.add_done_callback(done)


def _retrieve(future):
    """Mark a write's outcome as seen: a page that closed mid-write is not an error worth a log line."""
    if not future.cancelled():
        future.exception()


