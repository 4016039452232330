"""Where episodes run: in this process, in local worker processes, or on a Ray cluster.

One interface for episode-level work. An :class:`EpisodeTask` says what every worker builds
once (an env and a policy, by registry name and keyword arguments); an executor then runs one
episode per seed on its workers and returns one :class:`Outcome` per seed, in seed order:

| executor | ``--executor`` | workers | a worker that dies |
|---|---|---|---|
| :class:`InProcessExecutor` | ``inprocess`` | this process | takes the caller with it |
| :class:`ProcessExecutor` | ``processes`` (default) | ``spawn``-ed local processes | its episode is retried on a fresh process |
| :class:`RayExecutor` | ``ray`` | Ray tasks (``RAY_ADDRESS`` / ``--ray-address``, else a local Ray instance) | Ray retries its episode (``max_retries``) |

Decisions:

* Each episode is seeded by its seed alone (``env.reset(seed)``, ``policy.reset(seed)``), and
  every worker uses one torch thread, so results are identical whatever the executor and the
  number of workers.
* A worker that *dies* (killed, ``os._exit``, out of memory) is replaced and its in-flight
  episode retried up to ``retries`` times (default 1); after that the episode is reported as
  failed (``Outcome.error``) and the run goes on with the rest. A Python exception raised
  inside an episode is deterministic for a seeded episode, so it is reported at once, not
  retried. A physics blow-up is neither: the env ends that episode normally with
  ``end_reason == "sim_error"``.
* Ray: the weights files named in the policy's keyword arguments (or the shipped defaults) are
  read once on the driver and ``ray.put`` into the object store once per run; a Ray worker
  process writes them to a private temporary folder and builds its env and policy from there
  the first time it runs an episode of the task, and keeps them for the task's next episodes
  (one task at a time per process), so cluster nodes need the package installed but not the
  driver's files. Each episode is one Ray task: a worker process that dies is Ray's to
  replace, and Ray reruns the episode up to ``retries`` times (``max_retries``); a Python
  exception is not retried (``retry_exceptions`` stays off). Ray is an optional extra
  (``pip install 'pushgrasp[ray]'``); without it ``--executor ray`` is a one-line error.
* A worker whose episode runs longer than ``episode_timeout`` seconds (default
  :data:`EPISODE_TIMEOUT_S`; a 25-block episode takes seconds) is killed and replaced, and that
  episode is reported as failed at once — a seeded episode that hung once would hang again.
  On Ray the clock starts when the episode is submitted (at most ``workers`` are in flight)
  and the task is cancelled with ``ray.cancel(force=True)``, which ends its worker process.
  The in-process executor cannot interrupt an episode; use processes when that matters.
* ``EpisodeTask.crash_seeds`` is a fault-injection hook for tests: a worker process exits
  abruptly (``os._exit(70)``) when it starts one of those seeds, once per seed if
  ``crash_dir`` is given (a marker file there records the crash), every time otherwise;
  ``hang_seeds`` make a worker sleep forever instead (to test the timeout).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from pushgrasp.config import EPISODE_TIMEOUT_S, ConfigError

EXECUTORS = ("inprocess", "processes", "ray")
RAY_EXTRA_HINT = "pip install 'pushgrasp[ray]'"
CRASH_EXIT_CODE = 70


class ExecutorError(RuntimeError):
    """The workers could not be started (or keep dying before doing any work)."""


def one_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0]}" if text else type(err).__name__


@dataclass(frozen=True)
class EpisodeTask:
    """What each worker builds once, then runs for every seed it is given."""

    policy_name: str
    policy_kwargs: dict = field(default_factory=dict)
    env_kwargs: dict = field(default_factory=dict)
    crash_seeds: tuple[int, ...] = ()
    """Fault injection for tests (see the module docstring)."""
    crash_dir: str | None = None
    hang_seeds: tuple[int, ...] = ()
    """Fault injection for tests: a worker sleeps forever on these seeds."""
    scenes: dict = field(default_factory=dict)
    """{seed: arrangement (pushgrasp.scenes format)}: those seeds place the given blocks
    instead of dropping a random pile (the challenging suite)."""

    def __post_init__(self):
        from pushgrasp.agents.registry import spec

        s = spec(self.policy_name)  # a bad option or grid fails here, not in every episode
        s.check(self.policy_kwargs)
        s.check_grid(self.env_kwargs.get("sim"))


@dataclass
class Outcome:
    """One seed's result: ``record`` (an episode.EpisodeRecord) or ``error``."""

    seed: int
    record: object | None = None
    error: str | None = None
    attempts: int = 1


# --------------------------------------------------------------------------- the worker
def weight_files(task: EpisodeTask) -> dict[str, Path]:
    """The weights files the task's policy will read (its registry spec: explicit paths, else
    the shipped defaults; missing files are left out)."""
    from pushgrasp.agents.registry import spec

    files = spec(task.policy_name).weight_files(task.policy_kwargs)
    return {k: p for k, p in files.items() if p.is_file()}


def read_weight_blobs(task: EpisodeTask) -> dict[str, tuple[str, bytes]]:
    """{kwarg: (file name, bytes)} of every weights file of the task (JSON cards included)."""
    blobs = {}
    for key, path in weight_files(task).items():
        blobs[key] = (path.name, path.read_bytes())
        card = path.with_suffix(".json")
        if card.is_file():
            blobs[key + ":card"] = (card.name, card.read_bytes())
    return blobs


def materialize_blobs(blobs: dict, folder: str) -> dict[str, str]:
    """Write blobs into folder (one subfolder per kwarg); return {kwarg: path}."""
    paths = {}
    for key, (name, data) in blobs.items():
        sub = Path(folder) / key.split(":")[0]
        sub.mkdir(parents=True, exist_ok=True)
        (sub / name).write_bytes(data)
        if ":" not in key:
            paths[key] = str(sub / name)
    return paths


class EpisodeWorker:
    """An env and a policy, built once; ``run(seed)`` plays one episode."""

    def __init__(self, task: EpisodeTask, blobs: dict | None = None, threads: int | None = 1):
        import sys

        from pushgrasp.agents import make_policy
        from pushgrasp.env import ClutterEnv

        self.task = task
        kwargs = dict(task.policy_kwargs)
        self._tmp = None
        if blobs:
            self._tmp = tempfile.TemporaryDirectory(prefix="pushgrasp-weights-")
            kwargs.update(materialize_blobs(blobs, self._tmp.name))
        self.env = ClutterEnv(**task.env_kwargs)
        self.policy = make_policy(task.policy_name, sim=self.env.sim_cfg, **kwargs)
        if threads and "torch" in sys.modules:  # policies without torch start faster
            sys.modules["torch"].set_num_threads(threads)

    def _inject_faults(self, seed: int) -> None:
        while seed in self.task.hang_seeds:
            time.sleep(60)
        if seed not in self.task.crash_seeds:
            return
        if self.task.crash_dir is not None:
            marker = Path(self.task.crash_dir) / f"crashed-{seed}"
            if marker.exists():
                return
            marker.touch()
        os._exit(CRASH_EXIT_CODE)

    def run(self, seed: int):
        from pushgrasp.env import ClutterEnv
        from pushgrasp.episode import run_episode
        from pushgrasp.scenes import episode_setup

        self._inject_faults(seed)
        scene = self.task.scenes.get(seed)
        if scene is None:
            return run_episode(self.env, self.policy, seed)
        env_kwargs, options = episode_setup(scene, self.task.env_kwargs)
        return run_episode(ClutterEnv(**env_kwargs), self.policy, seed, options=options)

    def run_safe(self, seed: int) -> tuple[str, int, object]:
        """("ok", seed, record) or ("error", seed, one-line message)."""
        try:
            return "ok", seed, self.run(seed)
        except Exception as err:  # noqa: BLE001 - reported per episode
            return "error", seed, one_line(err)


def _attempts_exhausted(seed: int, attempts: int, why: str) -> Outcome:
    return Outcome(seed, error=f"{why} ({attempts} attempt(s))", attempts=attempts)


# --------------------------------------------------------------------------- executors
class _Executor:
    """Executors are context managers; close() releases their workers (nothing by default)."""

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class InProcessExecutor(_Executor):
    """Episodes one after another in this process (no isolation: a crash ends the caller)."""

    name = "inprocess"

    def __init__(self, workers: int | None = None, retries: int = 1):
        self.workers = 1

    def run(self, task: EpisodeTask, seeds, on_done: Callable[[Outcome], None] | None = None):
        import sys

        if task.crash_seeds:
            raise ConfigError("crash injection needs worker processes (processes or ray)")
        torch = sys.modules.get("torch")
        threads = torch.get_num_threads() if torch else None
        try:
            worker = EpisodeWorker(task)
            out = []
            for s in seeds:
                status, _, payload = worker.run_safe(int(s))
                o = Outcome(int(s), record=payload) if status == "ok" else Outcome(int(s), error=payload)
                out.append(o)
                if on_done:
                    on_done(o)
            return out
        finally:
            if threads and "torch" in sys.modules:
                sys.modules["torch"].set_num_threads(threads)



def _process_main(conn, task: EpisodeTask) -> None:
    """Body of a worker process: build, say ready, then run seeds until told to stop."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    try:
        worker = EpisodeWorker(task)
    except BaseException as err:  # noqa: BLE001
        conn.send(("init_error", None, one_line(err)))
        return
    conn.send(("ready", None, None))
    while True:
        try:
            seed = conn.recv()
        except (EOFError, OSError):
            return
        if seed is None:
            return
        conn.send(worker.run_safe(seed))


class _Proc:
    def __init__(self, ctx, task):
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_process_main, args=(child, task), daemon=True)
        self.proc.start()
        child.close()
        self.ready = False
        self.seed: int | None = None
        self.started = 0.0
        """time.monotonic() when the in-flight seed was sent."""
        self.timed_out = False


class ProcessExecutor(_Executor):
    """Local worker processes (``spawn``), each building env + policy once.

    A worker that dies is replaced; its episode is retried up to ``retries`` times. A worker
    whose episode outlasts ``episode_timeout`` seconds (None: no limit) is killed and its
    episode reported as failed.
    """

    name = "processes"

    def __init__(self, workers: int | None = None, retries: int = 1,
                 episode_timeout: float | None = EPISODE_TIMEOUT_S):
        if workers is not None and workers <= 0:
            raise ConfigError(f"workers must be positive, got {workers}")
        if episode_timeout is not None and episode_timeout <= 0:
            raise ConfigError(f"episode timeout must be positive, got {episode_timeout}")
        self.workers = workers or os.cpu_count() or 1
        self.retries = int(retries)
        self.episode_timeout = episode_timeout

    def run(self, task: EpisodeTask, seeds, on_done: Callable[[Outcome], None] | None = None):
        import multiprocessing as mp
        from multiprocessing.connection import wait

        seeds = [int(s) for s in seeds]
        if not seeds:
            return []
        ctx = mp.get_context("spawn")
        n = min(self.workers, len(seeds))
        queue = deque(seeds)
        attempts: dict[int, int] = {}
        results: dict[int, Outcome] = {}
        procs: list[_Proc] = []
        startup_deaths = 0

        def finish(o: Outcome) -> None:
            results[o.seed] = o
            if on_done:
                on_done(o)

        try:
            procs = [_Proc(ctx, task) for _ in range(n)]
            while len(results) < len(seeds):
                for p in procs:
                    if p.ready and p.seed is None and queue:
                        p.seed = queue.popleft()
                        p.started = time.monotonic()
                        attempts[p.seed] = attempts.get(p.seed, 0) + 1
                        try:
                            p.conn.send(p.seed)
                        except OSError:  # it just died: its sentinel says so below, and the
                            pass         # seed is retried like any other in-flight episode
                waitables = [p.conn for p in procs] + [p.proc.sentinel for p in procs]
                ready = set(wait(waitables, timeout=self._wait_s(procs)))
                self._kill_overdue(procs)
                for p in list(procs):
                    if p.conn not in ready and p.proc.sentinel not in ready:
                        continue
                    dead = False
                    while True:
                        try:
                            if not p.conn.poll():
                                break
                            kind, seed, payload = p.conn.recv()
                        except (EOFError, OSError):
                            dead = True
                            break
                        if kind == "ready":
                            p.ready = True
                        elif kind == "init_error":
                            raise ExecutorError(f"worker start-up failed: {payload}")
                        else:
                            p.seed = None
                            finish(Outcome(seed, record=payload, attempts=attempts[seed])
                                   if kind == "ok" else
                                   Outcome(seed, error=payload, attempts=attempts[seed]))
                    if dead or not p.proc.is_alive():
                        p.proc.join(5)
                        code = p.proc.exitcode
                        procs.remove(p)
                        p.conn.close()
                        s = p.seed
                        if s is not None and p.timed_out:
                            finish(_attempts_exhausted(s, attempts[s], f"episode timed out "
                                                       f"after {self.episode_timeout:g} s"))
                        elif s is None:
                            startup_deaths += 1
                            if startup_deaths > 2 * n + len(seeds):
                                raise ExecutorError(f"worker processes keep dying at start-up "
                                                    f"(last exit code {code})")
                        elif attempts[s] <= self.retries:
                            queue.appendleft(s)
                        else:
                            finish(_attempts_exhausted(s, attempts[s], f"worker process died "
                                                       f"(exit code {code})"))
                        pending = len(queue) + sum(q.seed is not None for q in procs)
                        if pending > len(procs):
                            procs.append(_Proc(ctx, task))
        finally:
            for p in procs:
                try:
                    p.conn.send(None)
                except (OSError, ValueError):
                    pass
            for p in procs:
                p.proc.join(2)
                if p.proc.is_alive():
                    p.proc.terminate()
                    p.proc.join(2)
        return [results[s] for s in seeds]

    def _wait_s(self, procs: list[_Proc]) -> float | None:
        """Seconds until the earliest in-flight episode is overdue (None: wait for events)."""
        started = [p.started for p in procs if p.seed is not None and not p.timed_out]
        if self.episode_timeout is None or not started:
            return None
        return max(0.0, min(started) + self.episode_timeout - time.monotonic())

    def _kill_overdue(self, procs: list[_Proc]) -> None:
        """Kill workers whose episode outlasted the limit; their sentinels then report them."""
        if self.episode_timeout is None:
            return
        now = time.monotonic()
        for p in procs:
            if p.seed is not None and not p.timed_out and now - p.started > self.episode_timeout:
                p.timed_out = True
                p.proc.kill()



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
            raise ConfigError(f"--executor ray needs Ray, an optional extra: {RAY_EXTRA_HINT}") from None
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


def make_executor(name: str | None, workers: int | None = None, retries: int = 1,
                  ray_address: str | None = None,
                  episode_timeout: float | None = EPISODE_TIMEOUT_S):
    """Executor by name; None picks ``processes``, or ``inprocess`` for a single worker.
    episode_timeout applies to ``processes`` and ``ray`` (see the module docstring)."""
    if name is None:
        name = "inprocess" if workers == 1 else "processes"
    if name not in EXECUTORS:
        raise ConfigError(f"unknown executor {name!r}; choose from {', '.join(EXECUTORS)}")
    if ray_address and name != "ray":
        raise ConfigError("--ray-address needs --executor ray")
    if name == "inprocess":
        return InProcessExecutor(workers, retries)
    if name == "processes":
        return ProcessExecutor(workers, retries, episode_timeout)
    return RayExecutor(workers, retries, address=ray_address, episode_timeout=episode_timeout)
