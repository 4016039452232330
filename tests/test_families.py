"""Scene families: deterministic per seed, blocks apart and on the table, packed gaps in range."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import pushgrasp  # noqa: F401  (registers the Gymnasium ids)
from pushgrasp.config import ConfigError, SimConfig
from pushgrasp.env import ClutterEnv
from pushgrasp.sim.families import dense_half_sizes, packed_layout

FAMILIES = ("pile", "dense", "packed", "mixture")


def family_env(family: str, n: int = 25) -> ClutterEnv:
    return ClutterEnv(sim=dataclasses.replace(SimConfig(), scene_family=family, num_objects=n))


@pytest.mark.parametrize("family", FAMILIES)
def test_family_is_deterministic_per_seed(family):
    n = 25 if family in ("packed", "mixture") else 8  # drops of 8 keep the test fast
    a, b = family_env(family, n), family_env(family, n)
    hm_a = a.reset(seed=123)[0]["heightmap"]
    hm_b = b.reset(seed=123)[0]["heightmap"]
    assert np.array_equal(hm_a, hm_b) and a.scene.family == b.scene.family
    assert not np.array_equal(hm_a, a.reset(seed=124)[0]["heightmap"])


@pytest.mark.parametrize("family", ("dense", "packed"))
def test_family_blocks_start_apart_and_on_the_table(family):
    env = family_env(family, 12)
    for seed in (1, 2):
        _, info = env.reset(seed=seed)
        scene = env.scene
        assert info["num_objects"] == scene.active.sum() > 0
        assert scene.in_workspace()[scene.active].all()
        d = scene.data
        # no two blocks interpenetrate by more than a millimetre
        for c in d.contact[: d.ncon]:
            assert c.dist > -1e-3
        if family == "packed":  # placed flat on the table: centre at half height
            z = scene.block_positions()[scene.active, 2]
            assert np.allclose(z, scene.blocks.half_sizes[scene.active, 2], atol=2e-3)


def test_packed_clusters_touch_within_the_gap_range():
    cfg = SimConfig()
    for seed in range(5):
        layout = packed_layout(cfg, np.random.default_rng(seed))
        k = len(layout.half_sizes)
        assert 10 <= k <= 25 and (layout.cluster == -1).sum() <= 3
        assert np.all((layout.gaps >= 0) & (layout.gaps <= cfg.packed_max_gap))
        for i in np.flatnonzero(layout.cluster >= 0):
            same = np.flatnonzero((layout.cluster == layout.cluster[i]) & (np.arange(k) != i))
            yaw = 2 * np.arctan2(layout.poses[i, 6], layout.poses[i, 3])
            rot = np.array([[np.cos(yaw), np.sin(yaw)], [-np.sin(yaw), np.cos(yaw)]])
            gaps = []
            for j in same:  # separation of the two footprints along the cluster's axes
                d = np.abs(rot @ (layout.poses[j, :2] - layout.poses[i, :2]))
                sep = d - layout.half_sizes[i, :2] - layout.half_sizes[j, :2]
                assert sep.max() > -1e-9, "blocks of a cluster overlap"
                if sep.min() < 0:  # side by side: the gap is the separation across
                    gaps.append(sep.max())
            if len(same):
                assert min(gaps) <= cfg.packed_max_gap + 1e-9, "a cluster block has no neighbour"


def test_dense_blocks_fit_the_opening_on_every_face():
    cfg = SimConfig()
    sides = 2 * dense_half_sizes(cfg, np.random.default_rng(0))
    assert sides.shape == (25, 3) and sides.max() <= cfg.dense_max_side + 1e-12
    assert sides.max() > cfg.block_max_side  # some blocks are longer than pile blocks
    assert np.all((sides > cfg.block_max_side).sum(axis=1) <= 1)


def test_mixture_draws_every_family_and_gym_ids_pick_theirs():
    env = family_env("mixture")
    seen = set()
    for seed in range(16):
        env.scene.reset(np.random.default_rng(seed))
        seen.add(env.scene.family)
    assert seen == {"pile", "dense", "packed", "tight"}
    assert gym.make("pushgrasp/Tight-v1").unwrapped.sim_cfg.scene_family == "tight"
    packed = gym.make("pushgrasp/Packed-v1").unwrapped
    assert packed.sim_cfg.scene_family == "packed"
    assert gym.make("pushgrasp/Clutter-v1").unwrapped.sim_cfg.scene_family == "pile"


def test_bad_family_settings_name_the_field():
    with pytest.raises(ConfigError, match="scene_family"):
        SimConfig(scene_family="heap").validate()
    with pytest.raises(ConfigError, match="mixture_weights"):
        SimConfig(mixture_weights=(0.0, 0.0, 0.0, 0.0)).validate()
    with pytest.raises(ConfigError, match="packed_max_gap"):
        SimConfig(packed_max_gap=0.02).validate()


def test_a_tight_scene_with_fewer_blocks_than_any_cluster_holds_loose_blocks():
    from pushgrasp.sim.families import tight_layout

    for k in (1, 2):
        layout = tight_layout(SimConfig(num_objects=k, scene_family="tight").validate(),
                              np.random.default_rng(0))
        assert 1 <= len(layout.half_sizes) <= k and (layout.cluster == -1).all()
