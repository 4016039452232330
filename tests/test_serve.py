"""`pushgrasp serve` and `pushgrasp.client` on an ephemeral port: the same decisions as the
Policy API and `pushgrasp act`, the refusals (401, 413, 400, 404, 408), sessions with their own
failed-grasp memory, refusal to serve a network without a token, and SIGTERM draining."""

import asyncio
import base64
import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fastapi")
uvicorn = pytest.importorskip("uvicorn")

from pushgrasp.client import PolicyClient, ServerError, decision_from_json  # noqa: E402
from pushgrasp.perception import (  # noqa: E402
    heightmap_from_depth,
    load_depth,
    load_intrinsics,
    load_pose,
)
from pushgrasp.server import (  # noqa: E402
    BadRequest,
    PolicyService,
    build_app,
    encode_array,
    read_body,
    session_copy,
)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "camera"
TOKEN = "test-token-" + "x" * 24
MAX_BODY = 2 * 1024 * 1024
TIMEOUT = 2.0


def _example():
    from PIL import Image

    depth = np.asarray(Image.open(EXAMPLE / "depth.png"))
    k = json.loads((EXAMPLE / "K.json").read_text())
    pose = json.loads((EXAMPLE / "T.json").read_text())["camera_to_world"]
    return depth, k, pose


@pytest.fixture(scope="module")
def server():
    from pushgrasp.robot import CAMERA_POLICY, load_policy

    template = load_policy(CAMERA_POLICY)  # the camera path's default, as `pushgrasp act`'s
    service = PolicyService(template, CAMERA_POLICY)
    app = build_app(service, TOKEN, max_body=MAX_BODY, timeout=TIMEOUT)
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM, socket.IPPROTO_TCP)  # NODELAY
    sock.bind(("127.0.0.1", 0))
    sock.listen(64)
    port = sock.getsockname()[1]
    srv = uvicorn.Server(uvicorn.Config(app, log_level="warning", lifespan="off",
                                        access_log=False))
    thread = threading.Thread(target=srv.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not srv.started and time.monotonic() < deadline:
        time.sleep(0.02)
    assert srv.started
    yield {"url": f"http://127.0.0.1:{port}", "port": port, "service": service,
           "template": template, "app": app}
    srv.should_exit = True
    thread.join(10)
    sock.close()


@pytest.fixture
def client(server):
    c = PolicyClient(server["url"], TOKEN)
    c.new_session()
    yield c
    c.close()


def _raw(port: int, data: bytes, wait: float = 10.0) -> tuple[int, dict]:
    """Send raw bytes, return (status, JSON body) of the answer."""
    with socket.create_connection(("127.0.0.1", port), timeout=wait) as s:
        s.sendall(data)
        return _read_response(s)


def _read_response(s) -> tuple[int, dict]:
    buf = b""
    while b"\r\n\r\n" not in buf:
        chunk = s.recv(65536)
        if not chunk:
            break
        buf += chunk
    head, _, body = buf.partition(b"\r\n\r\n")
    status = int(head.split()[1])
    length = int(re.search(rb"content-length: (\d+)", head, re.I)[1])
    while len(body) < length:
        chunk = s.recv(65536)
        if not chunk:
            break
        body += chunk
    return status, json.loads(body)


def _post_head(path: str, length: int, token: str = TOKEN) -> bytes:
    return (f"POST {path} HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer {token}\r\n"
            f"Content-Type: application/json\r\nContent-Length: {length}\r\n\r\n").encode()


def _close(a, b, rel: float = 1e-5) -> bool:
    """JSON values equal, floats to a relative rel (CPUs differ in float rounding)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k], rel) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y, rel) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        return a == pytest.approx(b, rel=rel, abs=1e-9)
    return a == b


def _still_answers(client) -> None:
    d = client.decide(heightmap=np.zeros((100, 100), np.float32))
    assert d.primitive in ("grasp", "push")


# --------------------------------------------------------------------------- round trips
def test_a_round_trip_gives_act_s_json_and_the_policy_s_decision(server, client):
    depth, k, pose = _example()
    decision = client.decide(depth=depth, intrinsics=k, pose=pose)
    # the stored decision was written on another CPU: floats agree to rounding, the rest exactly
    assert _close(client.last_json, json.loads((EXAMPLE / "decision.json").read_text()))
    projection = heightmap_from_depth(load_depth(EXAMPLE / "depth.png"),
                                      load_intrinsics(EXAMPLE / "K.json"),
                                      load_pose(EXAMPLE / "T.json"))
    local = session_copy(server["template"]).decide(projection.heightmap)
    assert decision.to_json() == local.to_json()
    assert (decision.primitive, decision.pixel) == (local.primitive, local.pixel)


def test_a_heightmap_round_trip_equals_the_in_process_decision(server, client):
    hm = np.zeros((100, 100), np.float32)
    hm[40:46, 50:58] = 0.04
    local = session_copy(server["template"]).decide(hm)
    remote = client.decide(heightmap=hm)
    assert remote == decision_from_json(local.to_json())
    assert "seen_fraction" not in client.last_json


def test_sessions_do_not_share_failed_grasp_memory(server):
    depth, k, pose = _example()
    with PolicyClient(server["url"], TOKEN) as a, PolicyClient(server["url"], TOKEN) as b:
        a.new_session()
        b.new_session()
        first = a.decide(depth=depth, intrinsics=k, pose=pose)
        assert first.primitive == "grasp"
        a.report(success=False)
        again = a.decide(depth=depth, intrinsics=k, pose=pose)
        assert again.pixel != first.pixel  # a remembers its failure ...
        other = b.decide(depth=depth, intrinsics=k, pose=pose)
        assert other.pixel == first.pixel  # ... b never saw it


def test_health_readiness_and_metrics(server, client):
    import urllib.request

    with urllib.request.urlopen(server["url"] + "/healthz") as r:  # no token needed
        assert json.loads(r.read()) == {"status": "ok"}
    assert client.request("GET", "/readyz")["status"] == "ready"
    _still_answers(client)
    req = urllib.request.Request(server["url"] + "/metrics",
                                 headers={"Authorization": f"Bearer {TOKEN}"})
    with urllib.request.urlopen(req) as r:
        text = r.read().decode()
    assert re.search(r'pushgrasp_requests_total\{method="POST",endpoint="/v1/sessions/\{id\}/act",'
                     r'status="200"\} [1-9]', text)
    assert 'pushgrasp_request_seconds_bucket{method="POST",endpoint="/v1/sessions/{id}/act",' \
           'le="+Inf"}' in text
    assert TOKEN not in text


# --------------------------------------------------------------------------- refusals
@pytest.mark.parametrize("token", [None, "wrong-" + "y" * 30, ""])
def test_no_token_or_a_wrong_one_is_401_and_the_server_still_answers(server, client, token):
    import urllib.error
    import urllib.request

    headers = {} if token is None else {"Authorization": f"Bearer {token}"}
    req = urllib.request.Request(server["url"] + "/v1/sessions", method="POST", headers=headers)
    with pytest.raises(urllib.error.HTTPError) as err:
        urllib.request.urlopen(req)
    assert err.value.code == 401
    assert "bearer token" in json.loads(err.value.read())["error"]
    _still_answers(client)


def test_a_body_over_the_limit_is_413_before_it_is_sent(server, client):
    status, body = _raw(server["port"], _post_head(f"/v1/sessions/{client.session}/act",
                                                   MAX_BODY + 1))
    assert status == 413 and "over the limit" in body["error"]
    _still_answers(client)


def test_a_streamed_body_over_the_limit_is_413():
    chunks = [{"type": "http.request", "body": b"x" * 600, "more_body": True}] * 3

    async def receive():
        return chunks.pop()

    with pytest.raises(BadRequest) as err:
        asyncio.run(read_body(receive, 1000, 5.0, None))
    assert err.value.status == 413


def test_a_slow_body_is_408(server, client):
    with socket.create_connection(("127.0.0.1", server["port"]), timeout=10) as s:
        s.sendall(_post_head(f"/v1/sessions/{client.session}/act", 1000) + b"{")
        status, body = _read_response(s)
    assert status == 408 and "not received within" in body["error"]
    _still_answers(client)


def _bad_bodies():
    depth, k, pose = _example()
    good = {"depth": encode_array(depth), "intrinsics": k, "camera_to_world": pose}
    truncated = dict(good, depth=dict(good["depth"], data=good["depth"]["data"][:-8]))
    not_b64 = dict(good, depth=dict(good["depth"], data="@@@@"))
    dtype = dict(good, depth=dict(good["depth"], dtype="int8"))
    shape = dict(good, depth=dict(good["depth"], shape=[640, 480]))
    nan = np.zeros((100, 100), np.float32)
    nan[3, 3] = np.nan
    pose_bad = dict(good, camera_to_world=[[1, 0, 0, 0]] * 4)
    k_bad = dict(good, intrinsics=dict(k, fx=-1))
    return {
        "bad JSON": (b'{"depth": ', 400, "not valid JSON"),
        "NaN in JSON": (b'{"heightmap": NaN}', 400, "non-finite number NaN"),
        "not an object": (b"[1, 2]", 400, "must be a JSON object"),
        "truncated base64": (json.dumps(truncated).encode(), 400, "truncated"),
        "garbage base64": (json.dumps(not_b64).encode(), 400, "not valid base64"),
        "wrong dtype": (json.dumps(dtype).encode(), 400, "dtype must be one of"),
        "wrong shape": (json.dumps(shape).encode(), 400,
                        "depth is 480 × 640 but the intrinsics say 640 × 480"),
        "NaN in an array": (json.dumps({"heightmap": encode_array(nan)}).encode(), 400,
                            "heightmap contains NaN or inf"),
        "wrong heightmap size": (json.dumps({"heightmap": encode_array(
            np.zeros((50, 50), np.float32))}).encode(), 400, "heightmap must have shape"),
        "bad pose": (json.dumps(pose_bad).encode(), 400, "orthonormal"),
        "bad intrinsics": (json.dumps(k_bad).encode(), 400, "intrinsics: fx must be positive"),
        "nothing to act on": (b"{}", 400, "needs depth"),
    }


@pytest.mark.parametrize("case", list(_bad_bodies()))
def test_malformed_input_gets_a_one_line_reason_and_the_next_request_is_answered(
        server, client, case):
    body, status, reason = _bad_bodies()[case]
    got, answer = _raw(server["port"],
                       _post_head(f"/v1/sessions/{client.session}/act", len(body)) + body)
    assert got == status, answer
    assert reason in answer["error"] and "\n" not in answer["error"]
    _still_answers(client)


def test_the_malformed_image_reason_is_act_s(server, client, tmp_path):
    """The 400 for an image of the wrong size names what `pushgrasp act` names."""
    from PIL import Image

    from pushgrasp.cli import main

    depth, k, pose = _example()
    small = depth[:, :320].copy()
    Image.fromarray(small).save(tmp_path / "d.png")
    with pytest.raises(ServerError) as err:
        client.decide(depth=small, intrinsics=k, pose=pose)
    assert err.value.status == 400
    import contextlib
    import io

    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
        rc = main(["act", "--depth", str(tmp_path / "d.png"), "--intrinsics",
                   str(EXAMPLE / "K.json"), "--camera-pose", str(EXAMPLE / "T.json"),
                   "--out", str(tmp_path / "out.json")])
    assert rc == 2
    assert stderr.getvalue().strip() == f"pushgrasp act: error: {err.value.message}"


def test_an_unknown_session_is_404(server, client):
    with PolicyClient(server["url"], TOKEN) as c:
        c.session = "no-such-session"
        with pytest.raises(ServerError) as err:
            c.decide(heightmap=np.zeros((100, 100), np.float32))
        assert err.value.status == 404 and "unknown session" in err.value.message
        c.session = None
    _still_answers(client)


def test_a_closed_session_is_gone(server):
    c = PolicyClient(server["url"], TOKEN)
    sid = c.new_session()
    c.close()
    c.session = sid
    with pytest.raises(ServerError) as err:
        c.report(success=True)
    assert err.value.status == 404
    c.session = None


# --------------------------------------------------------------------------- starting
def test_a_network_address_without_a_token_file_is_refused_at_start(capsys):
    from pushgrasp.cli import main

    assert main(["serve", "--host", "0.0.0.0", "--port", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pushgrasp serve: error: --host 0.0.0.0")
    assert "--token-file" in err[0]


def test_a_generated_token_file_is_private_and_a_short_token_is_refused(tmp_path):
    from pushgrasp.cli.serve import new_token_file, read_token
    from pushgrasp.config import ConfigError

    token, path = new_token_file()
    try:
        assert os.stat(path).st_mode & 0o777 == 0o600
        assert read_token(path) == token and len(token) >= 32
    finally:
        os.unlink(path)
    (tmp_path / "t").write_text("short\n")
    with pytest.raises(ConfigError, match="at least 16"):
        read_token(str(tmp_path / "t"))


def test_sigterm_drains_the_request_in_flight_and_exits_0(tmp_path):
    token_file = tmp_path / "token"
    token_file.write_text(TOKEN + "\n")
    proc = subprocess.Popen(
        [sys.executable, "-m", "pushgrasp.cli", "serve", "--port", "0", "--token-file",
         str(token_file), "--timeout", "30"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        line = proc.stdout.readline()
        m = re.search(r"http://127\.0\.0\.1:(\d+) \(bearer token in (.+)\)", line)
        assert m, line + proc.stderr.read()
        assert TOKEN not in line
        port = int(m[1])
        sid = PolicyClient(f"http://127.0.0.1:{port}", TOKEN).new_session()
        body = json.dumps({"heightmap": encode_array(np.zeros((100, 100), np.float32))})
        body = body.encode()
        with socket.create_connection(("127.0.0.1", port), timeout=30) as s:
            s.sendall(_post_head(f"/v1/sessions/{sid}/act", len(body)) + body[:100])
            time.sleep(0.3)  # the request is in flight: headers in, body arriving
            proc.send_signal(signal.SIGTERM)
            time.sleep(0.5)
            assert proc.poll() is None  # waits for it
            s.sendall(body[100:])
            status, answer = _read_response(s)
        assert status == 200 and answer["primitive"] in ("grasp", "push")
        assert proc.wait(timeout=30) == 0
        err = proc.stderr.read()
        assert TOKEN not in err and "Traceback" not in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_the_wire_format_is_little_endian_c_order():
    a = np.arange(6, dtype=np.uint16).reshape(2, 3)
    wire = encode_array(a)
    assert wire["dtype"] == "uint16" and wire["shape"] == [2, 3]
    assert base64.b64decode(wire["data"]) == bytes([0, 0, 1, 0, 2, 0, 3, 0, 4, 0, 5, 0])


def test_the_listening_socket_says_tcp_so_answers_are_not_held_back_by_nagle():
    """asyncio sets TCP_NODELAY only on IPPROTO_TCP sockets; without it each answer waited
    ~40 ms for the client's delayed ACK."""
    from pushgrasp.cli.serve import listen

    sock = listen("127.0.0.1", 0)
    try:
        assert sock.proto == socket.IPPROTO_TCP
    finally:
        sock.close()


def test_a_bug_is_a_500_with_one_line_and_the_server_goes_on(server, client, monkeypatch):
    def broken(*args):
        raise RuntimeError("boom")

    monkeypatch.setattr(server["service"], "act", broken)
    with pytest.raises(ServerError) as err:
        client.decide(heightmap=np.zeros((100, 100), np.float32))
    assert err.value.status == 500 and "RuntimeError" in err.value.message
    monkeypatch.undo()
    _still_answers(client)


def test_the_readme_curl_body_is_a_heightmap_the_policy_decides_on():
    from pushgrasp.agents import make_policy
    from pushgrasp.server import decode_array

    body = json.loads((EXAMPLE.parent / "serve" / "heightmap.json").read_text())
    hm = decode_array(body["heightmap"], "heightmap")
    assert hm.shape == (100, 100) and hm.dtype == np.float32 and hm.max() > 0.02
    assert make_policy("full").act({"heightmap": hm}, {})["primitive"] in (0, 1)
