"""What stood in the jaw of each grasp the full system made, against whether it held.

    python scripts/jaw_features.py FAMILY SEED EPISODES [--clean-jaw] [key=value ...]

Plays the episodes with the full system (key=value: simulator overrides, as `--sim` takes
them). For every grasp it marks whether part of another object stood above the fingertips in
the jaw (`agents.jaw.anything_in_jaw`) and whether a neighbour stood across it
(`agents.jaw.neighbour_in_jaw`), then prints the counts of held and failed grasps for each and
writes the per-grasp rows to runs/jaw-FAMILY-SEED.json. --clean-jaw plays the grasp agent with
its option clean_jaw (prefer a grasp with nothing else in the jaw; off by default).
"""

from __future__ import annotations

import json
import os
import sys

import numpy as np

from pushgrasp.agents import make_policy
from pushgrasp.agents.jaw import anything_in_jaw, neighbour_in_jaw
from pushgrasp.config import SimConfig
from pushgrasp.env import make_family_env
from pushgrasp.overrides import apply


def grasps(env, policy, seed: int) -> list[dict]:
    """One episode: (seed, step, held, corner, neighbour) of each grasp."""
    policy.reset(seed)
    obs, info = env.reset(seed=seed)
    rows, step, done = [], 0, not info["blocks"]["ids"].size
    while not done:
        hm = np.array(obs["heightmap"])
        action = policy.act(obs, info)
        d = policy.last_decision
        obs, _, terminated, truncated, info = env.step(action)
        if int(action["primitive"]) == 0:
            p, th = np.asarray(d["pixel"]), float(d["theta"])
            rows.append({"seed": seed, "step": step, "held": bool(info["grasp_success"]),
                         "corner": anything_in_jaw(hm, p, th, env.sim_cfg),
                         "neighbour": neighbour_in_jaw(hm, p, th, env.sim_cfg)})
        step, done = step + 1, terminated or truncated
    return rows


def main(argv: list[str]) -> None:
    clean_jaw = "--clean-jaw" in argv
    argv = [a for a in argv if a != "--clean-jaw"]
    family, seed0, n = argv[0], int(argv[1]), int(argv[2])
    sim = apply(SimConfig(), argv[3:], "--sim") if argv[3:] else SimConfig()
    env = make_family_env(family, sim=sim)
    policy = make_policy("full", sim=env.sim_cfg, clean_jaw=clean_jaw)
    rows = [r for seed in range(seed0, seed0 + n) for r in grasps(env, policy, seed)]
    for key in ("corner", "neighbour"):
        for held in (True, False):
            sel = [r for r in rows if r["held"] == held]
            print(f"{'held' if held else 'failed'}: {len(sel)} grasps, "
                  f"{sum(r[key] for r in sel)} with {key} in the jaw")
    os.makedirs("runs", exist_ok=True)
    with open(f"runs/jaw-{family}-{seed0}.json", "w") as f:
        json.dump(rows, f)


if __name__ == "__main__":
    main(sys.argv[1:])
