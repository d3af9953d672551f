"""How long a key press of ``modarb play --human`` waits for the server:
``python benchmarks/bench_play.py [--moves 200]``.

A session on the default world (default modules, ``p_chase`` 0 so that episodes last) is
served on 127.0.0.1 and driven over one keep-alive HTTP connection as the page drives it:
``POST /api/move`` and its full answer (state, frame, scoreboard; with the advice shown, every
arbitrator's explanation too). Prints the median and 90th percentile per move, with the
advice hidden and shown, and the parts of one answer timed alone (render, PNG, explain).
Compilation is excluded (a warm-up first), and so are the scoreboard's games, which run in a
thread of their own while a map begins (the moves are timed once that thread is idle). The
moves stay within the first map until it ends; the games of later maps then compete.
"""

import argparse
import http.client
import json
import statistics
import threading
import time

from modarb.modules import train_modules
from modarb.play import PlayServer, PlaySession, PlaySettings, serve
from modarb.replay.page import frame_uri


def timed(fn, n=50):
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n * 1000


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moves", type=int, default=200)
    args = ap.parse_args()
    session = PlaySession(PlaySettings(episodes=1000, seed=0, p_chase=0.0), train_modules())
    server = PlayServer(session, log=lambda line: None)
    ready = threading.Event()
    thread = threading.Thread(target=serve, args=(server,), daemon=True,
                              kwargs={"open_browser": False, "echo": lambda s: None, "ready": ready})  # fmt: skip
    thread.start()
    ready.wait()
    conn = http.client.HTTPConnection("127.0.0.1", server.port)
    headers = {"X-Modarb-Token": server.token, "Content-Type": "application/json"}

    def post(route, body):
        conn.request("POST", f"/api/{route}", body=json.dumps(body), headers=headers)
        return json.loads(conn.getresponse().read())

    post("advice", {"show": True})  # warm-up: every arbitrator's code compiled
    post("advice", {"show": False})
    with session._ahead:  # the scoreboard's games of maps 1 and 2 done: no thread competes
        session._ahead.wait_for(lambda: 1 in session._scores)
    for show in (False, True):
        post("advice", {"show": show})
        times = []
        for i in range(args.moves):
            t = time.perf_counter()
            state = post("move", {"action": i % 4})
            times.append(time.perf_counter() - t)
            if state["done"]:
                post("next", {})
        times.sort()
        print(f"advice {'shown' if show else 'hidden'}: median "
              f"{statistics.median(times) * 1000:.1f} ms, p90 "
              f"{times[int(0.9 * len(times))] * 1000:.1f} ms per move ({args.moves} moves)")  # fmt: skip
    print(f"parts: render {timed(session.base.render):.1f} ms, PNG "
          f"{timed(lambda: frame_uri(session.base.render())):.1f} ms (render included), "
          f"explain of {len(session.arbitrators)} arbitrators {timed(session.explain, 20):.1f} ms")  # fmt: skip
    server.shutdown()
    thread.join()
