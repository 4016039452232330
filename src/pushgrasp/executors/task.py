"""What every executor runs: the task a worker builds once, its outcome per seed, the worker
itself, and the weights files shipped to workers that do not share this machine's disk."""

from __future__ import annotations

import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

EXECUTORS = ("inprocess", "processes", "ray")
RAY_EXTRA_HINT = "pip install 'pushgrasp[ray]'"
CRASH_EXIT_CODE = 70
JOBS = ("evaluate", "collect")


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
    job: str = "evaluate"
    """What a worker does with each seed: "evaluate" (an episode.EpisodeRecord) or "collect"
    (the policy's successful grasps as training data: episode.successful_grasps)."""

    def __post_init__(self):
        if self.job not in JOBS:
            raise ValueError(f"unknown job {self.job!r}; choose from {', '.join(JOBS)}")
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
        if self.task.job == "collect":
            from pushgrasp.episode import successful_grasps

            return successful_grasps(self.env, self.policy, seed)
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


class _Executor:
    """Executors are context managers; close() releases their workers (nothing by default)."""

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
