"""Grasps of a policy sorted by how far the closing axis lies from the block's nearest face normal.

    python scripts/grasp_failures.py --family dense --episodes 10 --mu 0.5 --no-align

Plays the episodes in process (validation seeds from 900 000 by default) and, for every grasp on
a block, reads the block under the grasp pixel from ground truth and the angle between the
closing axis and that block's nearest face normal (agents.antipodal.face_angles, tilt counted).
Prints grasps and failures per bin of that angle; the diagnosis behind agents/face_align.py.
"""

from __future__ import annotations

import argparse

import numpy as np

from pushgrasp import overrides
from pushgrasp.agents import make_policy
from pushgrasp.agents.antipodal import face_angles
from pushgrasp.config import SimConfig
from pushgrasp.env import make_family_env

BINS = ((0, 10), (10, 19), (19, 27), (27, 90))
"""Degrees off the faces; 27° is the friction cone at μ = 0.5."""


def grasp_angles(policy, env, seeds) -> list[tuple[float, bool]]:
    """(degrees off the nearest face normal, held) of every grasp on a block."""
    out = []
    for seed in seeds:
        policy.reset(seed)
        obs, info = env.reset(seed=seed)
        done = False
        while not done:
            truth = info["blocks"]
            action = policy.act(obs, info)
            r, c = (int(x) for x in action["pixel"])
            block = int(truth["top_view"][r, c])
            grasp = int(np.ravel(action["primitive"])[0]) == 0
            theta = float(np.ravel(action["angle"])[0])
            obs, _, terminated, truncated, info = env.step(action)
            if grasp and block >= 0:
                off = face_angles(truth["rot"][block][None], np.array([theta]))[0, 0]
                out.append((float(np.degrees(off)), bool(info["grasp_success"])))
            done = terminated or truncated
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policy", default="grasp")
    p.add_argument("--family", default="dense")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=900_000)
    p.add_argument("--mu", type=float, default=0.5, help="every contact's friction")
    p.add_argument("--align", action=argparse.BooleanOptionalAction, default=True)
    args = p.parse_args()
    sim = overrides.apply(SimConfig(), [f"gripper.finger_friction={args.mu}",
                                        f"block_friction={args.mu}"], flag="--mu")
    policy = make_policy(args.policy, sim=sim, align=args.align)
    rows = grasp_angles(policy, make_family_env(args.family, sim=sim),
                        range(args.seed, args.seed + args.episodes))
    print(f"{args.policy} on {args.episodes} {args.family} scenes from seed {args.seed}, "
          f"μ = {args.mu}, align {args.align}: {sum(ok for _, ok in rows)} of {len(rows)} held")
    print("| off the faces | grasps | failed |\n|---|---|---|")
    for lo, hi in BINS:
        inside = [ok for off, ok in rows if lo <= off < hi]
        print(f"| {lo}–{hi}° | {len(inside)} | {len(inside) - sum(inside)} |")


if __name__ == "__main__":
    main()
