"""The lookahead teacher that starts the push agent (train/push_teacher.py)."""

from pathlib import Path

import numpy as np
import pytest
import torch

from pushgrasp.agents.grasp import DualBranchGraspPolicy
from pushgrasp.config import ConfigError
from pushgrasp.env import ClutterEnv
from pushgrasp.geometry import decode_push_angle, direction_in_pixels
from pushgrasp.models.push import PushNets
from pushgrasp.train.push_teacher import (
    PushTeacherConfig,
    fit_push_nets,
    label_push,
    rotated,
    teacher_directions,
)


def test_a_quarter_turn_of_the_patch_turns_the_push_direction_by_90_degrees():
    phi = 0.4
    patch = np.zeros((1, 24, 24), np.float32)
    step = np.rint(12 + 8 * direction_in_pixels(phi)).astype(int)
    patch[0, step[0], step[1]] = 0.05  # a block 8 pixels from the centre along φ
    labels = {"patch": patch, "phi": np.array([[phi]]), "reward": np.array([[1.0]])}
    patches, codes, _ = rotated(labels)
    for p, c in zip(patches, codes):
        turned = decode_push_angle(c)
        where = np.argwhere(p > 0)[0]
        expect = np.rint(12 + 8 * direction_in_pixels(turned)).astype(int)
        # np.rot90 turns about the array's centre (11.5, 11.5): within a pixel
        assert np.abs(where - expect).max() <= 1


def test_the_teacher_scores_every_direction_on_copies_and_leaves_the_scene_alone():
    env = ClutterEnv(sim=PushTeacherConfig(objects=2, scene_family="pile").sim())
    obs, info = env.reset(seed=3)
    grasp = DualBranchGraspPolicy()
    grasp.reset(3)
    pixel = grasp.decide(obs["heightmap"]).pixel
    before = env.scene.block_positions().copy()
    cfg = PushTeacherConfig(directions=4, candidates=2)
    phi, r, actions = label_push(env, obs, info, pixel, grasp, cfg)
    again = label_push(env, obs, info, pixel, grasp, cfg)
    assert np.allclose(phi, teacher_directions(4)) and len(actions) == 4
    assert {int(a["primitive"]) for a in actions} == {1}
    assert np.all((r >= 0) & (r <= 1)) and np.array_equal(r, again[1])  # same copies, same scores
    assert np.array_equal(env.scene.block_positions(), before)  # the real scene never moved
    moved = [np.abs(blocks_after(env, a) - before).max() for a in actions]
    assert max(moved) > 0.02  # while the trial pushes did move a block


def blocks_after(env, action):
    import copy

    trial = copy.deepcopy(env)
    trial.step(action)
    return trial.scene.block_positions()


def test_the_fitted_actor_pushes_where_the_labels_say():
    rng = np.random.default_rng(0)
    n, best = 8, 1.0
    patch = np.zeros((n, 24, 24), np.float32)
    patch[:, :, :12] = rng.uniform(0.02, 0.05, size=(n, 24, 12))  # blocks on the left half
    phis = np.tile(teacher_directions(8), (n, 1))
    reward = np.exp(-4 * (1 - np.cos(phis - best)))  # best pushed along φ = 1 rad
    cfg = PushTeacherConfig(epochs=100, batch_size=64)  # at 40, 2 of 5 torch seeds fell short
    torch.manual_seed(0)
    nets = PushNets()
    fit = fit_push_nets(nets, {"patch": patch, "phi": phis, "reward": reward}, cfg)
    assert fit["pairs"] == n * 8 * 4
    phi, _ = nets.direction(patch[0])
    assert abs(np.angle(np.exp(1j * (phi - best)))) < np.radians(30)


def test_a_bad_teacher_config_names_its_field():
    with pytest.raises(ConfigError, match="directions"):
        PushTeacherConfig(directions=1).validate()
    with pytest.raises(ConfigError, match="seed"):
        PushTeacherConfig(seed_start=899_990, episodes=20).validate()


def test_a_label_source_names_its_family_episodes_and_first_seed():
    from pushgrasp.train.push_teacher import parse_source

    assert parse_source("shape-clusters:700") == ("shape-clusters", 700, 800_000)
    assert parse_source("mixture:150:800200") == ("mixture", 150, 800_200)
    with pytest.raises(ConfigError, match="--label"):
        parse_source("shape-clusters")
    with pytest.raises(ConfigError, match="--label"):
        parse_source("pile:many")


def test_several_sources_are_labelled_apart_and_fitted_together(tmp_path, monkeypatch):
    import pushgrasp.train.push_teacher as pt
    from pushgrasp.weights import load_card, shipped

    calls, grasp = [], str(shipped("grasp_for_push"))

    def fake_labels(cfg, grasp, progress=True):  # one labelled push per source, seeded apart
        calls.append((cfg.scene_family, cfg.mixture_weights))
        return {"patch": np.zeros((1, 24, 24), np.float32), "phi": teacher_directions(8)[None],
                "reward": np.full((1, 8), 0.5), "seed": np.array([cfg.seed_start])}

    monkeypatch.setattr(pt, "collect_labels", fake_labels)
    cfg = PushTeacherConfig(epochs=1, threads=0,  # 0: leave torch's thread count as it is
                            mixture_weights=(0.1, 0.15, 0.25, 0.25, 0.25, 0.0))
    sources = [("shape-clusters", 3, 800_000), ("mixture", 2, 800_100)]
    out = tmp_path / "push.safetensors"
    pt.run_push_teacher(grasp, str(out), cfg, str(tmp_path / "run"),
                        progress=False, sources=sources)
    # the mixture weights reach the mixture source only
    assert calls == [("shape-clusters", None), ("mixture", cfg.mixture_weights)]
    card = load_card(out)
    assert [s["family"] for s in card["data"]["sources"]] == ["shape-clusters", "mixture"]
    assert card["data"]["pushes"] == 2 and card["metrics"]["fit"]["pairs"] == 2 * 8 * 4
    assert "Trained on 'shape-clusters', 'mixture' scenes of 25 objects" in card["limitations"][2]
    pt.run_push_teacher(grasp, str(out), cfg, str(tmp_path / "run"),
                        progress=False, sources=sources)
    assert len(calls) == 2  # a rerun reuses each source's stored labels
    moved = tmp_path / "moved.safetensors"  # the same weights elsewhere keep their labels
    moved.write_bytes(Path(grasp).read_bytes())
    pt.run_push_teacher(str(moved), str(out), cfg, str(tmp_path / "run"),
                        progress=False, sources=sources)
    assert len(calls) == 2
    pt.run_push_teacher(str(shipped("pretrained")), str(out), cfg, str(tmp_path / "run"),
                        progress=False, sources=sources[:1])  # other weights: labelled anew
    assert len(calls) == 3


def test_the_grasp_label_executes_the_next_grasp_on_each_copy():
    cfg = PushTeacherConfig(objects=1, scene_family="pile", directions=4, candidates=2,
                            label="grasp")
    env = ClutterEnv(sim=cfg.sim())
    obs, info = env.reset(seed=3)
    grasp = DualBranchGraspPolicy()
    grasp.reset(3)
    pixel = grasp.decide(obs["heightmap"]).pixel
    before = env.scene.block_positions().copy()
    _, r, _ = label_push(env, obs, info, pixel, grasp, cfg)
    assert set(np.unique(r)) <= {0.0, 1.0}
    assert r.max() == 1.0  # a lone block pushed 10 cm is still picked up after some push
    assert np.array_equal(env.scene.block_positions(), before) and env._counts["successes"] == 0


def test_an_unknown_teacher_label_is_refused():
    with pytest.raises(ConfigError, match="label"):
        PushTeacherConfig(label="reward").validate()


def test_the_teacher_refuses_the_held_out_family_and_test_seeds():
    with pytest.raises(ConfigError, match="held-out"):
        PushTeacherConfig(scene_family="novel-heldout").validate()
    with pytest.raises(ConfigError, match="seed"):
        PushTeacherConfig(seed_start=1_000_000).validate()


def test_a_push_that_ends_the_episode_scores_0_under_the_grasp_label():
    cfg = PushTeacherConfig(objects=1, scene_family="pile", directions=2, candidates=2,
                            label="grasp")
    env = ClutterEnv(sim=cfg.sim())
    obs, info = env.reset(seed=3)
    env.max_actions = 1  # the push is the episode's last action
    grasp = DualBranchGraspPolicy()
    grasp.reset(3)
    _, r, actions = label_push(env, obs, info, grasp.decide(obs["heightmap"]).pixel, grasp, cfg)
    assert np.array_equal(r, [0.0, 0.0]) and len(actions) == 2  # one action per direction


def test_the_grasp_label_over_two_grasps_counts_the_share_that_hold():
    cfg = PushTeacherConfig(objects=2, scene_family="pile", directions=4, candidates=2,
                            label="grasp", grasps=2)
    env = ClutterEnv(sim=cfg.sim())
    obs, info = env.reset(seed=3)
    grasp = DualBranchGraspPolicy()
    grasp.reset(3)
    _, r, _ = label_push(env, obs, info, grasp.decide(obs["heightmap"]).pixel, grasp, cfg)
    assert set(np.unique(r)) <= {0.0, 0.5, 1.0}
    assert r.max() == 1.0  # two blocks on the table: after some push both grasps hold
    one = PushTeacherConfig(objects=1, scene_family="pile", directions=4, candidates=2,
                            label="grasp", grasps=2)
    env = ClutterEnv(sim=one.sim())
    obs, info = env.reset(seed=3)
    _, r, _ = label_push(env, obs, info, grasp.decide(obs["heightmap"]).pixel, grasp, one)
    assert r.max() == 0.5  # one block: the episode ends after its grasp, one of two counted


def test_a_grasp_horizon_below_one_is_refused():
    with pytest.raises(ConfigError, match="grasps"):
        PushTeacherConfig(grasps=0).validate()


def test_the_teacher_pushes_from_the_next_proposals_pixels_too():
    from pushgrasp.train.push_teacher import push_sources

    env = ClutterEnv(sim=PushTeacherConfig(objects=3, scene_family="pile").sim())
    obs, _ = env.reset(seed=3)
    grasp = DualBranchGraspPolicy()
    grasp.reset(3)
    first = grasp.decide(obs["heightmap"])
    decision = {"pixel": first.pixel, "patch": first.patch}
    assert len(push_sources(grasp, obs["heightmap"], decision, 1)) == 1
    sources = push_sources(grasp, obs["heightmap"], decision, 3)
    pixels = [tuple(int(v) for v in p) for p, _ in sources]
    assert pixels[0] == tuple(int(v) for v in first.pixel) and len(set(pixels)) == len(pixels) > 1
    assert all(patch.shape == first.patch.shape for _, patch in sources)
    with pytest.raises(ConfigError, match="pixels"):
        PushTeacherConfig(pixels=0).validate()
