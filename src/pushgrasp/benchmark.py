"""Simulator speed: heightmap, grasp, push and reset cost for 10, 25 and 50 blocks.

Medians over repeated runs on one thread. Each grasp/push is timed on a freshly reset scene at
the oracle's target (grasp) or at the same pixel with a random direction (push), so the numbers
reflect actions inside a full pile.
"""

from __future__ import annotations

import time

import numpy as np

from pushgrasp.agents import OraclePolicy
from pushgrasp.config import TRAIN_SEED_START, SimConfig
from pushgrasp.env import ClutterEnv


def _median_ms(samples) -> float:
    return float(np.median(samples) * 1000)


def measure(num_objects: int, repeats: int = 10) -> dict:
    env = ClutterEnv(sim=SimConfig(num_objects=num_objects))
    oracle = OraclePolicy()
    rng = np.random.default_rng(0)
    resets, maps, grasps, pushes = [], [], [], []
    for k in range(repeats):
        seed = TRAIN_SEED_START + 500_000 + k
        t = time.perf_counter()
        obs, info = env.reset(seed=seed)
        resets.append(time.perf_counter() - t)
        pos, rot, half, _ = env.scene.active_boxes()
        t = time.perf_counter()
        for _ in range(20):
            env.camera.heightmap(pos, rot, half)
        maps.append((time.perf_counter() - t) / 20)
        action = oracle.act(obs, info)
        t = time.perf_counter()
        obs, _, _, _, info = env.step(action)
        grasps.append(time.perf_counter() - t)
        if info["blocks"]["ids"].size:
            push = dict(oracle.act(obs, info), primitive=1,
                        angle=np.array([rng.uniform(-np.pi, np.pi)], dtype=np.float32))
            t = time.perf_counter()
            env.step(push)
            pushes.append(time.perf_counter() - t)
    return {"num_objects": num_objects, "repeats": repeats,
            "ms_per_heightmap": _median_ms(maps), "ms_per_grasp": _median_ms(grasps),
            "ms_per_push": _median_ms(pushes), "s_per_reset": float(np.median(resets))}


def run(object_counts=(10, 25, 50), repeats: int = 10) -> dict:
    """Benchmark every object count; the 25-block figures are also given at the top level."""
    import torch

    torch.set_num_threads(1)
    rows = [measure(n, repeats) for n in object_counts]
    main = next((r for r in rows if r["num_objects"] == 25), rows[0])
    return {**{k: v for k, v in main.items() if k != "num_objects"}, "scaling": rows}
