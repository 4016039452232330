"""Grasps held and failed, by the kind of shape under the grasp pixel.

    python scripts/failures_by_kind.py FAMILY SEED EPISODES [--policy full] [--no-slopes]

Plays the episodes (validation seeds from 900 000, say) in process and, for every grasp, reads
from ground truth the object the camera sees at the grasp pixel: its kind (cube, box, slab,
arch, prism, half-cylinder or cylinder, from its parts) and, for a prism, whether it rests on
its base. Prints held and failed grasps per kind and the pushes, and writes the per-grasp rows to
runs/kinds-FAMILY-SEED.json. --no-slopes plays the grasp agent without its slope rule
(`face_align.ramps`); the diagnosis behind it.
"""

from __future__ import annotations

import argparse
import json
import os
from collections import Counter

from pushgrasp.agents import make_policy
from pushgrasp.env import make_family_env


def kind(spec) -> str:
    """The shape kind of an object of sim.shapes, from its parts."""
    if len(spec.parts) > 1:
        return "arch"
    p = spec.parts[0]
    if p.type == "cylinder":
        return "cylinder"
    if p.type == "mesh":
        return "prism" if len(p.vertices) == 6 else "half_cylinder"
    s = sorted(p.size)
    return "cube" if s[0] > 0.9 * s[2] else "box"


def grasps(env, policy, seed: int) -> tuple[list[dict], int]:
    """One episode: (seed, kind, on its base, held) of each grasp, and the pushes."""
    policy.reset(seed)
    obs, info = env.reset(seed=seed)
    done, rows, pushes = not info["blocks"]["ids"].size, [], 0
    while not done:
        truth = env.block_truth()
        action = policy.act(obs, info)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        if int(action["primitive"]) == 1:
            pushes += 1
            continue
        k = int(truth["top_view"][tuple(int(v) for v in action["pixel"])])
        name = "table" if k < 0 else kind(truth["objects"][k])
        upright = k >= 0 and abs(float(truth["rot"][k][2, 2])) > 0.9
        rows.append({"seed": seed, "kind": name, "on_base": bool(upright),
                     "held": bool(info["grasp_success"])})
    return rows, pushes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("family")
    ap.add_argument("seed", type=int)
    ap.add_argument("episodes", type=int)
    ap.add_argument("--policy", default="full")
    ap.add_argument("--no-slopes", action="store_true")
    args = ap.parse_args()
    env = make_family_env(args.family)
    kw = {"slopes": False} if args.no_slopes else {}
    policy = make_policy(args.policy, sim=env.sim_cfg, **kw)
    rows, pushes = [], 0
    for seed in range(args.seed, args.seed + args.episodes):
        r, p = grasps(env, policy, seed)
        rows += r
        pushes += p
    count = Counter((r["kind"], r["held"]) for r in rows)
    for k in sorted({r["kind"] for r in rows}):
        print(f"{k:14s} held {count[(k, True)]:4d}  failed {count[(k, False)]:4d}")
    prisms = Counter((r["on_base"], r["held"]) for r in rows if r["kind"] == "prism")
    print(f"prisms on their base: held {prisms[(True, True)]}, failed {prisms[(True, False)]}; "
          f"on an end or a slope: held {prisms[(False, True)]}, failed {prisms[(False, False)]}")
    print(f"grasps {len(rows)}, failed {sum(not r['held'] for r in rows)}, pushes {pushes}")
    os.makedirs("runs", exist_ok=True)
    with open(f"runs/kinds-{args.family}-{args.seed}.json", "w") as f:
        json.dump(rows, f)


if __name__ == "__main__":
    main()
