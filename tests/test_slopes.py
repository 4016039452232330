"""Sloping sides: a triangular prism on its base shows the camera a ridge whose bounding
rectangle looks like a box's top; closing across it presses the slopes and slips, so the grasp
agent closes along the ridge, across the prism's end faces, and lifts it."""

import numpy as np
import pytest

from pushgrasp.agents import make_policy
from pushgrasp.agents.face_align import ramps, top_surface
from pushgrasp.config import SimConfig
from pushgrasp.env import ClutterEnv
from pushgrasp.geometry import pixel_to_world, wrap_half_turn
from pushgrasp.sim import shapes

CFG = SimConfig()
CENTRE = pixel_to_world(np.array([50, 50]), CFG)
PRISM = shapes.prism(0.08, 0.04, 0.05)
"""Base 8 cm along x (wider than the 6.5 cm opening at the table, its ridge narrow), 4 cm high,
5 cm deep along y between two vertical triangular end faces: slopes of 45°."""
Z = 0.02
"""Its origin's height, resting on its base."""


@pytest.fixture(scope="module")
def env():
    return ClutterEnv(num_objects=1)


def _reset(env, obj, z: float, yaw: float = 0.0):
    pose = [CENTRE[0], CENTRE[1], z, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
    obs, info = env.reset(seed=0, options={"scene": {"objects": [{**obj, "pose": pose}]}})
    return obs["heightmap"], info


@pytest.mark.parametrize("yaw", [0.0, 0.6])
def test_the_ridge_ramps_across_and_has_walls_along(env, yaw):
    hm, info = _reset(env, PRISM, Z, yaw)
    pts = top_surface(hm, info["blocks"]["pixel"][0])
    assert ramps(hm, pts, yaw, CFG)  # across the ridge: the slopes
    assert not ramps(hm, pts, yaw + np.pi / 2, CFG)  # along it: the end faces, walls


def test_a_box_of_the_prisms_size_has_walls_both_ways(env):
    hm, info = _reset(env, shapes.brick(0.05, 0.045, 0.04), 0.02)
    pts = top_surface(hm, info["blocks"]["pixel"][0])
    assert not ramps(hm, pts, 0.0, CFG) and not ramps(hm, pts, np.pi / 2, CFG)


@pytest.mark.parametrize("yaw", [np.radians(20), np.radians(45)])
def test_the_grasp_agent_closes_across_the_prisms_ends_and_lifts_it(env, yaw):
    """At these yaws the shipped angle actor proposes to close across the ridge, and with
    slopes=False the grasp agent does so and the prism slips out."""
    hm, info = _reset(env, PRISM, Z, yaw)
    policy = make_policy("grasp", sim=CFG)
    policy.reset(0)
    action = policy.act({"heightmap": hm}, info)
    theta = float(np.asarray(action["angle"]).reshape(-1)[0])
    assert abs(float(wrap_half_turn(theta - yaw - np.pi / 2))) < np.radians(10)
    *_, after = env.step(action)
    assert after["grasp_success"]
