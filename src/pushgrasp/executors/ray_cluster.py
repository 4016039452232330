"""The Ray executor: one Ray task per episode on a cluster (or a local Ray instance), with
Ray's own retries for workers that die and a per-episode timeout."""

from __future__ import annotations

import hashlib
import os
import time
from collections import deque
from collections.abc import Callable

from pushgrasp.config import EPISODE_TIMEOUT_S, ConfigError
from pushgrasp.executors.task import (
    RAY_EXTRA_HINT,
    EpisodeTask,
    EpisodeWorker,
    ExecutorError,
    Outcome,
    _attempts_exhausted,
    _Executor,
    one_line,
    read_weight_blobs,
)


def _check_reachable(address: str, timeout: float = 5.0) -> None:
    """Fail fast (Ray itself retries for minutes) when host:port of address does not answer."""
    import socket

    hostport = address.split("://", 1)[-1]
    host, sep, port = hostport.rpartition(":")
    if address == "auto" or not sep or not port.isdigit():
        return
    try:
        socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout).close()
    except OSError as err:
        raise ConnectionError(f"nothing answers at {hostport} ({err.strerror or err})") from None


_RAY_WORKERS: dict[str, EpisodeWorker] = {}
"""In a Ray worker process: the EpisodeWorker of the task it last ran (one at a time)."""


def _ray_episode(task: EpisodeTask, key: str, blobs_box: list, seed: int) -> tuple:
    """Body of one Ray task: build (or reuse) this process's EpisodeWorker for `task`, play
    `seed`. blobs_box is [ObjectRef of the weight blobs], boxed so that Ray fetches the bytes
    only when the worker is built. ("init_error", seed, message) if building fails."""
    import ray

    worker = _RAY_WORKERS.get(key)
    if worker is None:
        _RAY_WORKERS.clear()
        try:
            worker = EpisodeWorker(task, ray.get(blobs_box[0]))
        except Exception as err:  # noqa: BLE001 - reported once by the driver
            return "init_error", seed, one_line(err)
        _RAY_WORKERS[key] = worker
    return worker.run_safe(seed)


class RayExecutor(_Executor):
    """One Ray task (one CPU) per episode, at most ``workers`` in flight, on the cluster at
    ``address`` / ``RAY_ADDRESS``, else on a local Ray instance started here (and stopped by
    :meth:`close`). Ray retries an episode whose worker died (``max_retries=retries``); one
    that outlasts ``episode_timeout`` is cancelled and reported."""

    name = "ray"

    def __init__(self, workers: int | None = None, retries: int = 1, address: str | None = None,
                 episode_timeout: float | None = EPISODE_TIMEOUT_S):
        try:
            import ray
        except ImportError:
            raise ConfigError(f"--executor ray needs Ray, an optional extra: "
                              f"{RAY_EXTRA_HINT}") from None
        if workers is not None and workers <= 0:
            raise ConfigError(f"workers must be positive, got {workers}")
        if episode_timeout is not None and episode_timeout <= 0:
            raise ConfigError(f"episode timeout must be positive, got {episode_timeout}")
        if retries < 0:
            raise ConfigError(f"retries must be 0 or more, got {retries}")
        import logging

        self.ray = ray
        self.retries = int(retries)
        self.episode_timeout = episode_timeout
        self.address = address or os.environ.get("RAY_ADDRESS") or None
        self._started = False
        if not ray.is_initialized():
            opts = dict(include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR,
                        configure_logging=True)
            try:
                if self.address:
                    _check_reachable(self.address)
                    ray.init(address=self.address, **opts)
                else:
                    ray.init(address="local", num_cpus=workers or os.cpu_count() or 1, **opts)
                    self._started = True
            except Exception as err:  # ConnectionError, RuntimeError, ValueError ...
                where = f"at {self.address!r}" if self.address else "locally"
                raise ConfigError(f"cannot start or join Ray {where}: {one_line(err)}") from None
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.workers = max(1, workers or cpus)
        self._remote = ray.remote(num_cpus=1)(_ray_episode)

    def run(self, task: EpisodeTask, seeds, on_done: Callable[[Outcome], None] | None = None):
        ray = self.ray
        from ray import exceptions as rx

        died_types = tuple(getattr(rx, n) for n in ("WorkerCrashedError", "OutOfMemoryError",
                                                    "NodeDiedError") if hasattr(rx, n))
        seeds = [int(s) for s in seeds]
        if not seeds:
            return []
        blobs = read_weight_blobs(task)
        digest = {k: hashlib.sha256(b).hexdigest()[:12] for k, (_, b) in blobs.items()}
        self.last_blobs = digest  # for tests and logs: what went into the object store
        blobs_box = [ray.put(blobs)]  # once per run; every worker reads the same object
        task_ref = ray.put(task)  # (scenes can be large) once per run too
        key = hashlib.sha256(repr((task, sorted(digest.items()))).encode()).hexdigest()
        remote = self._remote.options(max_retries=self.retries, retry_exceptions=False)
        queue = deque(seeds)
        results: dict[int, Outcome] = {}
        pending: dict = {}  # ObjectRef → (seed, time.monotonic() at submission)
        died = f"Ray worker died ({1 + self.retries} attempt(s))"

        def finish(o: Outcome) -> None:
            results[o.seed] = o
            if on_done:
                on_done(o)

        try:
            while queue or pending:
                while queue and len(pending) < self.workers:
                    s = queue.popleft()
                    pending[remote.remote(task_ref, key, blobs_box, s)] = (s, time.monotonic())
                done, _ = ray.wait(list(pending), num_returns=1, timeout=self._wait_s(pending))
                if not done:
                    self._cancel_overdue(pending, finish)
                    continue
                s, _ = pending.pop(done[0])
                try:
                    kind, _, payload = ray.get(done[0])
                except died_types:  # on every attempt Ray made
                    finish(Outcome(s, error=died, attempts=1 + self.retries))
                    continue
                except rx.RayError as err:  # anything else Ray reports: this episode only
                    finish(Outcome(s, error=one_line(err)))
                    continue
                if kind == "init_error":
                    raise ExecutorError(f"Ray worker start-up failed: {payload}")
                finish(Outcome(s, record=payload) if kind == "ok" else Outcome(s, error=payload))
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
        return [results[s] for s in seeds]

    def _wait_s(self, pending: dict) -> float | None:
        """Seconds until the earliest in-flight episode is overdue (None: no limit)."""
        if self.episode_timeout is None or not pending:
            return None
        first = min(t for _, t in pending.values())
        return max(0.0, first + self.episode_timeout - time.monotonic())

    def _cancel_overdue(self, pending: dict, finish) -> None:
        """Cancel (ending their worker processes) and report the episodes past the limit."""
        now = time.monotonic()
        for ref, (s, t) in list(pending.items()):
            if now - t >= self.episode_timeout:
                self.ray.cancel(ref, force=True)
                del pending[ref]
                finish(_attempts_exhausted(s, 1, f"episode timed out after "
                                           f"{self.episode_timeout:g} s"))

    def close(self) -> None:
        if self.ray.is_initialized() and self._started:
            self.ray.shutdown()
        self._started = False
