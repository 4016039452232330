"""Load and faults against `pushgrasp serve`, beside the in-process decision in the same run.

    .venv/bin/python benchmarks/serve.py [--clients 16] [--requests 50] [--threads 1]
        [--policy full] [--out results/serve.json]

The server runs as its own process (`python -m pushgrasp.cli serve --port 0`). Each of
``--clients`` threads opens a session and sends ``--requests`` decisions on the shipped example
(examples/camera: the depth image, K and pose, so every request projects and decides), reporting
a grasp success or failure after each by a pattern that depends on the client, so the sessions'
failed-grasp memories differ. The in-process reference replays the same sequences through
`load_policy` + `heightmap_from_depth` first (timed: the p50 of projection + decide), and every
answer must equal its reference JSON ("mismatched" otherwise; "lost" is a request without a
200 answer). One client alone runs the same first (the round trip without queueing behind the
other clients' decisions, which run one at a time).

While the load runs, faults run beside it: clients killed mid-upload (RST), a slowloris client
that sends one byte a second (408 expected after the server's --timeout), an oversized
Content-Length (413), garbage bodies (400) and garbage that is not HTTP at all. Last, SIGTERM
arrives while one request per client is in flight (headers and all but the last byte of the
body sent): each must still be answered 200 and the server must exit 0.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from pushgrasp.eval.table import cpu_name

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "camera"
PATTERNS = 3
"""Report patterns: client i reports success after request j when (j + i) % 3 == 0, so the
clients of one pattern (i % 3) share reference decisions."""


def success(client: int, j: int) -> bool:
    return (j + client % PATTERNS) % PATTERNS == 0


def example():
    from PIL import Image

    depth = np.asarray(Image.open(EXAMPLE / "depth.png"))
    k = json.loads((EXAMPLE / "K.json").read_text())
    pose = json.loads((EXAMPLE / "T.json").read_text())["camera_to_world"]
    return depth, k, pose


def reference(policy: str, requests: int, threads: int) -> tuple[dict, list[float]]:
    """{pattern: [decision JSON, ...]} and the in-process projection + decide times (s)."""
    import torch

    from pushgrasp.outputs import strict
    from pushgrasp.perception import heightmap_from_depth, load_depth, parse_intrinsics
    from pushgrasp.robot import load_policy
    from pushgrasp.server import session_copy

    torch.set_num_threads(threads)
    template = load_policy(policy)
    depth = load_depth(EXAMPLE / "depth.png")
    _, k, pose = example()
    intrinsics = parse_intrinsics(k)
    out, times = {}, []
    for pattern in range(PATTERNS):
        p = session_copy(template)
        seq = []
        for j in range(requests):
            t = time.perf_counter()
            projection = heightmap_from_depth(depth, intrinsics, np.asarray(pose))
            d = p.decide(projection.heightmap)
            times.append(time.perf_counter() - t)
            seq.append(strict({**d.to_json(), "policy": policy, "workspace": list(p.workspace),
                               "seen_fraction": float(projection.seen.mean())}))
            p.report(success(pattern, j))
        out[pattern] = seq
    return out, times


def start_server(policy: str, threads: int, token_file: str, timeout: float):
    proc = subprocess.Popen(
        [sys.executable, "-m", "pushgrasp.cli", "serve", "--policy", policy, "--port", "0",
         "--token-file", token_file, "--threads", str(threads), "--timeout", str(timeout)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    line = proc.stdout.readline()
    m = re.search(r"http://127\.0\.0\.1:(\d+)", line)
    if not m:
        proc.kill()
        raise SystemExit(f"server did not start: {line}{proc.stderr.read()}")
    return proc, int(m[1])


def load(url: str, token: str, clients: int, requests: int, ref: dict) -> dict:
    from pushgrasp.client import PolicyClient, ServerError

    depth, k, pose = example()
    results = [None] * clients
    barrier = threading.Barrier(clients)

    def run(i):
        c = PolicyClient(url, token)
        c.new_session()
        lat, lost, mismatched = [], 0, 0
        barrier.wait()
        for j in range(requests):
            t = time.perf_counter()
            try:
                c.decide(depth=depth, intrinsics=k, pose=pose)
                lat.append(time.perf_counter() - t)
                mismatched += c.last_json != ref[i % PATTERNS][j]
                c.report(success(i, j))
            except (ServerError, OSError):
                lost += 1
        c.close()
        results[i] = (lat, lost, mismatched)

    threads = [threading.Thread(target=run, args=(i,)) for i in range(clients)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.perf_counter() - t0
    lat = [x for r in results for x in r[0]]
    return {"answered": len(lat), "lost": sum(r[1] for r in results),
            "mismatched": sum(r[2] for r in results), "wall_s": wall,
            "throughput_per_s": len(lat) / wall,
            "p50_ms": float(np.percentile(lat, 50) * 1e3) if lat else None,
            "p99_ms": float(np.percentile(lat, 99) * 1e3) if lat else None}


def _head(path: str, length: int, token: str) -> bytes:
    return (f"POST {path} HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer {token}\r\n"
            f"Content-Type: application/json\r\nContent-Length: {length}\r\n\r\n").encode()


def _status(s) -> int | None:
    buf = b""
    try:
        while b"\r\n" not in buf:
            chunk = s.recv(4096)
            if not chunk:
                return None
            buf += chunk
    except OSError:
        return None
    return int(buf.split()[1])


def _read_all(s) -> tuple[int | None, bytes]:
    buf = b""
    while True:
        try:
            chunk = s.recv(65536)
        except OSError:
            break
        if not chunk:
            break
        buf += chunk
        head, sep, body = buf.partition(b"\r\n\r\n")
        m = re.search(rb"content-length: (\d+)", head, re.I)
        if sep and m and len(body) >= int(m[1]):
            break
    try:
        return int(buf.split()[1]), buf.partition(b"\r\n\r\n")[2]
    except (IndexError, ValueError):
        return None, buf


def faults(port: int, token: str, sid: str, timeout: float) -> dict:
    """Each fault once, beside the load; what the server answered."""
    import struct

    body = b'{"heightmap": {"dtype": "float32", "shape": [100, 100], "data": "' + b"A" * 5000
    out = {}

    def conn():
        return socket.create_connection(("127.0.0.1", port), timeout=timeout + 10)

    for _ in range(5):  # killed mid-upload: RST after part of the body
        s = conn()
        s.sendall(_head(f"/v1/sessions/{sid}/act", 60000, token) + body)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        s.close()
    out["killed_mid_request"] = 5
    s = conn()  # slowloris: one byte a second
    s.sendall(_head(f"/v1/sessions/{sid}/act", 60000, token))
    t = time.perf_counter()
    status = None
    s.settimeout(1.0)
    while time.perf_counter() - t < timeout + 5:
        try:
            s.sendall(b" ")
            data = s.recv(4096)
        except TimeoutError:
            continue
        except OSError:
            break
        status = int(data.split()[1]) if data else None
        break
    s.close()
    out["slowloris"] = {"status": status, "after_s": round(time.perf_counter() - t, 1)}
    with conn() as s:
        s.sendall(_head(f"/v1/sessions/{sid}/act", 100 * 2**20, token))
        out["oversized"] = _status(s)
    rng = np.random.default_rng(0)
    garbage = rng.integers(0, 256, 3000, dtype=np.uint8).tobytes()
    with conn() as s:
        s.sendall(_head(f"/v1/sessions/{sid}/act", len(garbage), token) + garbage)
        out["garbage_body"] = _read_all(s)[0]
    with conn() as s:
        s.sendall(garbage + b"\r\n\r\n")
        out["not_http"] = _read_all(s)[0]
    return out


def sigterm_drain(proc, port: int, token: str, clients: int) -> dict:
    from pushgrasp.client import PolicyClient
    from pushgrasp.server import encode_array

    depth, k, pose = example()
    body = json.dumps({"depth": encode_array(depth), "intrinsics": k,
                       "camera_to_world": pose}).encode()
    socks = []
    for _ in range(clients):
        sid = PolicyClient(f"http://127.0.0.1:{port}", token).new_session()
        s = socket.create_connection(("127.0.0.1", port), timeout=60)
        s.sendall(_head(f"/v1/sessions/{sid}/act", len(body), token) + body[:-1])
        socks.append(s)
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    time.sleep(0.5)
    alive = proc.poll() is None
    for s in socks:
        s.sendall(body[-1:])
    answered = sum(_read_all(s)[0] == 200 for s in socks)
    for s in socks:
        s.close()
    rc = proc.wait(timeout=60)
    return {"in_flight": clients, "answered_200": answered, "waited_for_them": alive,
            "exit_code": rc}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clients", type=int, default=16)
    ap.add_argument("--requests", type=int, default=50)
    ap.add_argument("--policy", default="full")
    ap.add_argument("--threads", type=int, default=1, help="torch threads, both sides")
    ap.add_argument("--timeout", type=float, default=5.0, help="the server's --timeout")
    ap.add_argument("--out", help="also write the results as JSON")
    args = ap.parse_args()
    from pushgrasp.client import PolicyClient

    ref, times = reference(args.policy, args.requests, args.threads)
    with tempfile.TemporaryDirectory() as tmp:
        token_file = os.path.join(tmp, "token")
        token = __import__("secrets").token_urlsafe(32)
        with open(os.open(token_file, os.O_WRONLY | os.O_CREAT, 0o600), "w") as f:
            f.write(token)
        proc, port = start_server(args.policy, args.threads, token_file, args.timeout)
        try:
            url = f"http://127.0.0.1:{port}"
            single = load(url, token, 1, args.requests, ref)  # one client: no queueing
            fault_sid = PolicyClient(url, token).new_session()
            box = {}
            side = threading.Thread(target=lambda: box.update(
                faults(port, token, fault_sid, args.timeout)))
            side.start()
            result = load(url, token, args.clients, args.requests, ref)
            side.join()
            result["faults"] = box
            result["single_client"] = single
            result["sigterm"] = sigterm_drain(proc, port, token, args.clients)
        finally:
            if proc.poll() is None:
                proc.kill()
    result.update(clients=args.clients, requests=args.requests, threads=args.threads,
                  in_process_p50_ms=float(np.median(times) * 1e3),
                  in_process_p99_ms=float(np.percentile(times, 99) * 1e3),
                  cpu=cpu_name(), cores=os.cpu_count(),
                  load_average=os.getloadavg()[0])
    result["p50_over_in_process"] = (result["p50_ms"] / result["in_process_p50_ms"]
                                     if result["p50_ms"] else None)
    single["p50_over_in_process"] = single["p50_ms"] / result["in_process_p50_ms"]
    print(f"{args.clients} clients × {args.requests} requests, policy {args.policy}, "
          f"{args.threads} torch thread(s), {os.cpu_count()} cores, load "
          f"{result['load_average']:.2f}")
    print(f"in-process projection + decide: p50 {result['in_process_p50_ms']:.1f} ms, "
          f"p99 {result['in_process_p99_ms']:.1f} ms")
    print(f"one client: round trip p50 {single['p50_ms']:.1f} ms, p99 {single['p99_ms']:.1f} "
          f"ms ({single['p50_over_in_process']:.1f}× in-process p50); lost {single['lost']}, "
          f"mismatched {single['mismatched']}")
    print(f"{args.clients} clients: round trip p50 {result['p50_ms']:.1f} ms, "
          f"p99 {result['p99_ms']:.1f} ms "
          f"({result['p50_over_in_process']:.1f}× in-process p50), "
          f"{result['throughput_per_s']:.1f} decisions/s")
    print(f"answered {result['answered']}, lost {result['lost']}, "
          f"mismatched {result['mismatched']}")
    print(f"faults: {json.dumps(result['faults'])}")
    print(f"SIGTERM under load: {json.dumps(result['sigterm'])}")
    if args.out:
        from pushgrasp.outputs import write_json

        write_json(args.out, result)
    ok = (result["lost"] == 0 and result["mismatched"] == 0
          and single["lost"] == 0 and single["mismatched"] == 0
          and result["sigterm"]["exit_code"] == 0
          and result["sigterm"]["answered_200"] == args.clients)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
