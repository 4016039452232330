"""A Python client of `pushgrasp serve` with the Policy API's decide and report (stdlib only).

    client = PolicyClient("http://127.0.0.1:8765", token=open(token_path).read().strip())
    client.new_session()
    decision = client.decide(depth=depth, intrinsics=k, pose=camera_to_world)  # or heightmap=
    ... the robot executes decision.grasp or decision.push ...
    client.report(success=True)
    client.close()

``decide`` returns the same `pushgrasp.robot.Decision` as `load_policy(...).decide`; the whole
decision JSON (with ``policy``, ``workspace`` and ``seen_fraction``, as `pushgrasp act` prints
it) is kept in ``last_json``. A 4xx or 5xx answer raises `ServerError` with the server's
one-line reason. One client holds one keep-alive connection: use one per thread.
"""

from __future__ import annotations

import http.client
import json
from urllib.parse import urlsplit

import numpy as np

from pushgrasp.robot import Decision


class ServerError(RuntimeError):
    """The server refused a request: status and its one-line reason."""

    def __init__(self, status: int, message: str):
        super().__init__(f"{status}: {message}")
        self.status, self.message = status, message


def _intrinsics_json(k) -> dict:
    if isinstance(k, dict):
        return k
    return {f: getattr(k, f) for f in ("fx", "fy", "cx", "cy", "width", "height")}


class PolicyClient:
    def __init__(self, url: str, token: str, timeout: float = 30.0):
        parts = urlsplit(url)
        if parts.scheme not in ("http", "https") or not parts.hostname:
            raise ValueError(f"url must be http://HOST:PORT, got {url!r}")
        self.scheme, self.host = parts.scheme, parts.hostname
        self.port = parts.port or (443 if parts.scheme == "https" else 80)
        self.token, self.timeout = token, timeout
        self.session: str | None = None
        self.last_json: dict | None = None
        self._conn = None

    # ------------------------------------------------------------------ transport
    def _connection(self):
        if self._conn is None:
            cls = (http.client.HTTPSConnection if self.scheme == "https"
                   else http.client.HTTPConnection)
            self._conn = cls(self.host, self.port, timeout=self.timeout)
        return self._conn

    def request(self, method: str, path: str, body: dict | None = None) -> dict:
        """One request; the answer's JSON, or ServerError. Retries once on a dropped
        keep-alive connection before anything was answered."""
        data = None if body is None else json.dumps(body, allow_nan=False).encode()
        headers = {"Authorization": f"Bearer {self.token}"}
        if data is not None:
            headers["Content-Type"] = "application/json"
        for attempt in (0, 1):
            conn = self._connection()
            try:
                conn.request(method, path, body=data, headers=headers)
                response = conn.getresponse()
                raw = response.read()
                break
            except (http.client.RemoteDisconnected, ConnectionResetError, BrokenPipeError):
                self._drop()
                if attempt:
                    raise
        if response.getheader("Connection", "").lower() == "close":
            self._drop()
        try:
            out = json.loads(raw) if raw else {}
        except ValueError:
            out = {"error": raw[:200].decode("utf-8", "replace")}
        if response.status >= 400:
            raise ServerError(response.status, out.get("error", str(out)))
        return out

    def _drop(self) -> None:
        if self._conn is not None:
            self._conn.close()
        self._conn = None

    def close(self) -> None:
        """Close the session (if any) and the connection."""
        try:
            if self.session is not None:
                self.request("DELETE", f"/v1/sessions/{self.session}")
        finally:
            self.session = None
            self._drop()

    # ------------------------------------------------------------------ the Policy API
    def new_session(self) -> str:
        """A new session (its own failed-grasp memory) used by the next decide / report."""
        self.session = self.request("POST", "/v1/sessions")["session"]
        return self.session

    def decide(self, heightmap=None, *, depth=None, intrinsics=None, pose=None) -> Decision:
        """The next action for a heightmap (metres, 100 × 100), or for a depth image (uint16
        millimetres or float metres) with its intrinsics (Intrinsics or K.json's dict) and
        camera_to_world pose (4 × 4)."""
        from pushgrasp.server import encode_array

        if self.session is None:
            self.new_session()
        if (heightmap is None) == (depth is None):
            raise ValueError("give heightmap, or depth with intrinsics and pose")
        if heightmap is not None:
            body = {"heightmap": encode_array(np.asarray(heightmap, dtype=np.float32))}
        else:
            if intrinsics is None or pose is None:
                raise ValueError("depth needs intrinsics and pose")
            body = {"depth": encode_array(np.asarray(depth)),
                    "intrinsics": _intrinsics_json(intrinsics),
                    "camera_to_world": np.asarray(pose, dtype=float).tolist()}
        out = self.request("POST", f"/v1/sessions/{self.session}/act", body)
        self.last_json = out
        return decision_from_json(out)

    def report(self, success: bool) -> None:
        """Whether the grasp last decided succeeded (ignored after a push)."""
        if self.session is None:
            raise ValueError("report before any decide: no session")
        self.request("POST", f"/v1/sessions/{self.session}/report", {"success": bool(success)})

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def decision_from_json(data: dict) -> Decision:
    """The Decision a decision JSON (`pushgrasp act`'s, the server's) describes."""
    return Decision(data["primitive"], tuple(int(p) for p in data["pixel"]), data["q"],
                    data["threshold"], grasp=data.get("grasp"), push=data.get("push"))


__all__ = ["PolicyClient", "ServerError", "decision_from_json"]
