"""The local web server of ``modarb play --human``: its page and its JSON API, nothing else.

Standard library only (:class:`http.server.ThreadingHTTPServer`): one person on one machine
needs no more. Security: the server listens on 127.0.0.1 only; every request must carry the
session's random token (the page: ``?token=`` in its address; the API: the header
``X-Modarb-Token``, which a page from elsewhere cannot send without the server's consent, and
the server consents to nothing cross-origin); the Host header must name 127.0.0.1 or
localhost (no DNS rebinding); no request names a file. A refused, unknown or malformed
request gets a 4xx JSON answer and one line in the log, never a traceback page.

The API (each answer is :meth:`~modarb.play.session.PlaySession.state`):

==========================  ===========================================================
``GET /api/state``          the state now
``POST /api/move``          ``{"action": 0..3}``: the person's move (0 Up, 1 Down, ...)
``POST /api/agent``         ``{"arbitrator": NAME}``: one step handed to an arbitrator
``POST /api/advice``        ``{"show": true|false}``: advice on or off
``POST /api/next``          ``{}``: the next map, once the episode has ended
==========================  ===========================================================
"""

from __future__ import annotations

import hmac
import json
import secrets
import signal
import sys
import threading
from collections.abc import Callable
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any
from urllib.parse import parse_qs, urlsplit

from modarb.play.page import render_page
from modarb.play.session import OutOfTurn, PlaySession

HOST = "127.0.0.1"
TOKEN_HEADER = "X-Modarb-Token"
MAX_BODY = 4096
"""Largest request body read, in bytes (the API's bodies are a few dozen)."""
PAGE_CSP = (
    "default-src 'none'; img-src data:; style-src 'unsafe-inline'; "
    "script-src 'unsafe-inline'; connect-src 'self'; frame-ancestors 'none'; "
    "base-uri 'none'; form-action 'none'"
)


ROUTES: dict[tuple[str, str], tuple[str, str | None]] = {
    ("GET", "state"): ("state", None),
    ("POST", "move"): ("move", "action"),
    ("POST", "agent"): ("hand", "arbitrator"),
    ("POST", "advice"): ("show_advice", "show"),
    ("POST", "next"): ("next_episode", None),
}
"""``(method, /api/ROUTE)``: the :class:`PlaySession` method it calls and the body's field
passed to it (the table of the module docstring)."""


class Refused(Exception):
    """A request answered with ``status`` and ``message`` (and a line in the log)."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


class PlayServer(ThreadingHTTPServer):
    """Serves one :class:`PlaySession` on ``127.0.0.1:port`` (0: a free port)."""

    daemon_threads = True
    allow_reuse_address = False

    def __init__(
        self,
        session: PlaySession,
        port: int = 0,
        log: Callable[[str], None] | None = None,
    ) -> None:
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise ValueError(
                f"port must be an integer from 0 (any free port) to 65535, got {port!r}"
            )
        self.session = session
        self.token = secrets.token_urlsafe(24)
        self.page = render_page(session.meta()).encode("utf-8")
        self.log = log or (lambda line: print(line, file=sys.stderr, flush=True))
        self._finished = 0
        super().__init__((HOST, port), Handler)
        self.port = int(self.server_address[1])
        self.hosts = {f"{HOST}:{self.port}", f"localhost:{self.port}"}

    @property
    def url(self) -> str:
        """The page's address, token included."""
        return f"http://{HOST}:{self.port}/?token={self.token}"

    def api(self, method: str, route: str, body: dict[str, Any]) -> dict[str, Any]:
        if (method, route) not in ROUTES:
            if any(r == route for _, r in ROUTES):
                raise Refused(405, f"{method} is not allowed on /api/{route}")
            raise Refused(404, f"no such API call: /api/{route}")
        call, field = ROUTES[(method, route)]
        args = () if field is None else (_field(body, field),)
        try:
            state = getattr(self.session, call)(*args)
        except OSError as exc:  # not the connection's: the session's own file system
            raise Refused(500, f"cannot write the recording: {exc.strerror or exc}") from None
        except OutOfTurn as exc:
            raise Refused(409, str(exc)) from None
        except ValueError as exc:
            raise Refused(400, str(exc)) from None
        self._report()
        return state

    def _report(self) -> None:
        """A line in the log for each episode that has just ended."""
        s = self.session
        with s.lock:
            new = s.results[self._finished :]
            self._finished = len(s.results)
        if s.write_error is not None and new:
            self.log(f"error: {s.write_error}")
        for r in new:
            me = r["person"]
            where = ""
            if s.recorder is not None and s.write_error is None:
                where = f"; recorded in {s.recorder.writer.path}"
            self.log(
                f"episode {r['episode'] + 1}/{s.settings.episodes} (seed {r['seed']}): "
                f"{me['outcome']} after {me['steps']} steps, reward {me['reward']:+g}, prizes "
                f"{me['collected']}/{r['n_prizes']}{where}"
            )


def _field(body: dict[str, Any], name: str) -> Any:
    if name not in body:
        raise Refused(400, f"the request body needs the field {name!r}")
    return body[name]


class Handler(BaseHTTPRequestHandler):
    """One request: the page, an API call, or a refusal."""

    server: PlayServer
    server_version = "modarb-play"
    sys_version = ""
    protocol_version = "HTTP/1.1"
    # The headers and the body go out in two writes: with Nagle's algorithm on, the second
    # waits for the client's delayed acknowledgement of the first (40 ms on Linux) at every
    # key press.
    disable_nagle_algorithm = True

    # -- answers ---------------------------------------------------------------------------
    def _send(
        self, status: int, body: bytes, content_type: str, extra: dict[str, str] | None = None
    ) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.send_header("Referrer-Policy", "no-referrer")
        for k, v in (extra or {}).items():
            self.send_header(k, v)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, status: int, data: Any) -> None:
        body = json.dumps(data, separators=(",", ":"), allow_nan=False).encode("utf-8")
        self._send(status, body, "application/json")

    def _refuse(self, status: int, message: str) -> None:
        command = getattr(self, "command", None)
        what = f"{command} {urlsplit(self.path).path}" if command else "request"
        self.server.log(f"refused {what} from {self.client_address[0]}: {status} {message}")
        self._json(status, {"error": message})

    def send_error(self, code: int, message: str | None = None, explain: str | None = None) -> None:
        """The standard library's own refusals (a malformed request line, an unknown
        method, an oversized header) as JSON and a log line, not its HTML page."""
        self.close_connection = True
        if self.request_version == "HTTP/0.9":
            self.request_version = "HTTP/1.0"  # a broken request line: answer with a status line
        try:
            self._refuse(code, message or self.responses.get(code, ("error",))[0])
        except OSError:
            pass  # the client has gone; nothing to answer

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002
        """Quiet: refusals are logged by :meth:`_refuse`, successes not at all."""

    # -- requests --------------------------------------------------------------------------
    def do_GET(self) -> None:
        self._handle("GET")

    def do_POST(self) -> None:
        self._handle("POST")

    def do_HEAD(self) -> None:
        self._handle("HEAD")

    def do_PUT(self) -> None:
        self._handle("PUT")

    def do_DELETE(self) -> None:
        self._handle("DELETE")

    def do_OPTIONS(self) -> None:
        self._handle("OPTIONS")

    def do_PATCH(self) -> None:
        self._handle("PATCH")

    def _handle(self, method: str) -> None:
        try:
            self._route(method)
        except Refused as r:
            if method == "POST" or r.status == 413:
                self.close_connection = True  # an unread body must not be taken for a request
            self._refuse(r.status, r.message)
        except OSError:
            raise  # the connection broke: the server's own handling closes it
        except Exception as exc:  # noqa: BLE001 (a bug must answer 500, not a traceback page)
            where = urlsplit(self.path).path
            self.server.log(f"error in {method} {where}: {type(exc).__name__}: {exc}")
            self.close_connection = True
            self._json(500, {"error": f"internal error: {type(exc).__name__}: {exc}"})

    def _route(self, method: str) -> None:
        srv = self.server
        if self.headers.get("Host", "") not in srv.hosts:
            raise Refused(
                403, "the Host header must be this server's address (127.0.0.1 or localhost)"
            )
        url = urlsplit(self.path)
        if url.path == "/":
            if method not in ("GET", "HEAD"):
                raise Refused(405, f"{method} is not allowed on /")
            given = parse_qs(url.query).get("token", [""])[0]
            if not hmac.compare_digest(given.encode(), srv.token.encode()):
                raise Refused(403, "the page's address needs this session's token (?token=...)")
            csp = {"Content-Security-Policy": PAGE_CSP}
            self._send(200, srv.page, "text/html; charset=utf-8", csp)
            return
        if not url.path.startswith("/api/"):
            raise Refused(404, "nothing here: this server serves only its page and /api/")
        given = self.headers.get(TOKEN_HEADER, "")
        if not hmac.compare_digest(given.encode(), srv.token.encode()):
            raise Refused(403, f"API calls need this session's token in the {TOKEN_HEADER} header")
        route = url.path[len("/api/") :]
        body = self._body() if method == "POST" else {}
        self._json(200, srv.api(method, route, body))

    def _body(self) -> dict[str, Any]:
        length = self.headers.get("Content-Length")
        if length is None or not length.isdigit():
            raise Refused(411, "a POST needs a Content-Length")
        n = int(length)
        if n > MAX_BODY:
            raise Refused(413, f"the request body is {n} bytes; at most {MAX_BODY} are read")
        ctype = self.headers.get("Content-Type", "").split(";")[0].strip().lower()
        if ctype != "application/json":
            raise Refused(415, "the request body must be application/json")
        raw = self.rfile.read(n)
        try:
            body = json.loads(raw or b"{}")
        except (json.JSONDecodeError, UnicodeDecodeError, RecursionError):
            raise Refused(400, "the request body is not JSON") from None
        if not isinstance(body, dict):
            raise Refused(400, "the request body must be a JSON object")
        return body


def serve(
    server: PlayServer,
    open_browser: bool = True,
    echo: Callable[[str], None] | None = None,
    ready: threading.Event | None = None,
) -> str | None:
    """Serve until Ctrl-C (or SIGTERM), then close the session: the recording is flushed
    (every finished episode is in the file) and released. Returns the session's note on an
    unfinished episode (``None`` if there was none)."""
    say = echo or (lambda line: print(line, flush=True))
    say(f"modarb play: open {server.url}")
    recorder = server.session.recorder
    where = ""
    if recorder is not None:
        where = f"; each episode is recorded in {recorder.writer.path} as it ends"
    say(f"(Ctrl-C stops the server{where})")
    if open_browser:
        import webbrowser

        webbrowser.open(server.url)

    def stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    previous = {}
    if threading.current_thread() is threading.main_thread():
        # Both set explicitly: a shell that starts a job in the background ignores SIGINT.
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, stop)
    try:
        if ready is not None:
            ready.set()
        server.serve_forever(poll_interval=0.2)
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
        note = server.session.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return note
