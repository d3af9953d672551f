"""A play server run in a thread, and its API called without a browser."""

import http.client
import json
import threading
from contextlib import contextmanager

from modarb.play import PlayServer, serve


class Running:
    """A :class:`PlayServer` serving in a thread: its log lines and, once stopped, the
    session's note on an unfinished episode."""

    def __init__(self, server: PlayServer) -> None:
        self.server = server
        self.logs: list[str] = []
        self.notes: list[object] = []

    @property
    def url(self) -> str:
        return self.server.url

    def call(self, method, path, body=None, token=True, headers=None, raw=None):
        """``(status, JSON answer)`` of one request."""
        conn = http.client.HTTPConnection("127.0.0.1", self.server.port, timeout=30)
        h = {"Content-Type": "application/json"}
        if token:
            h["X-Modarb-Token"] = self.server.token
        h.update(headers or {})
        data = raw if raw is not None else (None if body is None else json.dumps(body).encode())
        conn.request(method, path, body=data, headers=h)
        r = conn.getresponse()
        text = r.read()
        conn.close()
        ctype = r.getheader("Content-Type", "")
        return r.status, (json.loads(text) if ctype.startswith("application/json") else text)


@contextmanager
def running(session, port=0):
    """Serve ``session`` until the block ends (then the session is closed)."""
    run = Running(PlayServer(session, port=port, log=lambda line: run.logs.append(line)))
    ready = threading.Event()

    def target():
        run.notes.append(serve(run.server, open_browser=False, echo=run.logs.append, ready=ready))

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    ready.wait(10)
    try:
        yield run
    finally:
        run.server.shutdown()
        thread.join(10)
