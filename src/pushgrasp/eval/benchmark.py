"""Simulator speed: heightmap, grasp, push and reset cost for 10, 25 and 50 blocks, what
the paper's camera path costs (a 640 × 480 depth image, its projection into the heightmap), and
the cameras on objects of any parts (the part ray-caster, sim.raycast) beside the box path.

Medians over repeated runs on one thread. Each grasp/push is timed on a freshly reset scene at
the oracle's target (grasp) or at the same pixel with a random direction (push), so the numbers
reflect actions inside a full pile.
"""

from __future__ import annotations

import time

import mujoco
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
    resets, maps, grasps, pushes, solver, collision = [], [], [], [], [], []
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
        timers = env.scene.data.timer
        for stage in timers:  # MuJoCo's own per-stage timers, for where the grasp's time goes
            stage.duration, stage.number = 0.0, 0
        t = time.perf_counter()
        obs, _, _, _, info = env.step(action)
        grasps.append(time.perf_counter() - t)
        solver.append(timers[mujoco.mjtTimer.mjTIMER_CONSTRAINT].duration)
        collision.append(timers[mujoco.mjtTimer.mjTIMER_POS_COLLISION].duration)
        if info["blocks"]["ids"].size:
            push = dict(oracle.act(obs, info), primitive=1,
                        angle=np.array([rng.uniform(-np.pi, np.pi)], dtype=np.float32))
            t = time.perf_counter()
            env.step(push)
            pushes.append(time.perf_counter() - t)
    return {"num_objects": num_objects, "repeats": repeats,
            "ms_per_heightmap": _median_ms(maps), "ms_per_grasp": _median_ms(grasps),
            "ms_per_push": _median_ms(pushes), "s_per_reset": float(np.median(resets)),
            "ms_per_grasp_in_solver": _median_ms(solver),
            "ms_per_grasp_in_collision": _median_ms(collision)}


def measure_camera(num_objects: int = 25, repeats: int = 10) -> dict:
    """Milliseconds for the camera path on 25-block scenes: rendering the 640 × 480 depth
    image, `heightmap_from_depth` (the Policy API's projection; aimed at ≤ 10 ms), the noise
    model, beside the exact top-down map they replace."""
    from pushgrasp.perception import heightmap_from_depth
    from pushgrasp.sim import rgbd_camera as rc

    env = ClutterEnv(sim=SimConfig(num_objects=num_objects))
    k, pose = rc.default_intrinsics(), rc.overhead_pose()
    noise, rng = rc.DepthNoise(), np.random.default_rng(0)
    exact, render, project, noisy = [], [], [], []
    for i in range(repeats):
        env.reset(seed=TRAIN_SEED_START + 500_000 + i)
        pos, rot, half, _ = env.scene.active_boxes()
        t = time.perf_counter()
        env.camera.heightmap(pos, rot, half)
        exact.append(time.perf_counter() - t)
        t = time.perf_counter()
        depth = rc.depth_image(k, pose, pos, rot, half)
        render.append(time.perf_counter() - t)
        heightmap_from_depth(depth, k, pose)  # caches the camera's rays
        t = time.perf_counter()
        heightmap_from_depth(depth, k, pose)
        project.append(time.perf_counter() - t)
        t = time.perf_counter()
        noise.apply(depth, rng)
        noisy.append(time.perf_counter() - t)
    return {"num_objects": num_objects, "image": [k.width, k.height],
            "ms_per_exact_heightmap": _median_ms(exact), "ms_per_depth_image": _median_ms(render),
            "ms_per_projection": _median_ms(project), "ms_per_noise": _median_ms(noisy)}


OBJECT_PART_TYPES = ("mesh", "box", "cylinder", "sphere", "capsule", "ellipsoid")


def benchmark_objects(rng: np.random.Generator, count: int, parts: int) -> list:
    """`count` objects of `parts` parts each, every part type in turn (meshes: hulls of 12
    random points), parts about 1–2 cm within 1.5 cm of the object's origin."""
    from pushgrasp.sim.objects import ObjectSpec, Part

    objects = []
    for i in range(count):
        out = []
        for j in range(parts):
            kind = OBJECT_PART_TYPES[(i + j) % len(OBJECT_PART_TYPES)]
            pos = tuple(rng.uniform(-0.015, 0.015, 3))
            s = rng.uniform(5, 10, 3) / 1000  # half sizes 5–10 mm
            if kind == "mesh":
                out.append(Part.mesh(rng.uniform(-1, 1, (12, 3)) * s, pos))
            else:
                size = {"box": s, "ellipsoid": s, "sphere": s[:1]}.get(kind, s[:2])
                out.append(Part(kind, tuple(size), pos))
        objects.append(ObjectSpec(tuple(out), tuple(rng.uniform(0.2, 0.9, 3))))
    return objects


def measure_objects(num_objects: int = 25, parts: int = 8, repeats: int = 10) -> dict:
    """Milliseconds for the cameras on a dropped pile of `num_objects` objects of `parts`
    parts (benchmark_objects): the exact heightmap, the top-object map and the 640 × 480 depth
    image, cast against every part; beside the box path's heightmap on a pile of as many
    blocks. Aimed at ≤ 5 ms for the heightmap at 25 objects of 8 parts."""
    from pushgrasp.sim import rgbd_camera as rc
    from pushgrasp.sim.scene import Scene

    cfg = SimConfig(num_objects=num_objects)
    env = ClutterEnv(sim=cfg)
    scene, cam = Scene(cfg), env.camera
    scene.reset(np.random.default_rng(1), objects=benchmark_objects(
        np.random.default_rng(0), num_objects, parts))
    posed = scene.active_parts()
    ids = np.flatnonzero(scene.active)
    env.reset(seed=TRAIN_SEED_START + 500_000)
    boxes = env.scene.active_boxes()[:3]
    timed = {"ms_per_heightmap_parts": lambda: cam.heightmap_parts(scene.active_parts()),
             "ms_per_top_view_parts": lambda: cam.top_objects(posed, ids),
             "ms_per_heightmap_boxes": lambda: cam.heightmap(*boxes),
             "ms_per_depth_image_parts": lambda: rc.depth_image_parts(
                 rc.default_intrinsics(), rc.overhead_pose(), posed),
             "ms_per_depth_image_boxes": lambda: rc.depth_image(
                 rc.default_intrinsics(), rc.overhead_pose(), *boxes)}
    out = {"num_objects": num_objects, "parts_per_object": parts,
           "objects_on_table": int(scene.active.sum()), "blocks_on_table": len(boxes[0])}
    for name, f in timed.items():
        f()  # warm (cached rays)
        samples = []
        for _ in range(repeats if "depth" in name else 5 * repeats):
            t = time.perf_counter()
            f()
            samples.append(time.perf_counter() - t)
        out[name] = _median_ms(samples)
    return out


def run(object_counts=(10, 25, 50), repeats: int = 10) -> dict:
    """Benchmark every object count; the 25-block figures are also given at the top level."""
    import torch

    torch.set_num_threads(1)
    rows = [measure(n, repeats) for n in object_counts]
    main = next((r for r in rows if r["num_objects"] == 25), rows[0])
    return {**{k: v for k, v in main.items() if k != "num_objects"}, "scaling": rows,
            "camera": measure_camera(repeats=repeats),
            "objects": [measure_objects(25, parts, repeats) for parts in (1, 3, 8)]}
