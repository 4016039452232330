"""The antipodal test, the oracle that grasps only antipodally, and the tight scene family."""

import numpy as np
import pytest

from pushgrasp.agents import antipodal
from pushgrasp.agents.oracle import FreeSideOraclePolicy
from pushgrasp.config import SimConfig, replace
from pushgrasp.env import ClutterEnv
from pushgrasp.sim.families import blocked, tight_layout

CFG = SimConfig()


def _yaw_rot(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _tilt_rot(tilt: float) -> np.ndarray:  # about the block's y axis
    c, s = np.cos(tilt), np.sin(tilt)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def test_rejects_a_corner_grasp_of_a_cube_and_accepts_face_grasps():
    cube = np.array([[0.02, 0.02, 0.02]])
    yaws = np.array([0.0, np.deg2rad(15), np.deg2rad(25), np.pi / 4, np.pi / 2])
    ok = antipodal.antipodal(_yaw_rot(0.0)[None], cube, yaws, CFG)[0]
    assert ok.tolist() == [True, True, False, False, True]  # atan(0.35) = 19.3°
    # at μ = 1.5 (56°) the corner grasp would pass: the test is what refuses it
    assert antipodal.antipodal(_yaw_rot(0.0)[None], cube, yaws, CFG, mu=1.5)[0].all()


def _tilt_x_rot(tilt: float) -> np.ndarray:
    c, s = np.cos(tilt), np.sin(tilt)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def test_tilted_blocks_and_blocks_wider_than_the_opening_have_no_antipodal_grasp():
    yaws = np.linspace(-np.pi / 2, np.pi / 2, 64, endpoint=False)
    cube = np.array([[0.02, 0.02, 0.02]])
    tipped = antipodal.antipodal(_tilt_rot(np.deg2rad(35))[None], cube, yaws, CFG)[0]
    # tipped about its y axis: the ±y faces stay vertical and hold; the ±x faces lean 35°
    assert tipped[np.abs(np.sin(yaws)) > 0.99].all()
    assert not tipped[np.abs(np.cos(yaws)) > 0.95].any()
    both = _tilt_x_rot(np.deg2rad(35)) @ _tilt_rot(np.deg2rad(35))
    assert not antipodal.antipodal(both[None], cube, yaws, CFG).any()
    slightly = _tilt_x_rot(np.deg2rad(12)) @ _tilt_rot(np.deg2rad(12))
    assert antipodal.antipodal(slightly[None], cube, yaws, CFG).any()
    book = np.array([[0.05, 0.02, 0.02]])  # 10 cm long: only across its 4 cm
    ok = antipodal.antipodal(_yaw_rot(0.0)[None], book, yaws, CFG)[0]
    assert ok.any() and not ok[np.abs(np.cos(yaws)) > 0.99].any()


@pytest.mark.parametrize("half,yaw", [((0.01, 0.012, 0.015), 0.3), ((0.025, 0.015, 0.02), 0.8),
                                      ((0.0225, 0.0225, 0.02), 1.2), ((0.02, 0.025, 0.01), 2.5)])
def test_oracle_lifts_an_isolated_block_at_low_friction(half, yaw):
    sim = SimConfig(num_objects=1, block_friction=0.5,
                    gripper=replace(CFG.gripper, finger_friction=0.5))
    env = ClutterEnv(sim=sim)
    pose = [0.04, -0.03, half[2], np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
    obs, info = env.reset(seed=0, options={"scene": {"half_sizes": [half], "poses": [pose]}})
    oracle = FreeSideOraclePolicy(sim)
    _, _, terminated, _, info = env.step(oracle.act(obs, info))
    assert oracle.found and info["grasp_success"] and terminated


def test_blocked_sees_a_free_face_pair_and_a_flush_neighbour():
    cube = [0.0125, 0.0125, 0.02]
    halves = np.array([cube, cube])
    apart = np.array([[0.0, 0.0], [0.10, 0.0]])
    assert not blocked(halves, apart, 0, CFG)
    touching = np.array([[0.0, 0.0], [0.0255, 0.0]])  # 0.5 mm gap along x, free along y
    assert not blocked(halves, touching, 0, CFG)
    big = np.array([[0.024, 0.024, 0.02]] * 4)  # 4.8 cm cubes, 2 × 2, flush
    grid = np.array([[-0.0245, -0.0245], [0.0245, -0.0245], [-0.0245, 0.0245], [0.0245, 0.0245]])
    assert all(blocked(big, grid, i, CFG) for i in range(4))


@pytest.mark.parametrize("seed", [0, 1])
def test_every_tight_cluster_starts_with_no_clear_antipodal_grasp(seed):
    env = ClutterEnv(sim=SimConfig(scene_family="tight"))
    obs, info = env.reset(seed=seed)
    ids = info["blocks"]["ids"]
    clustered = env.scene.layout.cluster[ids] >= 0
    assert clustered.sum() >= 6
    exists = FreeSideOraclePolicy(env.sim_cfg).antipodal_grasp_exists(obs, info)
    assert not exists[clustered].any()
    # the generator's own check agrees on its layout, drawn again from the same seed
    layout = tight_layout(env.sim_cfg, np.random.default_rng(seed + 10))
    assert len(layout.half_sizes) == len(layout.poses) and (layout.gaps <= 0.002).all()
