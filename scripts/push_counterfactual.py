"""At every push of the full system: would the grasp it proposed have held?

    python scripts/push_counterfactual.py FAMILY SEED EPISODES [--oracle-gate] [--no-near-aligned]
        [key=value ...]

Plays the episodes with the full system (key=value: simulator overrides, as `--sim` takes
them); at each push, the proposed grasp is made instead on a copy of the simulator. Prints
each episode's actions (G+ / G− grasps; Pb / Pl pushes made because no grasp was clear or
because Q < τ, each followed by + or − for whether the proposed grasp would have held) and the
counts, and writes (reason, Q, held) of every push to runs/cf-FAMILY-SEED.json.

With --oracle-gate, a push whose proposed grasp would have held is replaced by that grasp (a
gate that never pushes needlessly, which no heightmap can give): the action efficiency it
reaches bounds what any better gate could gain with the same grasp and push agents.

On scenes of VPG's shapes the counts are also given per kind of the object under the proposed
grasp (scripts/failures_by_kind.py's kinds). --no-near-aligned plays the grasp agent without
trusting square near-limit tops (the version before `near_aligned`).
"""

from __future__ import annotations

import copy
import json
import os
import sys
from collections import Counter

from failures_by_kind import kind  # scripts/ is the script's own folder on sys.path

from pushgrasp.agents import make_action, make_policy
from pushgrasp.config import SimConfig
from pushgrasp.env import make_family_env
from pushgrasp.overrides import apply


def play(env, policy, seed: int, stats: Counter, pushes: list, oracle_gate: bool = False) -> str:
    """One episode; the action line, with the counterfactual of every push."""
    policy.reset(seed)
    obs, info = env.reset(seed=seed)
    done, line = not info["blocks"]["ids"].size, []
    while not done:
        action = policy.act(obs, info)
        d = policy.last_decision
        if int(action["primitive"]) == 1:
            trial = copy.deepcopy(env)
            held = bool(trial.step(make_action(0, d["pixel"], d["theta"]))[4]["grasp_success"])
            why = "b" if d.get("clear") is False else "l"
            stats[why + ("+" if held else "-")] += 1
            stats[f"{object_kind(env, d['pixel'])}{'+' if held else '-'}"] += 1
            pushes.append((why, round(float(d["q"]), 2), held))
            if oracle_gate and held:
                action = make_action(0, d["pixel"], d["theta"])
                policy._pushes_in_row = 0
            else:
                line.append(f"P{why}{'+' if held else '-'}")
        obs, _, terminated, truncated, info = env.step(action)
        if int(action["primitive"]) == 0:
            line.append("G+" if info["grasp_success"] else "G-")
        done = terminated or truncated
    return " ".join(line)


def object_kind(env, pixel) -> str:
    """The kind of shape the camera sees at pixel ("block" in a box-only scene)."""
    truth = env.block_truth()
    if truth.get("objects") is None:
        return "block"
    k = int(truth["top_view"][tuple(int(v) for v in pixel)])
    return "table" if k < 0 else kind(truth["objects"][k])


def main(argv: list[str]) -> None:
    oracle_gate = "--oracle-gate" in argv
    kw = {"near_aligned": False} if "--no-near-aligned" in argv else {}
    argv = [a for a in argv if a not in ("--oracle-gate", "--no-near-aligned")]
    family, seed0, n = argv[0], int(argv[1]), int(argv[2])
    sim = apply(SimConfig(), argv[3:], "--sim") if argv[3:] else SimConfig()
    env = make_family_env(family, sim=sim)
    policy = make_policy("full", sim=env.sim_cfg, **kw)
    stats, pushes, efficiency = Counter(), [], []
    for seed in range(seed0, seed0 + n):
        line = play(env, policy, seed, stats, pushes, oracle_gate)
        actions = line.split()
        efficiency.append(actions.count("G+") / max(len(actions), 1))
        print(seed, line, flush=True)
    print(dict(stats))
    print(f"mean action efficiency {100 * sum(efficiency) / len(efficiency):.1f}%")
    os.makedirs("runs", exist_ok=True)
    tag = "-oracle-gate" if oracle_gate else ""
    with open(f"runs/cf-{family}-{seed0}{tag}.json", "w") as f:
        json.dump(pushes, f)


if __name__ == "__main__":
    main(sys.argv[1:])
