"""Contact friction as the config names it, and per-episode physics randomisation."""

import mujoco
import numpy as np

from pushgrasp.config import SimConfig, replace
from pushgrasp.env import ClutterEnv
from pushgrasp.episode import run_episode
from pushgrasp.sim.scene import BlockSet, Scene


def _contact_frictions(scene: Scene) -> dict:
    """{kind: set of μ} over the current contacts, kind in finger-block, block-block,
    block-table."""
    m, d = scene.model, scene.data
    fingers, blocks = set(scene.finger_geoms), set(int(g) for g in scene._block_geom)
    table = m.geom("table").id
    out = {}
    for c in d.contact[: d.ncon]:
        g = {int(c.geom1), int(c.geom2)}
        kind = ("finger-block" if g & fingers and g & blocks else
                "block-table" if table in g and g & blocks else
                "block-block" if g <= blocks else None)
        if kind:
            out.setdefault(kind, set()).add(round(float(c.friction[0]), 6))
    return out


def _two_blocks_mid_grasp(sim: SimConfig) -> Scene:
    scene = Scene(sim)
    half = np.array([[0.02, 0.015, 0.02], [0.02, 0.015, 0.02]])
    scene.reset(np.random.default_rng(0), blocks=BlockSet(half, np.ones((2, 3))),
                poses=np.array([[0.0, 0.0, 0.02, 1, 0, 0, 0], [0.0, 0.0, 0.06, 1, 0, 0, 0]]))
    # fingers closed on the bottom block's long faces, without lifting
    d = scene.data
    d.qpos[:6] = [0.0, 0.0, 0.01, 0.0, 0.0, 0.0]
    d.ctrl[:6] = [0.0, 0.0, 0.01, 0.0, -0.01, -0.01]
    mujoco.mj_forward(scene.model, d)
    scene.step(50)
    return scene


def test_each_contact_has_the_friction_its_field_names():
    sim = SimConfig(num_objects=2, block_friction=0.45,
                    gripper=replace(SimConfig().gripper, finger_friction=0.9))
    got = _contact_frictions(_two_blocks_mid_grasp(sim))
    assert got["finger-block"] == {0.9}  # not max(0.9, 0.45): the fingers have priority
    assert got["block-table"] == {0.45} and got["block-block"] == {0.45}
    low = SimConfig(num_objects=2, block_friction=1.2,
                    gripper=replace(SimConfig().gripper, finger_friction=0.5))
    assert _contact_frictions(_two_blocks_mid_grasp(low))["finger-block"] == {0.5}


def test_default_physics_is_a_real_grippers():
    sim = SimConfig()
    assert sim.gripper.finger_friction <= 1.0 and sim.block_friction <= 0.8
    assert not sim.randomize_physics


def test_randomised_physics_is_deterministic_per_seed_in_range_and_recorded():
    sim = SimConfig(num_objects=3, randomize_physics=True)
    env = ClutterEnv(sim=sim)
    _, a = env.reset(seed=7)
    _, b = env.reset(seed=7)
    _, c = env.reset(seed=8)
    assert a["physics"] == b["physics"] != c["physics"]
    p = a["physics"]
    assert sim.finger_friction_range[0] <= p["finger_friction"] <= sim.finger_friction_range[1]
    assert sim.density_range[0] <= p["block_density"] <= sim.density_range[1]
    fg = env.scene.finger_geoms[0]
    _, a = env.reset(seed=7)
    assert env.scene.model.geom_friction[fg][0] == a["physics"]["finger_friction"]
    assert env.scene.model.actuator_forcerange[-1][1] == a["physics"]["finger_force"]
    # the same blocks and poses as without randomisation: the draw has its own stream
    plain = ClutterEnv(sim=replace(sim, randomize_physics=False))
    _, q = plain.reset(seed=7)
    assert np.allclose(q["blocks"]["half_sizes"], a["blocks"]["half_sizes"])
    assert q["physics"]["finger_friction"] == SimConfig().gripper.finger_friction

    class Still:
        def reset(self, seed):
            pass

        def act(self, obs, info):
            return {"primitive": 0, "pixel": np.array([0.0, 0.0]), "angle": np.array([0.0])}

    record = run_episode(ClutterEnv(sim=replace(sim, num_objects=1)), Still(), seed=7)
    assert record.physics["block_density"] == ClutterEnv(sim=replace(sim, num_objects=1)).reset(
        seed=7)[1]["physics"]["block_density"]


def test_randomised_density_sets_the_block_masses():
    sim = SimConfig(num_objects=2, randomize_physics=True)
    env = ClutterEnv(sim=sim)
    _, info = env.reset(seed=3)
    half = env.scene.blocks.half_sizes
    masses = env.scene.model.body_mass[env.scene._block_body]
    # (the MJCF writes half sizes to 10 µm, so the volume agrees to about 0.1%)
    assert np.allclose(masses, info["physics"]["block_density"] * 8 * half.prod(axis=1), rtol=0.01)
