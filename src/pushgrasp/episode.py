"""One episode, played to its end, and the record evaluation keeps of it.

The episode loop of every caller — evaluation and its workers (executors), the demo, the
decision pictures (explain) and oracle data collection — so the rules of an episode (seeding
the policy and the scene by the seed, counting what was lost by which primitive, timing the
decisions) are written once. Metrics over many episodes are in `evaluate`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

FAILED = "failed"
"""end_reason of an episode that produced no result (see the module docstring)."""
CLEARED, EMPTIED = "cleared", "emptied"
"""end_reasons of an episode that left the table empty: all blocks grasped, or some lost."""


@dataclass
class EpisodeRecord:
    seed: int
    objects: int
    grasps: int
    successes: int
    pushes: int
    actions: int
    picked: int
    cleared: bool
    lost: int
    end_reason: str
    sim_error: str | None = None
    seconds: float = 0.0
    decision_ms: float = 0.0
    """Mean time the policy took to choose one action."""
    error: str | None = None
    """Why a failed episode (end_reason "failed") has no result: its worker died or it raised."""
    lost_by_grasp: int = 0
    """Blocks that left the workspace during a grasp (a neighbour squeezed out or knocked off)."""
    lost_by_push: int = 0
    """Blocks that left the workspace during a push."""
    family: str | None = None
    """The scene family the env drew this episode from (info["family"])."""
    physics: dict | None = None
    """The episode's contact physics (info["physics"]: frictions, density, finger force)."""

    @property
    def table_emptied(self) -> bool:
        """Every block left the table, grasped or lost: the paper's notion of a complete episode."""
        return self.end_reason in (CLEARED, EMPTIED)

    @classmethod
    def failed(cls, seed: int, error: str) -> EpisodeRecord:
        return cls(seed=seed, objects=0, grasps=0, successes=0, pushes=0, actions=0, picked=0,
                   cleared=False, lost=0, end_reason=FAILED, error=error)

    @property
    def grasp_success(self) -> float | None:
        return self.successes / self.grasps if self.grasps else None

    @property
    def action_efficiency(self) -> float | None:
        return self.successes / self.actions if self.actions else None


def run_episode(env, policy, seed: int, on_step=None, options: dict | None = None,
                before_step=None) -> EpisodeRecord:
    """Play one episode to its end. before_step(obs, info) is called before the policy acts,
    on_step(obs, action, info) after every step; options go to env.reset (e.g. {"scene": ...}
    to place given blocks)."""
    start = time.perf_counter()
    policy.reset(seed)
    obs, info = env.reset(seed=seed, options=options)
    decide = 0.0
    lost = {0: 0, 1: 0}  # by primitive: 0 grasp, 1 push (the env's action encoding)
    done = not info["blocks"]["ids"].size
    while not done:
        if before_step is not None:
            before_step(obs, info)
        t = time.perf_counter()
        action = policy.act(obs, info)
        decide += time.perf_counter() - t
        lost_before = info["lost"]
        obs, _, terminated, truncated, info = env.step(action)
        lost[int(action["primitive"])] += info["lost"] - lost_before
        if on_step is not None:
            on_step(obs, action, info)
        done = terminated or truncated
    return EpisodeRecord(
        seed=seed, objects=info["num_objects"], grasps=info["grasps"],
        successes=info["successes"], pushes=info["pushes"], actions=info["actions"],
        picked=info["picked"], cleared=bool(info["is_success"]), lost=info["lost"],
        end_reason=info["end_reason"] or CLEARED, sim_error=info["sim_error"],
        seconds=time.perf_counter() - start,
        decision_ms=1000 * decide / max(info["actions"], 1),
        lost_by_grasp=lost[0], lost_by_push=lost[1], family=info.get("family"),
        physics=info.get("physics"))


def successful_grasps(env, policy, seed: int):
    """Play one episode; return (heightmaps, pixels, yaws, actions, successful grasps, blocked):
    the heightmap before each successful grasp with its pixel and yaw — an oracle's training
    data (train/collect, and the executors' "collect" job). A grasp the oracle itself reported
    as a fallback (``policy.found`` False: no antipodal grasp was there, agents.oracle) is no
    label even when it held, so the labels teach only grasps that hold at a real friction;
    those states go to ``blocked`` instead, as (heightmaps, pixels, yaws) of the fallback grasps:
    scenes where a grasp cannot hold, which teach the critic, and so the gate, when to push."""
    hms, pix, yaws = [], [], []
    b_hms, b_pix, b_yaws = [], [], []
    seen = {}

    def before(obs, info):
        seen["heightmap"] = obs["heightmap"]

    def after(obs, action, info):
        pixel = np.rint(action["pixel"]).astype(np.int16)
        if not getattr(policy, "found", True):
            b_hms.append(seen["heightmap"])
            b_pix.append(pixel)
            b_yaws.append(float(action["angle"][0]))
        elif info["grasp_success"]:
            hms.append(seen["heightmap"])
            pix.append(pixel)
            yaws.append(float(action["angle"][0]))

    record = run_episode(env, policy, int(seed), on_step=after, before_step=before)
    return hms, pix, yaws, record.actions, record.successes, (b_hms, b_pix, b_yaws)
