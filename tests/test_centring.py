"""Grasp centring: the fingers are moved onto the middle of what they would close on."""

import numpy as np

from pushgrasp.agents import make_action
from pushgrasp.agents.centring import centre_grasp
from pushgrasp.config import SimConfig
from pushgrasp.env import ClutterEnv

CFG = SimConfig()
TILE = {"half_sizes": [[0.025, 0.025, 0.01]], "poses": [[0.0, 0.0, 0.01, 1, 0, 0, 0]]}


def _heightmap(scene):
    env = ClutterEnv(num_objects=len(scene["half_sizes"]))
    obs, info = env.reset(seed=0, options={"scene": scene})
    return env, obs["heightmap"], info["blocks"]["pixel"][0]


def test_off_centre_grasp_on_a_wide_tile_is_moved_onto_its_middle():
    _, hm, centre = _heightmap(TILE)
    off = centre + np.array([0, 3])  # 1.5 cm to +x, along the closing axis (θ = 0)
    moved = centre_grasp(hm, off, 0.0, CFG)
    assert abs(int(moved[1]) - int(centre[1])) <= 1 and moved[0] == off[0]
    # across the closing axis nothing moves
    assert np.array_equal(centre_grasp(hm, centre + np.array([3, 0]), 0.0, CFG),
                          centre + np.array([3, 0]))


def test_run_wider_than_the_opening_is_left_alone():
    two = {"half_sizes": [[0.025, 0.025, 0.01]] * 2,
           "poses": [[-0.0255, 0.0, 0.01, 1, 0, 0, 0], [0.0255, 0.0, 0.01, 1, 0, 0, 0]]}
    _, hm, centre = _heightmap(two)
    pixel = centre + np.array([0, 2])
    assert np.array_equal(centre_grasp(hm, pixel, 0.0, CFG), pixel)


def test_centring_turns_a_failing_grasp_on_a_wide_tile_into_a_lift():
    env, hm, centre = _heightmap(TILE)
    off = centre + np.array([0, 3])
    *_, info = env.step(make_action(0, off, 0.0))
    assert not info["grasp_success"]  # a finger landed on the tile's top
    env, hm, _ = _heightmap(TILE)
    *_, info = env.step(make_action(0, centre_grasp(hm, off, 0.0, CFG), 0.0))
    assert info["grasp_success"]
