"""How good could the push directions be? A lookahead teacher against the shipped push agent.

    python scripts/push_lookahead.py --family tight --episodes 10            # the teacher
    python scripts/push_lookahead.py --family tight --episodes 10 --directions 0   # shipped

The full system plays validation scenes (seeds from 900 000). Wherever it pushes, the teacher
tries ``--directions`` evenly spaced directions from a copy of the simulator (with the gate's own
start pixel and edge rule) and keeps the one after which the most distinct proposals of the
grasp agent (up to 12) pass the gate, less 3 per block pushed off the table. It uses the
simulator, so it is a measure of what a push agent could learn, not a policy for a robot.
Prints pooled grasp success, action efficiency, pushes and lost blocks per episode.
"""

from __future__ import annotations

import argparse
import copy

import numpy as np
import torch

from pushgrasp.agents import registry
from pushgrasp.agents.base import make_action
from pushgrasp.agents.system import further_proposals, keep_on_table, passes_gate, push_start
from pushgrasp.config import DEFAULT_THRESHOLD, VALIDATION_SEED_START, SimConfig
from pushgrasp.env import ClutterEnv

CANDIDATES = 12


def passing_proposals(grasp, hm) -> int:
    """Distinct proposals of the grasp agent that pass the gate on heightmap hm."""
    return sum(passes_gate(d, DEFAULT_THRESHOLD)
               for d in further_proposals(grasp, hm, [], CANDIDATES))


def teacher_push(env, obs, info, pixel, grasp, directions: int):
    best = None
    for k in range(directions):
        phi = keep_on_table(pixel, float(np.angle(np.exp(2j * np.pi * k / directions))),
                            env.sim_cfg, np.asarray(obs["heightmap"]))
        action = make_action(1, push_start(np.asarray(obs["heightmap"]), pixel, phi), phi)
        trial = copy.deepcopy(env)
        after, _, _, _, after_info = trial.step(action)
        lost = after_info["lost"] - info["lost"]
        score = passing_proposals(grasp, after["heightmap"]) - 3 * lost
        if best is None or score > best[0]:
            best = (score, action)
    return best[1]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--family", default="tight")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--directions", type=int, default=8, help="0: the shipped push agent's")
    args = p.parse_args()
    torch.set_num_threads(1)
    cfg = SimConfig(scene_family=args.family).validate()
    policy = registry.build("full", sim=cfg)
    env = ClutterEnv(sim=cfg)
    total = dict(successes=0, actions=0, grasps=0, pushes=0, lost=0)
    for seed in range(VALIDATION_SEED_START, VALIDATION_SEED_START + args.episodes):
        policy.reset(seed)
        obs, info = env.reset(seed=seed)
        done = not info["blocks"]["ids"].size
        while not done:
            action = policy.act(obs, info)
            d = policy.last_decision
            if d["choice"] == "push" and args.directions:
                action = teacher_push(env, obs, info, d["pixel"], policy.grasp, args.directions)
            obs, _, term, trunc, info = env.step(action)
            done = term or trunc
        for k in total:
            total[k] += info[k]
    print(f"{args.family}, directions {args.directions}: grasp success "
          f"{total['successes'] / max(total['grasps'], 1):.3f}, action efficiency "
          f"{total['successes'] / max(total['actions'], 1):.3f}, pushes/ep "
          f"{total['pushes'] / args.episodes:.2f}, lost/ep {total['lost'] / args.episodes:.2f}")


if __name__ == "__main__":
    main()
