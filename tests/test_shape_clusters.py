"""The shape-clusters family (VPG-case-like validation scenes): deterministic per seed, shapes
pressed together 0–2 mm apart without interpenetrating, inside the table, with a Gymnasium id."""

import json

import gymnasium as gym
import numpy as np

import pushgrasp  # noqa: F401  (registers the Gymnasium ids)
from pushgrasp.config import SimConfig, replace
from pushgrasp.env import make_family_env
from pushgrasp.scenes import OVERLAP_TOLERANCE, _object_overlaps
from pushgrasp.sim.shape_clusters import TIGHT_EDGE_CLEARANCE, shape_cluster_scene

CFG = replace(SimConfig(), num_objects=8)


def test_scenes_are_deterministic_per_seed_and_differ_between_seeds():
    a = shape_cluster_scene(CFG, np.random.default_rng(7))
    b = shape_cluster_scene(CFG, np.random.default_rng(7))
    c = shape_cluster_scene(CFG, np.random.default_rng(8))
    assert np.array_equal(a[1], b[1])
    assert json.dumps([s.to_dict() for s in a[0]]) == json.dumps([s.to_dict() for s in b[0]])
    assert not (len(a[1]) == len(c[1]) and np.allclose(a[1], c[1]))


def test_shapes_are_pressed_together_without_interpenetrating_inside_the_table():
    touching = 0
    for seed in range(12):
        specs, poses = shape_cluster_scene(CFG, np.random.default_rng(seed))
        assert 1 <= len(specs) <= CFG.num_objects and poses.shape == (len(specs), 7)
        limit = CFG.workspace_size / 2 - TIGHT_EDGE_CLEARANCE
        assert np.all(np.abs(poses[:, :2]) <= limit)
        assert all(d <= OVERLAP_TOLERANCE for *_, d in _object_overlaps(specs, poses))
        touching += len(_object_overlaps(specs, poses, margin=0.003)) > 0
    assert touching == 12  # every scene has a cluster, its neighbours within 2 mm


def test_the_family_settles_on_the_table_with_its_gym_id():
    env = gym.make("pushgrasp/ShapeClusters-v1").unwrapped
    assert env.sim_cfg.scene_family == "shape-clusters" and env.sim_cfg.num_objects == 8
    _, info = env.reset(seed=900_000)
    sc = env.scene
    assert sc.family == "shape-clusters" and not sc.boxes_only
    assert sc.in_workspace()[sc.active].all() and info["num_objects"] == len(sc.objects)
    again = make_family_env("shape-clusters")
    again.reset(seed=900_000)
    assert np.allclose(again.scene.block_positions(), sc.block_positions())
