"""Where episodes run: in this process, in local worker processes, or on a Ray cluster.

One interface for episode-level work. An :class:`EpisodeTask` says what every worker builds
once (an env and a policy, by registry name and keyword arguments); an executor then runs one
episode per seed on its workers and returns one :class:`Outcome` per seed, in seed order:

* :class:`InProcessExecutor` — ``--executor``: ``inprocess``; workers: this process; a worker that
  dies: takes the caller with it
* :class:`ProcessExecutor` — ``--executor``: ``processes`` (default); workers: ``spawn``-ed local
  processes; a worker that dies: its episode is retried on a fresh process
* :class:`RayExecutor` — ``--executor``: ``ray``; workers: Ray tasks (``RAY_ADDRESS`` /
  ``--ray-address``, else a local Ray instance); a worker that dies: Ray retries its episode
  (``max_retries``)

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

from pushgrasp.config import EPISODE_TIMEOUT_S, ConfigError
from pushgrasp.executors.local import InProcessExecutor, ProcessExecutor
from pushgrasp.executors.ray_cluster import RayExecutor
from pushgrasp.executors.task import (
    CRASH_EXIT_CODE,
    EXECUTORS,
    RAY_EXTRA_HINT,
    EpisodeTask,
    EpisodeWorker,
    ExecutorError,
    Outcome,
    materialize_blobs,
    one_line,
    read_weight_blobs,
    weight_files,
)

__all__ = ["CRASH_EXIT_CODE", "EXECUTORS", "RAY_EXTRA_HINT", "EpisodeTask", "EpisodeWorker",
           "ExecutorError", "InProcessExecutor", "Outcome", "ProcessExecutor", "RayExecutor",
           "make_executor", "materialize_blobs", "one_line", "read_weight_blobs", "weight_files"]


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
