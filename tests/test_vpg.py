"""VPG baseline: rotation convention, action mapping, change reward, replay, training + resume."""

import json

import numpy as np
import pytest
import torch
from conftest import yaw_quat
from torch import nn
from torch.nn import functional as F

from pushgrasp.baselines.vpg import policy as vpg
from pushgrasp.baselines.vpg.policy import (
    GRASP,
    PUSH,
    VPGNets,
    VPGPolicy,
    changed_pixels,
    grasp_angle,
    push_angle,
    rotate_maps,
    rotation_yaw,
)
from pushgrasp.baselines.vpg.train import (
    VPGTrainConfig,
    replay_memory,
    run_vpg_training,
    sample_opposite,
    scene_changed,
    vpg_reward,
)
from pushgrasp.config import SimConfig
from pushgrasp.geometry import direction_in_pixels, world_to_pixel_index
from pushgrasp.models import vpg as vpg_nets


def test_rotation_indices_map_to_world_yaws():
    assert rotation_yaw(4) == pytest.approx(np.pi / 2)
    assert grasp_angle(2) == pytest.approx(np.pi / 4)
    assert grasp_angle(10) == pytest.approx(np.pi / 4)  # half a turn later: the same grasp
    assert grasp_angle(14) == pytest.approx(-np.pi / 4)
    assert grasp_angle(12) == pytest.approx(-np.pi / 2)
    assert push_angle(12) == pytest.approx(-np.pi / 2)
    assert push_angle(8) == pytest.approx(-np.pi)


@pytest.mark.parametrize("k", [0, 1, 3, 4, 6, 9, 13])
def test_input_rotation_puts_world_yaw_along_plus_x(k):
    """A point 20 px from the centre in world direction ψ_k appears on the +column axis."""
    n = vpg_nets.PADDED
    c = (n - 1) / 2
    dr, dc = direction_in_pixels(rotation_yaw(k)) * 20
    x = torch.zeros(1, 1, n, n)
    x[0, 0, int(round(c + dr)), int(round(c + dc))] = 1.0
    y = rotate_maps(x, torch.tensor([float(rotation_yaw(k))]))[0, 0].numpy()
    r, col = np.unravel_index(np.argmax(y), y.shape)
    assert abs(r - c) <= 1.5 and abs(col - (c + 20)) <= 1.5


def test_output_rotation_undoes_input_rotation():
    """A map turned by ψ and back by −ψ returns (away from the corners) to itself."""
    n = vpg_nets.PADDED
    rr, cc = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    smooth = torch.tensor(np.sin(rr / 9.0) + np.cos(cc / 7.0), dtype=torch.float32)[None, None]
    yaw = torch.tensor([float(rotation_yaw(3))])
    back = rotate_maps(rotate_maps(smooth, yaw), -yaw)
    inner = slice(n // 2 - 40, n // 2 + 40)
    assert torch.allclose(back[0, 0, inner, inner], smooth[0, 0, inner, inner], atol=0.02)


class LineDetector(nn.Module):
    """A rigged Q trunk: responds to a ridge lying along the canonical image's columns (+x)
    and against one lying across them; quarter-resolution output like QTrunk."""

    def __init__(self, length: int = 25):
        super().__init__()
        k = torch.zeros(1, 1, length, length)
        k[0, 0, length // 2, :] += 1.0
        k[0, 0, :, length // 2] -= 1.0
        self.register_buffer("k", k)

    def forward(self, x):
        return F.avg_pool2d(F.conv2d(x, self.k, padding=self.k.shape[-1] // 2), 4)


class RotationRig(nn.Module):
    """A rigged Q trunk that prefers one rotation: during a 16-rotation decision (rotations
    batched in order) only pass `k` scores, highest at the centre of the block it sees."""

    def __init__(self, k: int):
        super().__init__()
        self.k = k

    def forward(self, x):
        box = F.avg_pool2d(x, 9, stride=1, padding=4)
        scale = torch.zeros(x.shape[0], 1, 1, 1)
        scale[self.k] = 1.0
        return F.avg_pool2d(box, 4) * scale


def _bar_heightmap(pixel, yaw, length=40, width=3, height=0.04):
    hm = np.zeros((100, 100), dtype=np.float32)
    d = direction_in_pixels(yaw)
    n = direction_in_pixels(yaw + np.pi / 2)
    for t in np.linspace(-length / 2, length / 2, 4 * length):
        for w in np.linspace(-(width - 1) / 2, (width - 1) / 2, width):
            r, c = np.rint(np.asarray(pixel) + t * d + w * n).astype(int)
            hm[r, c] = height
    return hm


@pytest.mark.parametrize("k", [2, 5, 7])
def test_rigged_net_prefers_one_rotation_and_action_claims_its_yaw(k):
    """A ridge along world yaw ψ_k, off-centre: a grasp net that scores ridges along the
    canonical +x axis must choose rotation k (or k + 8) at the ridge, and the action's angle
    must be ψ_k (mod π) — input rotation, output rotation and action mapping agree."""
    nets = VPGNets()
    nets.grasp = LineDetector()
    pixel = (36, 60)
    hm = _bar_heightmap(pixel, rotation_yaw(k))
    policy = VPGPolicy(nets=nets, grasp_only=True, name="vpg-grasp-only")
    policy.reset(0)
    action = policy.act({"heightmap": hm}, {})
    d = policy.last_decision
    assert d["rotation"] % 8 == k % 8
    # on the ridge: within 2.5 px of its axis (the Q map is upsampled ×4 from a coarse grid,
    # so its maxima sit on a 4 px lattice) and within its length
    off = d["pixel"] - np.array(pixel)
    assert abs(off @ direction_in_pixels(rotation_yaw(k) + np.pi / 2)) <= 2.5
    assert abs(off @ direction_in_pixels(rotation_yaw(k))) <= 12
    assert int(action["primitive"]) == GRASP
    diff = (float(action["angle"][0]) - rotation_yaw(k) + np.pi / 2) % np.pi - np.pi / 2
    assert abs(diff) < 1e-5


def test_rigged_push_net_pushes_along_the_claimed_direction():
    """A push net scoring pixels just behind (−x of) a block in the canonical frame: the push
    chosen must start behind the block and travel towards it, along world direction ψ_k."""

    class Behind(nn.Module):
        def forward(self, x):  # high where the map rises 6 px ahead along +x (canonical)
            ahead = torch.roll(x, shifts=-6, dims=-1)
            return F.avg_pool2d(ahead - 3 * x, 4)

    nets = VPGNets()
    nets.push = Behind()
    nets.grasp = RotationRig(0)
    nets.grasp.k = 99  # no rotation scores: grasp Q = 0 everywhere, the push (positive) wins
    hm = np.zeros((100, 100), dtype=np.float32)
    centre = np.array([50, 50])
    hm[46:55, 46:55] = 0.03
    policy = VPGPolicy(nets=nets)
    policy.reset(0)
    nets.grasp = nn.Identity()
    nets.grasp.forward = lambda x: torch.zeros(x.shape[0], 1, x.shape[-2] // 4, x.shape[-1] // 4)
    action = policy.act({"heightmap": hm}, {})
    assert int(action["primitive"]) == PUSH
    phi = float(action["angle"][0])
    start = np.asarray(action["pixel"], dtype=float)
    to_block = centre - start
    assert np.dot(direction_in_pixels(phi), to_block / np.linalg.norm(to_block)) > 0.8
    assert phi == pytest.approx(push_angle(policy.last_decision["rotation"]))


@pytest.mark.parametrize("k, succeeds", [(3, True), (11, True), (7, False)])
def test_rigged_rotation_grasp_executes_at_claimed_yaw(k, succeeds):
    """Physics: a 3 × 7 cm block turned to ψ_3 = 67.5°. A net rigged to prefer rotation k
    grasps the block's centre with closing yaw ψ_k: rotations 3 and 11 close across the 3 cm
    side and lift it; rotation 7 closes across the 7 cm side (wider than the 6.5 cm
    opening) and fails — the executed yaw is the one the rotation claims."""
    from pushgrasp.env import ClutterEnv

    yaw = rotation_yaw(3)
    env = ClutterEnv(num_objects=1)
    xy = np.array([0.06, -0.05])
    obs, info = env.reset(seed=0, options={"scene": {
        "half_sizes": [[0.035, 0.015, 0.02]], "poses": [[*xy, 0.02, *yaw_quat(yaw - np.pi / 2)]]}})
    nets = VPGNets()
    nets.grasp = RotationRig(k)
    policy = VPGPolicy(nets=nets, grasp_only=True, name="vpg-grasp-only")
    policy.reset(0)
    action = policy.act(obs, info)
    assert policy.last_decision["rotation"] == k
    assert float(action["angle"][0]) == pytest.approx(grasp_angle(k))
    centre = world_to_pixel_index(xy, SimConfig())
    assert np.abs(np.asarray(action["pixel"]) - centre).max() <= 2  # 4 px lattice (×4 upsampling)
    _, _, _, _, info = env.step(action)
    assert info["grasp_success"] is succeeds


def test_push_change_reward_fires_on_moved_block_not_on_unchanged_scene(lone_block):
    from pushgrasp.env import ClutterEnv

    env = ClutterEnv(num_objects=1)
    obs, _ = env.reset(seed=0, options={"scene": {
        "half_sizes": [[0.015, 0.035, 0.02]], "poses": [[0.0, 0.0, 0.02, 1, 0, 0, 0]]}})
    before = obs["heightmap"]
    assert changed_pixels(before, before) == 0
    assert not scene_changed(before, before.copy())
    assert vpg_reward(PUSH, False, scene_changed(before, before.copy())) == 0.0
    # a push in an empty corner moves nothing
    far = world_to_pixel_index(np.array([-0.2, 0.2]), env.sim_cfg)
    obs, *_ = env.step({"primitive": 1, "pixel": far, "angle": [0.0]})
    assert not scene_changed(before, obs["heightmap"])
    # a push from 4 cm left of the block, towards +x, moves it by several cm
    start = world_to_pixel_index(np.array([-0.04, 0.0]), env.sim_cfg)
    obs, *_ = env.step({"primitive": 1, "pixel": start, "angle": [0.0]})
    n = changed_pixels(before, obs["heightmap"])
    assert n > 48
    assert scene_changed(before, obs["heightmap"])
    assert vpg_reward(PUSH, False, True) == 0.5
    assert vpg_reward(GRASP, True, True) == 1.0 and vpg_reward(GRASP, False, True) == 0.0
    # a successful grasp counts as a change even on an identical map
    assert scene_changed(before, before.copy(), grasp_success=True)


def test_replay_samples_opposite_outcome_and_prefers_surprise():
    r = replay_memory(50, 100)
    for i in range(20):
        r.add(heightmap=np.zeros((100, 100)), primitive=GRASP, rotation=0, pixel=[0, 0],
              reward=float(i % 2), label=float(i % 2), surprise=i / 20)
    r.add(heightmap=np.zeros((100, 100)), primitive=PUSH, rotation=0, pixel=[0, 0],
          reward=0.5, label=0.5, surprise=1.0)
    rng = np.random.default_rng(0)
    picks = [sample_opposite(r, GRASP, 1.0, rng) for _ in range(400)]
    assert all(r.data["reward"][j] == 1.0 and r.data["primitive"][j] == GRASP for j in picks)
    counts = np.bincount(picks, minlength=20)
    assert counts[19] > counts[1]  # highest surprise drawn more often than the lowest
    assert sample_opposite(r, PUSH, 0.0, rng) is None


def test_training_writes_weights_card_and_resumes(tmp_path):
    cfg = VPGTrainConfig(variant="vpg", steps=4, num_objects=2, checkpoint_every=2)
    out = tmp_path / "vpg.safetensors"
    card = run_vpg_training(cfg, out, tmp_path / "run", progress=False, command="test")
    assert out.is_file() and card["steps"] == 4 and card["wall_s"] > 0
    saved = json.loads(out.with_suffix(".json").read_text())
    assert saved["vpg_train_config"]["gamma"] == 0.5 and saved["command"] == "test"
    state = json.loads((tmp_path / "run" / "checkpoint-000000004" / "state.json").read_text())
    assert state["step"] == 4 and state["trainer"] == "vpg"
    cfg2 = VPGTrainConfig(variant="vpg", steps=6, num_objects=2, checkpoint_every=0)
    card2 = run_vpg_training(cfg2, out, tmp_path / "run", resume=True, progress=False)
    assert card2["steps"] == 6 and card2["wall_s"] >= card["wall_s"] and card2["resumes"] == 1
    with pytest.raises(ValueError, match="is a 'vpg' run"):
        run_vpg_training(VPGTrainConfig(variant="vpg-grasp-only", steps=8, num_objects=2),
                         out, tmp_path / "run", resume=True, progress=False)
    policy = vpg.build("vpg", weights=out)
    policy.reset(0)
    a = policy.act({"heightmap": np.zeros((100, 100), np.float32)}, {})
    assert int(a["primitive"]) in (0, 1)


def test_grasp_only_never_pushes_and_bad_input_is_rejected():
    policy = VPGPolicy(grasp_only=True, name="vpg-grasp-only")
    policy.reset(0)
    hm = _bar_heightmap((50, 50), 0.3)
    for _ in range(3):
        assert int(policy.act({"heightmap": hm}, {"primitive": 0})["primitive"]) == GRASP
    with pytest.raises(ValueError, match="heightmap"):
        policy.act({"heightmap": np.zeros((10, 10))}, {})
    with pytest.raises(ValueError, match="weights file"):
        vpg.build("vpg", weights="/nonexistent/vpg.safetensors")
    with pytest.raises(ValueError, match="variant"):
        VPGTrainConfig(variant="nope").validate()
    with pytest.raises(ValueError, match="optimizer"):
        VPGTrainConfig(optimizer="rmsprop").validate()


def test_push_that_changes_nothing_is_not_repeated():
    """A greedy push that leaves the heightmap unchanged is not chosen again at that pixel."""

    class Constant(nn.Module):
        def forward(self, x):
            return torch.ones(x.shape[0], 1, x.shape[-2] // 4, x.shape[-1] // 4)

    nets = VPGNets()
    nets.push = Constant()
    nets.grasp = Constant()
    nets.grasp.forward = lambda x: torch.zeros(x.shape[0], 1, x.shape[-2] // 4, x.shape[-1] // 4)
    hm = _bar_heightmap((50, 50), 0.0)
    policy = VPGPolicy(nets=nets)
    policy.reset(0)
    first = policy.act({"heightmap": hm}, {})
    second = policy.act({"heightmap": hm.copy()}, {"primitive": PUSH, "grasp_success": False})
    assert int(first["primitive"]) == int(second["primitive"]) == PUSH
    assert np.abs(np.asarray(first["pixel"]) - np.asarray(second["pixel"])).max() > 2
