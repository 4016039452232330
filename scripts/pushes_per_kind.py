"""Pushes each kind of tight cluster needed: the full system on tight test scenes.

Every push is charged to the cluster of the block under the pixel the push started from (the
grasp agent's proposal, `decision["pixel"]`); pushes per block = pushes charged to a kind over
the blocks of that kind. Also grasp success and action efficiency over the whole run.
    python scripts/pushes_per_kind.py --episodes 10 [--sim KEY=VALUE ...] [--out FILE.json]
"""

import argparse
import json
from collections import Counter

import numpy as np

from pushgrasp.agents.registry import build
from pushgrasp.config import TEST_SEED_START, SimConfig
from pushgrasp.env import ClutterEnv
from pushgrasp.overrides import apply


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=TEST_SEED_START)
    ap.add_argument("--sim", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    sim = apply(SimConfig(scene_family="tight"), args.sim).validate()
    env = ClutterEnv(sim=sim)
    policy = build("full", sim=sim)
    pushes, blocks, grasps, successes, actions = Counter(), Counter(), 0, 0, 0
    for seed in range(args.seed, args.seed + args.episodes):
        policy.reset(seed)
        obs, info = env.reset(seed=seed)
        layout = env.scene.layout
        kind_of = np.array([layout.kinds[c] if c >= 0 else "loose" for c in layout.cluster])
        blocks.update(kind_of[info["blocks"]["ids"]].tolist())
        done = not len(info["blocks"]["ids"])
        while not done:
            action = policy.act(obs, info)
            if action["primitive"] == 1:
                r, c = (int(x) for x in policy.last_decision["pixel"])
                i = info["blocks"]["top_view"][r, c]
                pushes[kind_of[info["blocks"]["ids"][i]] if i >= 0 else "table"] += 1
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        grasps += info["grasps"]
        successes += info["successes"]
        actions += info["actions"]
    result = {"episodes": args.episodes, "sim": args.sim,
              "blocks": dict(blocks), "pushes": dict(pushes),
              "pushes_per_block": {k: pushes[k] / blocks[k] for k in blocks},
              "grasp_success": successes / max(grasps, 1),
              "action_efficiency": successes / max(actions, 1)}
    print(json.dumps(result, indent=1))
    if args.out:
        with open(args.out, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
