"""One episode, played to its end.

The episode loop of every caller — evaluation and its workers (executors), the demo, the
decision pictures (explain) and oracle data collection — so the rules of an episode (seeding
the policy and the scene by the seed, counting what was lost by which primitive, timing the
decisions) are written once. The record and the metrics are in `eval.metrics`.
"""

from __future__ import annotations

import time

import numpy as np

from pushgrasp.eval.metrics import CLEARED, EMPTIED, FAILED, EpisodeRecord  # noqa: F401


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


def successful_grasps(env, policy, seed: int, options: dict | None = None):
    """Play one episode; return (heightmaps, pixels, yaws, actions, successful grasps, blocked):
    the heightmap before each successful grasp with its pixel and yaw — an oracle's training
    data (train/collect, and the executors' "collect" job). A grasp the oracle itself reported
    as a fallback (``policy.found`` False: no antipodal grasp was there, agents.oracle) is no
    label even when it held, so the labels teach only grasps that hold at a real friction;
    those states go to ``blocked`` instead, as (heightmaps, pixels, yaws) of the fallback grasps:
    scenes where a grasp cannot hold, which teach the critic, and so the gate, when to push.
    options go to env.reset (a scene of given objects, say)."""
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

    record = run_episode(env, policy, int(seed), on_step=after, before_step=before,
                         options=options)
    return hms, pix, yaws, record.actions, record.successes, (b_hms, b_pix, b_yaws)
