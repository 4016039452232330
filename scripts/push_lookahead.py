"""How good could the push directions be? A lookahead teacher against the shipped push agent.

    python scripts/push_lookahead.py --family tight --episodes 10            # the teacher
    python scripts/push_lookahead.py --family tight --episodes 10 --directions 0   # shipped

The full system plays validation scenes (seeds from 900 000). Wherever it pushes, the teacher
tries ``--directions`` evenly spaced directions from a copy of the simulator (with the gate's own
start pixel and edge rule) and keeps the one after which the most distinct proposals of the
grasp agent (up to 12) pass the gate, a direction that pushed a block off the table scoring 0
(the labels of train/push_teacher.py, which this script shares). ``--label grasp`` scores a
direction by whether the next grasp holds (``--grasps 3``: the share of the next 3 that do),
and ``--pixels 4`` also tries pushes from the next 3 proposals' pixels. It uses the
simulator, so it is a measure of what a push agent could learn, not a policy for a robot.
Prints pooled grasp success, action efficiency, pushes and lost blocks per episode.
"""

from __future__ import annotations

import argparse

import torch

from pushgrasp.agents import registry
from pushgrasp.config import VALIDATION_SEED_START, SimConfig
from pushgrasp.env import ClutterEnv
from pushgrasp.train.push_teacher import PushTeacherConfig, teacher_push


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--family", default="tight")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--directions", type=int, default=8, help="0: the shipped push agent's")
    p.add_argument("--label", default="gate", choices=("gate", "grasp"),
                   help="how the teacher scores a direction (train/push_teacher.py)")
    p.add_argument("--seed", type=int, default=VALIDATION_SEED_START)
    p.add_argument("--grasps", type=int, default=1, help="with --label grasp: grasps scored")
    p.add_argument("--pixels", type=int, default=1,
                   help="the teacher also pushes from the next PIXELS - 1 grasp proposals' pixels")
    args = p.parse_args()
    teacher = PushTeacherConfig(directions=max(args.directions, 2), label=args.label,
                                grasps=args.grasps, pixels=args.pixels).validate()
    torch.set_num_threads(1)
    cfg = SimConfig(scene_family=args.family).validate()
    policy = registry.build("full", sim=cfg)
    env = ClutterEnv(sim=cfg)
    total = dict(successes=0, actions=0, grasps=0, pushes=0, lost=0)
    for seed in range(args.seed, args.seed + args.episodes):
        policy.reset(seed)
        obs, info = env.reset(seed=seed)
        done = not info["blocks"]["ids"].size
        while not done:
            action = policy.act(obs, info)
            d = policy.last_decision
            if d["choice"] == "push" and args.directions:
                _, action = teacher_push(env, obs, info, policy.grasp, d, teacher)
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
