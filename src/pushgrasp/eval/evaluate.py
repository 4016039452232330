"""Run policies for whole episodes and compute the paper's metrics.

Per episode: grasps G, successful grasps S, pushes P, actions A = G + P, objects N (blocks on
the table after the drop), blocks picked (normally S) and blocks lost off the workspace.

* grasp success = S / G (undefined when G = 0: such episodes are left out of its mean);
* action efficiency = S / A (paper §3.2; undefined when A = 0);
* cleared = every one of the N blocks was taken away by a grasp (picked == N, which is S == N
  whenever each successful grasp holds one block).

Over episodes: completion = fraction cleared; grasp success and action efficiency = mean of the
per-episode values with a 95% confidence interval (normal approximation, 1.96 standard errors).

The paper (§4) counts an episode as complete when every block has left the workspace, and
incomplete only when 10 consecutive grasps fail: a block knocked off the table does not make
it incomplete. That looser figure is kept as ``completion_paper`` = fraction of episodes that
ended with an empty table (end_reason "cleared" or "emptied"), beside the stricter
``completion`` above. Lost blocks are attributed to the primitive during which they left
(``lost_by_grasp``, ``lost_by_push``).

VPG's evaluate.py instead averages over *completed* episodes only and uses N / A for action
efficiency; those figures are kept under the keys ``vpg_grasp_success`` and
``vpg_action_efficiency`` so they can be set beside VPG's published numbers.

Episodes are seeded by their seed alone (scene and policy), so results are identical whatever
the executor (in-process, local processes, Ray; see `executors`) and the number of workers.

Faults: a physics blow-up ends its episode with ``end_reason == "sim_error"`` (counted in
``sim_errors``; the episode's counts up to the blow-up are kept and it counts as not cleared).
An episode whose worker died twice, or that raised, is a *failed* episode: a record with
``end_reason == "failed"`` and ``error`` set, left out of every metric (``episodes`` counts
the measured ones) and listed under ``failed_episodes`` / ``failed``.
"""

from __future__ import annotations

import json  # noqa: F401  (tests patch evaluate.json.dump; outputs uses json.dump)
from dataclasses import dataclass, field

from pushgrasp.config import EPISODE_TIMEOUT_S, TEST_SEED_START
from pushgrasp.episode import run_episode  # noqa: F401  (re-exported for the CLI)
from pushgrasp.eval.metrics import (  # noqa: F401  (re-exported: the metrics evaluation uses)
    CLEARED,
    EMPTIED,
    FAILED,
    EpisodeRecord,
    mean_ci,
    summarize,
)


def evaluate(policy_name: str, seeds, workers: int | None = None, policy_kwargs=None,
             env_kwargs=None, progress: bool = True, executor=None, retries: int = 1,
             ray_address: str | None = None, scenes: dict | None = None,
             episode_timeout: float | None = EPISODE_TIMEOUT_S) -> list[EpisodeRecord]:
    """Run one episode per seed; records in seed order.

    scenes: {seed: arrangement (pushgrasp.scenes format)} places those seeds' blocks instead of
    dropping a random pile. episode_timeout: see `executors` (local processes only).

    executor: "processes" (local worker processes, `workers` of them, default all cores),
    "inprocess", "ray", or an executor object from `executors.make_executor` (reused, not
    closed here). None means "processes", or "inprocess" when workers == 1. A worker that dies
    has its episode retried `retries` times; an episode that still has no result is a failed
    record (see the module docstring), and the run goes on.
    """
    from tqdm import tqdm

    from pushgrasp.agents import make_policy
    from pushgrasp.executors import EpisodeTask, make_executor

    seeds = [int(s) for s in seeds]
    policy_kwargs, env_kwargs = dict(policy_kwargs or {}), dict(env_kwargs or {})
    if workers is not None and workers <= 0:
        raise ValueError(f"workers must be positive, got {workers}")
    if workers is not None:
        workers = min(workers, max(len(seeds), 1))
    make_policy(policy_name, **policy_kwargs)  # fail here, with one message, on a bad name or file
    task = EpisodeTask(policy_name, policy_kwargs, env_kwargs, scenes=dict(scenes or {}))
    own = executor is None or isinstance(executor, str)
    ex = (make_executor(executor, workers, retries, ray_address, episode_timeout) if own
          else executor)
    bar = tqdm(total=len(seeds), desc=f"evaluate {policy_name} ({ex.name})", unit="ep",
               disable=not progress)
    failures = [0]

    def on_done(outcome) -> None:
        failures[0] += outcome.record is None
        if failures[0]:
            bar.set_postfix(failed=failures[0])
        bar.update()

    try:
        outcomes = ex.run(task, seeds, on_done=on_done)
    finally:
        bar.close()
        if own:
            ex.close()
    return [o.record if o.record is not None else EpisodeRecord.failed(o.seed, o.error)
            for o in outcomes]


def test_seeds(episodes: int, start: int = TEST_SEED_START) -> list[int]:
    return list(range(start, start + episodes))


# --------------------------------------------------------------------------- what to run
@dataclass(frozen=True)
class Jobs:
    """Episodes to run: one seed each, the env kwargs every worker builds its env from, and the
    arrangement placed on each seed (none for generated scenes)."""

    suite: str
    """What the scenes are: a scene family, ``layout NAME``, ``challenging`` or a path."""
    seeds: tuple[int, ...]
    env_kwargs: dict = field(default_factory=dict)
    scenes: dict = field(default_factory=dict)
    """{seed: arrangement (pushgrasp.scenes format)}."""
    files: tuple[str, ...] = ()
    """The scene files that episodes cycle through, in order."""

    def run(self, policy_name: str, **kwargs) -> list[EpisodeRecord]:
        """`evaluate` on these episodes (kwargs: workers, policy_kwargs, executor, ...)."""
        return evaluate(policy_name, self.seeds, env_kwargs=self.env_kwargs, scenes=self.scenes,
                        **kwargs)

    def episode(self, seed: int) -> tuple[dict, dict | None]:
        """(ClutterEnv kwargs, reset options) of one episode, to run it by hand (demo)."""
        from pushgrasp.scenes import episode_setup

        scene = self.scenes.get(seed)
        return (dict(self.env_kwargs), None) if scene is None else episode_setup(scene,
                                                                               self.env_kwargs)

    def summarize(self, records: list[EpisodeRecord], policy: str = "") -> dict:
        """`summarize` plus the suite and, for arrangements, the files and per-scene stats."""
        s = summarize(records, policy)
        s["suite"] = self.suite
        if self.scenes:
            s["scene_files"] = list(self.files)
            s["per_scene"] = per_scene(records, self.scenes)
        return s


def evaluation_jobs(episodes: int, seed_start: int = TEST_SEED_START, *, family: str | None = None,
                    layout: str | None = None, scenes=None, env_kwargs: dict | None = None,
                    suite: str | None = None) -> Jobs:
    """The episodes of ``--family`` (a scene family of SimConfig), ``--layout`` (one shipped
    arrangement, every episode) or ``--scenes`` (a scene file or a folder of them; episode i
    uses file i mod n): at most one; none means the env's own scenes. Seeds run from
    seed_start. Scene files are all read and validated here, before any episode runs (a bad
    one is a ValueError naming the file and the field). `suite` overrides the name reported."""
    from pushgrasp import scenes as arrangements
    from pushgrasp.config import ConfigError, SimConfig, family_num_objects, replace

    given = {k: v for k, v in (("--family", family), ("--layout", layout), ("--scenes", scenes))
             if v is not None}
    if len(given) > 1:
        raise ConfigError(f"give at most one of {', '.join(given)}")
    if episodes <= 0:
        raise ConfigError(f"episodes must be positive, got {episodes}")
    env_kwargs = dict(env_kwargs or {})
    seeds = tuple(test_seeds(episodes, seed_start))
    sim = env_kwargs.get("sim") or SimConfig()
    if family is not None:  # SimConfig.validate refuses an unknown family
        env_kwargs["sim"] = replace(sim, scene_family=family).validate()
        count = family_num_objects(family, env_kwargs.get("num_objects"))
        if count is not None:  # the family's default object count unless --objects
            env_kwargs["num_objects"] = count
        return Jobs(suite or family, seeds, env_kwargs)
    if layout is None and scenes is None:
        return Jobs(suite or sim.scene_family, seeds, env_kwargs)
    if "num_objects" in env_kwargs:
        raise ConfigError("--objects does not apply to scene files: each arrangement fixes its "
                          "blocks")
    if layout is not None:
        path = arrangements.shipped_path(layout)
        if path is None:
            raise ConfigError(f"no shipped arrangement is named {layout!r}; shipped: "
                              f"{', '.join(arrangements.names())} and VPG's cases "
                              f"{', '.join(arrangements.case_names())}")
        loaded = [(str(path), arrangements.load(layout, sim=sim))]
    else:
        loaded = arrangements.load_path(scenes, sim=sim)
    cycle = [loaded[i % len(loaded)] for i in range(episodes)]
    return Jobs(suite or (f"layout {layout}" if layout else str(scenes)), seeds, env_kwargs,
                {s: scene for s, (_, scene) in zip(seeds, cycle)},
                tuple(f for f, _ in loaded))


def per_scene(records: list[EpisodeRecord], scenes: dict) -> dict:
    """{arrangement name: episodes, cleared, grasps, successes, pushes, actions} summed over
    its measured episodes (failed ones left out, as from every metric); scenes: {seed:
    arrangement}."""
    out: dict = {}
    for r in records:
        d = out.setdefault(scenes[r.seed]["name"], dict(episodes=0, cleared=0, grasps=0,
                                                        successes=0, pushes=0, actions=0))
        if r.end_reason == FAILED:
            continue
        d["episodes"] += 1
        d["cleared"] += int(r.cleared)
        for k in ("grasps", "successes", "pushes", "actions"):
            d[k] += getattr(r, k)
    return out


def format_row(summary: dict) -> str:
    """One-row text table of a summary."""
    head = (f"{'policy':<14} {'episodes':>8} {'completion':>10} {'(paper)':>8} "
            f"{'grasp success':>17} {'action eff.':>17} {'actions':>7} {'pushes':>6} {'lost':>5}")
    # no interval where it would read ± 0.0 (one episode, or every episode alike)
    pct = lambda m, h: f"{100 * m:5.1f} ± {100 * h:4.1f}%" if h else f"{100 * m:5.1f}%"
    row = (f"{summary['policy']:<14} {summary['episodes']:>8} "
           f"{100 * summary['completion']:>9.1f}% "
           f"{100 * summary.get('completion_paper', float('nan')):>7.1f}% "
           f"{pct(summary['grasp_success'], summary['grasp_success_ci95']):>17} "
           f"{pct(summary['action_efficiency'], summary['action_efficiency_ci95']):>17} "
           f"{summary['mean_actions']:>7.1f} {summary['mean_pushes']:>6.2f} "
           f"{summary['mean_lost']:>5.2f}")
    return head + "\n" + row


def write_json(summary: dict, path) -> None:
    """Write strict JSON atomically (pushgrasp.outputs.write_json: a temporary file renamed
    into place; NaN / infinity written as null with a "<key>_reason" beside it)."""
    from pushgrasp.outputs import write_json as strict_write

    strict_write(path, summary)
