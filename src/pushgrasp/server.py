"""The policy over HTTP: `pushgrasp serve` (docs/serve.md holds the wire protocol).

One loaded policy, many sessions: each session (a robot, an episode) is a copy of the loaded
RobotPolicy that shares its networks but has its own failed-grasp memory, push memory and random
state, so one robot's failures never steer another's grasps. Decisions run one at a time on one
thread (`--threads` torch threads); projections of depth images run beside them.

Every request but ``GET /healthz`` needs ``Authorization: Bearer <token>`` (compared with
hmac.compare_digest). Bodies are read with a size limit (413) and a deadline (408) before any
work; bad input gets a 4xx answer whose ``error`` is the one line ``pushgrasp act`` would print,
and the server goes on answering.
"""

import asyncio
import base64
import copy
import hmac
import json
import math
import re
import threading
import time
import uuid
from collections import defaultdict

import numpy as np

from pushgrasp.robot import RobotPolicy

DEFAULT_MAX_BODY = 8 * 1024 * 1024
"""Bytes: a 640 × 480 float32 depth image is 1.2 MB, 1.6 MB in base64; 1920 × 1080 is 11 MB."""
DEFAULT_TIMEOUT = 10.0
"""Seconds a client has to send a request's whole body (and the keep-alive idle limit)."""
MAX_SESSIONS = 1024
"""Open sessions at most (429 past it): each holds a policy copy without its networks."""
MAX_SIDE = 8192
"""Largest side of an array accepted, in elements."""
DTYPES = {"uint16": np.dtype("<u2"), "float32": np.dtype("<f4"), "float64": np.dtype("<f8")}
"""Array dtypes of the wire format, little-endian; depth in uint16 is millimetres (as the
16-bit PNGs of `pushgrasp act`), in floats metres; heightmaps are floats (metres)."""
LATENCY_BUCKETS_MS = (1, 2.5, 5, 10, 25, 50, 100, 250, 500, 1000, 2500, 5000, 10000)
"""The latency histogram's upper bounds in milliseconds (exported in seconds)."""
LATENCY_BUCKETS = tuple(ms / 1000 for ms in LATENCY_BUCKETS_MS)


class BadRequest(Exception):
    """A 4xx answer: status and the one-line reason."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status
        self.message = " ".join(str(message).split())


def session_copy(template: RobotPolicy) -> RobotPolicy:
    """A fresh RobotPolicy like `template` that shares its torch modules (the networks) and
    copies everything else (memories, random state, caches)."""
    import torch

    memo: dict = {}
    seen: set = set()

    def share(obj, depth=0):
        if id(obj) in seen or depth > 12:
            return
        seen.add(id(obj))
        if isinstance(obj, (torch.nn.Module, torch.Tensor)):
            memo[id(obj)] = obj
            return
        if isinstance(obj, dict):
            children = obj.values()
        elif isinstance(obj, (list, tuple, set)):
            children = obj
        elif hasattr(obj, "__dict__") and not isinstance(obj, type):
            children = vars(obj).values()
        else:
            return
        for child in children:
            share(child, depth + 1)

    share(template)
    return copy.deepcopy(template, memo)


# --------------------------------------------------------------------------- wire format
def decode_array(obj, what: str) -> np.ndarray:
    """{"dtype", "shape", "data": base64 of the little-endian bytes, C order} → 2-D array."""
    if not isinstance(obj, dict):
        raise BadRequest(400, f"{what} must be an object with dtype, shape and data")
    for key in ("dtype", "shape", "data"):
        if key not in obj:
            raise BadRequest(400, f"{what}: missing field {key!r}")
    dtype = DTYPES.get(obj["dtype"]) if isinstance(obj["dtype"], str) else None
    if dtype is None:
        raise BadRequest(400, f"{what}: dtype must be one of {', '.join(DTYPES)}, got "
                              f"{str(obj['dtype'])[:40]!r}")
    shape = obj["shape"]
    if (not isinstance(shape, list) or len(shape) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) for v in shape)
            or not all(0 < v <= MAX_SIDE for v in shape)):
        raise BadRequest(400, f"{what}: shape must be [rows, cols] of integers in "
                              f"[1, {MAX_SIDE}], got {str(shape)[:60]}")
    if not isinstance(obj["data"], str):
        raise BadRequest(400, f"{what}: data must be a base64 string")
    try:
        raw = base64.b64decode(obj["data"], validate=True)
    except (ValueError, TypeError):
        raise BadRequest(400, f"{what}: data is not valid base64 (truncated?)") from None
    expected = shape[0] * shape[1] * dtype.itemsize
    if len(raw) != expected:
        raise BadRequest(400, f"{what}: data holds {len(raw)} bytes but {shape[0]} × {shape[1]} "
                              f"{obj['dtype']} needs {expected} (truncated?)")
    a = np.frombuffer(raw, dtype=dtype).reshape(shape).astype(dtype.newbyteorder("="))
    if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
        raise BadRequest(400, f"{what} contains NaN or inf")
    return a


def encode_array(a: np.ndarray) -> dict:
    """The wire form of a 2-D array (uint16 stays uint16; other numbers go as float32, or
    float64 when given float64)."""
    a = np.asarray(a)
    if a.dtype == np.uint16:
        name = "uint16"
    elif a.dtype == np.float64:
        name = "float64"
    else:
        name = "float32"
    data = np.ascontiguousarray(a, dtype=DTYPES[name])
    return {"dtype": name, "shape": [int(s) for s in data.shape],
            "data": base64.b64encode(data.tobytes()).decode("ascii")}


def _no_constants(name):
    raise ValueError(f"non-finite number {name} in JSON")


def parse_json(body: bytes) -> dict:
    try:
        data = json.loads(body, parse_constant=_no_constants)
    except (ValueError, UnicodeDecodeError) as err:
        raise BadRequest(400, f"request body is not valid JSON: {err}") from None
    if not isinstance(data, dict):
        raise BadRequest(400, "request body must be a JSON object")
    return data


# --------------------------------------------------------------------------- metrics
class Metrics:
    """Request counters by endpoint and status and a latency histogram, in Prometheus text."""

    def __init__(self):
        self.lock = threading.Lock()
        self.counts: dict = defaultdict(int)
        self.buckets: dict = defaultdict(lambda: [0] * len(LATENCY_BUCKETS))
        self.sums: dict = defaultdict(float)
        self.totals: dict = defaultdict(int)
        self.sessions = 0

    def observe(self, method: str, endpoint: str, status: int, seconds: float) -> None:
        with self.lock:
            self.counts[(method, endpoint, status)] += 1
            key = (method, endpoint)
            b = self.buckets[key]
            for i, edge in enumerate(LATENCY_BUCKETS):
                if seconds <= edge:
                    b[i] += 1
            self.sums[key] += seconds
            self.totals[key] += 1

    def text(self) -> str:
        out = ["# HELP pushgrasp_requests_total Requests answered, by endpoint and status.",
               "# TYPE pushgrasp_requests_total counter"]
        with self.lock:
            for (m, e, s), n in sorted(self.counts.items()):
                out.append(f'pushgrasp_requests_total{{method="{m}",endpoint="{e}",'
                           f'status="{s}"}} {n}')
            out += ["# HELP pushgrasp_request_seconds Time from request to response.",
                    "# TYPE pushgrasp_request_seconds histogram"]
            for (m, e), b in sorted(self.buckets.items()):
                lab = f'method="{m}",endpoint="{e}"'
                for edge, n in zip(LATENCY_BUCKETS, b):
                    out.append(f'pushgrasp_request_seconds_bucket{{{lab},le="{edge:g}"}} {n}')
                total = self.totals[(m, e)]
                out.append(f'pushgrasp_request_seconds_bucket{{{lab},le="+Inf"}} {total}')
                out.append(f"pushgrasp_request_seconds_sum{{{lab}}} {self.sums[(m, e)]:.6f}")
                out.append(f"pushgrasp_request_seconds_count{{{lab}}} {total}")
            out += ["# HELP pushgrasp_sessions Open sessions.", "# TYPE pushgrasp_sessions gauge",
                    f"pushgrasp_sessions {self.sessions}"]
        return "\n".join(out) + "\n"


_ENDPOINTS = (
    (re.compile(r"^/v1/sessions/[^/]+/act$"), "/v1/sessions/{id}/act"),
    (re.compile(r"^/v1/sessions/[^/]+/report$"), "/v1/sessions/{id}/report"),
    (re.compile(r"^/v1/sessions/[^/]+$"), "/v1/sessions/{id}"),
)
_FIXED = {"/healthz", "/readyz", "/metrics", "/v1/sessions"}
_METHODS = {"GET", "POST", "DELETE", "PUT", "PATCH", "HEAD", "OPTIONS"}


def endpoint_label(path: str) -> str:
    """The route a path belongs to (session ids folded), "other" for unknown paths."""
    if path in _FIXED:
        return path
    for pattern, label in _ENDPOINTS:
        if pattern.match(path):
            return label
    return "other"


# --------------------------------------------------------------------------- the service
class PolicyService:
    """The loaded policy, its sessions and what `act` adds to a decision."""

    def __init__(self, template: RobotPolicy, policy_name: str, max_sessions: int = MAX_SESSIONS,
                 threads: int | None = None):
        from concurrent.futures import ThreadPoolExecutor

        import torch

        self.template = template
        self.policy_name = policy_name
        self.workspace = template.workspace
        self.max_sessions = int(max_sessions)
        self.sessions: dict[str, RobotPolicy] = {}
        self.lock = threading.Lock()  # sessions dict
        # One decision at a time, on one thread set to `threads` torch threads (OpenMP's
        # count can be per calling thread); projections run beside it in the threadpool.
        self.threads = int(threads or torch.get_num_threads())
        self.decider = ThreadPoolExecutor(1, thread_name_prefix="pushgrasp-decide",
                                          initializer=torch.set_num_threads,
                                          initargs=(self.threads,))

    def new_session(self) -> str:
        policy = session_copy(self.template)
        with self.lock:
            if len(self.sessions) >= self.max_sessions:
                raise BadRequest(429, f"too many open sessions ({self.max_sessions}); "
                                      f"DELETE finished ones")
            sid = uuid.uuid4().hex
            self.sessions[sid] = policy
        return sid

    def get(self, sid: str) -> RobotPolicy:
        with self.lock:
            policy = self.sessions.get(sid)
        if policy is None:
            raise BadRequest(404, f"unknown session {sid[:64]!r}")
        return policy

    def close(self, sid: str) -> None:
        with self.lock:
            if self.sessions.pop(sid, None) is None:
                raise BadRequest(404, f"unknown session {sid[:64]!r}")

    def act(self, sid: str, data: dict) -> dict:
        """The decision JSON `pushgrasp act` prints, for a depth request or a heightmap one."""
        from pushgrasp.outputs import strict
        from pushgrasp.perception import heightmap_from_depth, parse_intrinsics, parse_pose

        policy = self.get(sid)
        try:
            if "heightmap" in data:
                if "depth" in data:
                    raise BadRequest(400, "give either depth (with intrinsics and "
                                          "camera_to_world) or heightmap, not both")
                hm, seen = decode_array(data["heightmap"], "heightmap"), None
            elif "depth" in data:
                depth = decode_array(data["depth"], "depth")
                intrinsics = parse_intrinsics(data.get("intrinsics"), "intrinsics")
                pose = parse_pose(data, "camera pose")
                if depth.dtype == np.uint16:
                    depth = depth.astype(np.float64) / 1000.0
                projection = heightmap_from_depth(depth, intrinsics, pose, self.workspace)
                hm, seen = projection.heightmap, float(projection.seen.mean())
            else:
                raise BadRequest(400, "the request needs depth (with intrinsics and "
                                      "camera_to_world) or heightmap")
            decision = self.decider.submit(policy.decide, hm).result()
        except ValueError as err:
            raise BadRequest(400, str(err) or type(err).__name__) from None
        out = {**decision.to_json(), "policy": self.policy_name,
               "workspace": list(self.workspace)}
        if seen is not None:
            out["seen_fraction"] = seen
        return strict(out)

    def report(self, sid: str, data: dict) -> None:
        policy = self.get(sid)
        success = data.get("success")
        if not isinstance(success, bool):
            raise BadRequest(400, "report needs {\"success\": true|false}")
        self.decider.submit(policy.report, success).result()


def _token_ok(header: str | None, token: str) -> bool:
    if not header or not header.startswith("Bearer "):
        return False
    return hmac.compare_digest(header[7:].strip().encode(), token.encode())


async def read_body(receive, max_body: int, timeout: float, content_length) -> bytes:
    """The whole body, or BadRequest 413 (over max_body) / 408 (not sent within timeout)."""
    if content_length is not None and content_length > max_body:
        raise BadRequest(413, f"request body of {content_length} bytes is over the limit of "
                              f"{max_body} bytes")
    chunks, size = [], 0
    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        try:
            message = await asyncio.wait_for(receive(), timeout=max(left, 0.001))
        except asyncio.TimeoutError:
            raise BadRequest(408, f"request body not received within {timeout:g} s") from None
        if message["type"] == "http.disconnect":
            raise BadRequest(400, "client disconnected before sending the whole body")
        chunk = message.get("body", b"")
        size += len(chunk)
        if size > max_body:
            raise BadRequest(413, f"request body is over the limit of {max_body} bytes")
        chunks.append(chunk)
        if not message.get("more_body", False):
            return b"".join(chunks)


def _error(status: int, message: str):
    from fastapi.responses import JSONResponse

    headers = {"WWW-Authenticate": "Bearer"} if status == 401 else None
    return JSONResponse({"error": message}, status_code=status, headers=headers)


def build_app(service: PolicyService, token: str, max_body: int = DEFAULT_MAX_BODY,
              timeout: float = DEFAULT_TIMEOUT) -> "Guard":
    """The ASGI application: FastAPI routes behind a guard that authenticates, limits and
    reads the body, and counts every answer (metrics)."""
    from fastapi import FastAPI

    app = FastAPI(title="pushgrasp policy server", docs_url=None, redoc_url=None,
                  openapi_url=None)
    guard = Guard(app, token, max_body, timeout)
    _add_routes(app, service, guard)
    return guard


def _add_routes(app, service: PolicyService, guard: "Guard") -> None:
    from fastapi import Request
    from fastapi.responses import JSONResponse, PlainTextResponse
    from starlette.concurrency import run_in_threadpool

    @app.get("/healthz")
    async def healthz():
        return {"status": "ok"}

    @app.get("/readyz")
    async def readyz():
        if not guard.state["ready"]:
            return _error(503, "shutting down")
        return {"status": "ready", "policy": service.policy_name,
                "sessions": len(service.sessions)}

    @app.get("/metrics")
    async def metrics_text():
        guard.metrics.sessions = len(service.sessions)
        return PlainTextResponse(guard.metrics.text(), media_type="text/plain; version=0.0.4")

    @app.post("/v1/sessions")
    async def new_session():
        sid = await run_in_threadpool(service.new_session)
        return JSONResponse({"session": sid}, status_code=201)

    @app.post("/v1/sessions/{sid}/act")
    async def act(sid: str, request: Request):
        data = parse_json(await request.body())
        return await run_in_threadpool(service.act, sid, data)

    @app.post("/v1/sessions/{sid}/report")
    async def report(sid: str, request: Request):
        data = parse_json(await request.body())
        await run_in_threadpool(service.report, sid, data)
        return {"ok": True}

    @app.delete("/v1/sessions/{sid}")
    async def close(sid: str):
        service.close(sid)
        return {"ok": True}

    @app.exception_handler(BadRequest)
    async def bad_request(request, err: BadRequest):
        return _error(err.status, err.message)

    @app.exception_handler(404)
    async def not_found(request, err):
        return _error(404, f"no endpoint {request.method} {request.url.path[:80]}")

    @app.exception_handler(Exception)
    async def internal(request, err):  # a bug, not bad input: logged by uvicorn, answered 500
        return _error(500, f"internal error ({type(err).__name__}); the server goes on")

    @app.exception_handler(405)
    async def not_allowed(request, err):
        return _error(405, f"{request.method} is not allowed on {request.url.path[:80]}")


class Guard:
    """ASGI wrapper of the FastAPI app: checks the bearer token (all but /healthz), reads the
    whole body under max_body and the deadline before the app runs, and counts every answer."""

    def __init__(self, app, token: str, max_body: int, timeout: float):
        self.app, self.token, self.max_body, self.timeout = app, token, max_body, timeout
        self.metrics = Metrics()
        self.state = {"ready": True}

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        start = time.perf_counter()
        status_box = [500]

        async def counting_send(message):
            if message["type"] == "http.response.start":
                status_box[0] = message["status"]
            await send(message)

        try:
            body, response = await self._check(scope, receive)
            if response is not None:
                return await response(scope, receive, counting_send)

            async def replay():
                nonlocal body
                if body is None:
                    return await receive()  # after the body: wait for a disconnect
                chunk, body = body, None
                return {"type": "http.request", "body": chunk, "more_body": False}

            await self.app(scope, replay, counting_send)
        finally:
            method = scope.get("method", "")
            self.metrics.observe(method if method in _METHODS else "other",
                                 endpoint_label(scope.get("path", "")), status_box[0],
                                 time.perf_counter() - start)

    async def _check(self, scope, receive):
        """(body, None), or (None, the refusal)."""
        headers = {k.decode("latin-1").lower(): v.decode("latin-1")
                   for k, v in scope.get("headers", [])}
        if scope.get("path") != "/healthz" and not _token_ok(headers.get("authorization"),
                                                              self.token):
            return None, _error(401, "missing or wrong bearer token (Authorization: Bearer "
                                     "<token>)")
        length = headers.get("content-length")
        try:
            length = int(length) if length is not None else None
        except ValueError:
            return None, _error(400, "Content-Length is not a number")
        try:
            return await read_body(receive, self.max_body, self.timeout, length), None
        except BadRequest as err:
            return None, _error(err.status, err.message)


def is_loopback(host: str) -> bool:
    import ipaddress

    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def finite_positive(value, flag: str) -> float:
    from pushgrasp.config import ConfigError

    if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ConfigError(f"{flag} must be a finite positive number, got {value}")
    return float(value)


__all__ = ["BadRequest", "Guard", "PolicyService", "build_app", "decode_array", "encode_array",
           "session_copy"]
