"""The play server without a browser: the token, the refusals (4xx and a log line, never a
traceback page), and the command line's Ctrl-C and second session on one file."""

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from modarb.demos import load_demos, verify
from modarb.play import PlaySession, PlaySettings

from .conftest import running

SETTINGS = PlaySettings(episodes=2, seed=1, size=5, max_steps=30)


@pytest.fixture
def run(modules5, tmp_path):
    with running(PlaySession(SETTINGS, modules5, record=tmp_path / "s.parquet")) as r:
        yield r


def test_the_page_and_the_api_need_the_sessions_token(run):
    port, token = run.server.port, run.server.token
    status, page = run.call("GET", f"/?token={token}", token=False)
    assert status == 200 and b"modarb play" in page and token.encode() not in page
    for path, sent in [("/", False), ("/?token=wrong", False), ("/api/state", False)]:
        status, answer = run.call("GET", path, token=sent)
        assert status == 403 and "token" in answer["error"]
    status, answer = run.call("GET", "/api/state", headers={"X-Modarb-Token": "x" * len(token)})
    assert status == 403
    status, answer = run.call("POST", "/api/move", {"action": 1}, token=False)
    assert status == 403 and run.server.session.step == 0  # nothing moved
    status, answer = run.call("GET", "/api/state", headers={"Host": f"evil.example:{port}"})
    assert status == 403 and "Host" in answer["error"]
    assert sum("refused" in line and " 403 " in line for line in run.logs) == 6
    status, state = run.call("GET", "/api/state")
    assert status == 200 and state["step"] == 0 and state["episodes"] == 2


@pytest.mark.parametrize(
    "method, path, body, status, match",
    [
        ("GET", "/etc/passwd", None, 404, "serves only its page"),
        ("GET", "/../../etc/passwd", None, 404, "serves only its page"),
        ("GET", "/api/nothing", None, 404, "no such API call"),
        ("GET", "/api/move", None, 405, "GET is not allowed"),
        ("DELETE", "/api/state", None, 405, "DELETE is not allowed"),
        ("POST", "/api/move", b"{not json", 400, "not JSON"),
        ("POST", "/api/move", b"[1, 2]", 400, "JSON object"),
        ("POST", "/api/move", b'{"action": 9}', 400, "action must be an integer 0..3"),
        ("POST", "/api/move", b'{"step": 1}', 400, "needs the field 'action'"),
        ("POST", "/api/agent", b'{"arbitrator": "../x"}', 400, "arbitrator must be one of"),
        ("POST", "/api/next", b"{}", 409, "still being played"),
        ("POST", "/api/move", b"x" * 5000, 413, "at most 4096"),
    ],
)
def test_unknown_and_malformed_requests_get_4xx_and_a_log_line(
    run, method, path, body, status, match
):
    got, answer = run.call(method, path, raw=body)
    assert got == status and re.search(match, answer["error"])
    assert any(f" {status} " in line and "refused" in line for line in run.logs)
    assert not any("Traceback" in line for line in run.logs)


def test_a_wrong_content_type_and_a_broken_request_line_are_refused(run):
    got, answer = run.call("POST", "/api/move", raw=b'{"action": 1}',
                           headers={"Content-Type": "text/plain"})  # fmt: skip
    assert got == 415 and run.server.session.step == 0
    with socket.create_connection(("127.0.0.1", run.server.port), timeout=10) as s:
        s.sendall(b"GARBAGE\r\n\r\n")
        reply = s.recv(4096).decode()
    assert reply.startswith("HTTP/1.") and " 400 " in reply.splitlines()[0]
    assert "application/json" in reply and "<html" not in reply.lower()
    assert any(" 400 " in line for line in run.logs)


def _cli(*args):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([sys.executable, "-m", "modarb", "play", "--human", "--no-browser",
                             *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)  # fmt: skip


def _address(proc) -> str:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        found = re.search(r"http://127\.0\.0\.1:\d+/\?token=\S+", line)
        if found:
            return found.group(0)
        if proc.poll() is not None:
            break
    raise AssertionError(f"no address printed: {proc.stderr.read()}")


def _post(url, route, body):
    import urllib.request

    port = int(re.search(r":(\d+)/", url).group(1))
    token = url.split("token=")[1]
    req = urllib.request.Request(
        f"http://127.0.0.1:{port}/api/{route}",
        data=json.dumps(body).encode(),
        headers={"X-Modarb-Token": token, "Content-Type": "application/json"},
    )
    with urllib.request.urlopen(req, timeout=60) as r:
        return json.loads(r.read())


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_with_the_finished_episodes_in_the_file_and_one_writer_only(
    modules5, tmp_path
):
    mods = modules5.save(tmp_path / "m.npz")
    out = tmp_path / "me.parquet"
    args = ["--modules", mods, "--size", "5", "--max-steps", "30", "--episodes", "3",
            "--seed", "2", "--record", out]  # fmt: skip
    proc = _cli(*args)
    try:
        url = _address(proc)
        second = _cli(*args)
        _, err = second.communicate(timeout=120)
        assert second.returncode == 2 and "another recording session" in err
        state = {"done": False}
        while not state["done"]:
            state = _post(url, "move", {"action": 0})
        _post(url, "next", {})
        _post(url, "move", {"action": 1})  # the second episode is left unfinished
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    assert "Traceback" not in stderr and "Traceback" not in stdout
    assert "episode 2 of 3 (seed 3) was left after 1 step: not recorded" in stdout
    assert "1 episode recorded in" in stdout
    demos = load_demos(out)
    assert demos.n_episodes == 1 and verify(demos) == len(demos) == state["step"]
    assert Path(out).exists()


def test_the_address_is_printed_and_opened_in_a_browser_on_the_port_asked(
    modules5, monkeypatch
):
    import threading
    import webbrowser

    from modarb.play import PlayServer, serve

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        free = s.getsockname()[1]
    opened, said = [], []
    monkeypatch.setattr(webbrowser, "open", opened.append)
    server = PlayServer(PlaySession(SETTINGS, modules5), port=free)
    assert server.port == free and server.url.startswith(f"http://127.0.0.1:{free}/?token=")
    ready = threading.Event()
    thread = threading.Thread(target=serve, args=(server,), daemon=True,
                              kwargs={"echo": said.append, "ready": ready})  # fmt: skip
    thread.start()
    ready.wait(10)
    server.shutdown()
    thread.join(10)
    assert opened == [server.url] and any(server.url in line for line in said)
    assert server.session.closed


def test_a_port_in_use_is_a_one_line_error(modules5, tmp_path):
    from typer.testing import CliRunner

    from modarb.cli import app

    mods = modules5.save(tmp_path / "m.npz")
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        result = CliRunner().invoke(app, ["play", "--human", "--no-browser", "--modules", str(mods),
                                          "--size", "5", "--port", str(port),
                                          "--record", str(tmp_path / "r.parquet")])  # fmt: skip
    assert result.exit_code == 2
    assert f"--port: cannot listen on 127.0.0.1:{port}" in result.output
    assert not (tmp_path / "r.parquet").exists()
    from modarb.demos import DemoWriter

    DemoWriter(tmp_path / "r.parquet").close()  # the refused session let go of the file


@pytest.mark.parametrize(
    "args, match",
    [
        (["--human", "--explain"], "--explain: not with --human"),
        (["--record", "x.parquet"], "--record: only with --human"),
        (["--episodes", "3", "--port", "9"], "--episodes, --port: only with --human"),
        (["--human", "--port", "70000"], "--port must be from 0"),
        (["--human", "--record", "x.csv"], "--record: x.csv must end in .parquet"),
        (["--human", "--episodes", "0"], "--episodes: episodes must be an integer from 1"),
    ],
)
def test_bad_options_are_one_line_errors_before_anything_is_served(
    args, match, tmp_path, monkeypatch
):
    from typer.testing import CliRunner

    from modarb.cli import app

    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(app, ["play", *args])
    assert result.exit_code == 2 and match in result.output
    assert "Traceback" not in result.output and list(tmp_path.iterdir()) == []
