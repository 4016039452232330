"""The antipodal test on objects of any convex parts, its equivalence with the box test, the
free-side oracle on object scenes, and grasps on shapes in the simulator."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pushgrasp.agents import antipodal, clearance
from pushgrasp.agents.oracle import FreeSideOraclePolicy
from pushgrasp.agents.pad_contact import object_centroid, posed_hulls
from pushgrasp.config import GripperConfig, SimConfig
from pushgrasp.env import ClutterEnv, make_family_env
from pushgrasp.geometry import pixel_to_world
from pushgrasp.sim import shapes
from pushgrasp.sim.families import FIT_MARGIN
from pushgrasp.sim.objects import ObjectSpec, parse_object, quat_to_rot

CFG = SimConfig()
YAWS = clearance.angles()
CENTRE = pixel_to_world(np.array([50, 50]), CFG)  # the centre of pixel (50, 50)


def _random_box(rng, tilted: bool):
    half = rng.uniform(0.01, 0.035, 3)
    rot = Rotation.from_euler("z", rng.uniform(0, np.pi)).as_matrix()
    if tilted:
        rot = Rotation.from_quat(rng.normal(size=4)).as_matrix()
    return half, rot


def test_the_general_test_is_the_box_test_on_boxes_when_the_pads_span_the_block():
    rng = np.random.default_rng(0)
    passed = 0
    for k in range(120):
        half, rot = _random_box(rng, tilted=k % 2 == 0)
        pos = np.r_[rng.uniform(-0.2, 0.2, 2), 0.05]
        hulls = posed_hulls(ObjectSpec.from_box(half), pos, rot)
        ok, angle = antipodal.pad_grasps(hulls, pos[None, :2], np.array([-1.0]), YAWS, CFG,
                                         pad_width=4.0, pad_height=4.0)
        box = antipodal.antipodal(rot[None], half[None], YAWS, CFG)[0]
        assert ok[:, 0].tolist() == box.tolist()
        np.testing.assert_allclose(angle[:, 0], antipodal.face_angles(rot[None], YAWS)[0],
                                   atol=1e-6)
        passed += box.sum()
    assert 100 < passed < 120 * len(YAWS) / 2  # both answers are common


def test_at_the_real_pads_a_centre_grasp_on_a_box_agrees_with_the_box_test():
    """The same face angles inside the cone, and every grasp the box test takes. The width is
    taken between the contacts in the pads' 2 cm strip and band, so a block whose corners pass
    beside the fingers, too wide overall, may fit there: the only difference. Outside the cone
    a narrow pad may meet another face than the nearest one (a larger angle, refused too)."""
    rng = np.random.default_rng(1)
    g = CFG.gripper
    for k in range(60):
        half, rot = _random_box(rng, tilted=False)
        if k % 3 == 0:
            rot = rot @ Rotation.from_euler("x", rng.uniform(-0.4, 0.4)).as_matrix()
        spec = ObjectSpec.from_box(half)
        low, top = spec.extent_z(rot)
        pos = np.r_[0.0, 0.0, -low]
        tip = max(pos[2] + top - g.grasp_depth, g.min_tip_height)
        ok, angle = antipodal.pad_grasps(posed_hulls(spec, pos, rot), pos[None, :2],
                                         np.array([tip]), YAWS, CFG)
        box = antipodal.antipodal(rot[None], half[None], YAWS, CFG)[0]
        face = antipodal.face_angles(rot[None], YAWS)[0]
        inside = face <= antipodal.cone_angle()
        np.testing.assert_allclose(angle[inside, 0], face[inside], atol=1e-6)
        assert (angle[:, 0] >= face - 1e-6).all()  # never a better normal than the nearest face
        assert not (box & ~ok[:, 0]).any()
        wide = antipodal.widths(rot[None], half[None], YAWS)[0] > g.max_opening - 2 * FIT_MARGIN
        assert (ok[:, 0] == box | (inside & wide & ok[:, 0])).all()  # differ only in width


def _spec(d: dict, pose) -> tuple[ObjectSpec, np.ndarray, np.ndarray]:
    p = np.asarray(pose, dtype=np.float64)
    return parse_object(d), p[:3], quat_to_rot(p[3:])


def _test_at(d: dict, pose, xy, tip, yaws):
    spec, pos, rot = _spec(d, pose)
    return antipodal.pad_grasps(posed_hulls(spec, pos, rot), np.atleast_2d(xy),
                                np.atleast_1d(tip), np.atleast_1d(yaws), CFG)


def test_a_standing_cylinder_is_antipodal_across_its_diameter_at_every_yaw():
    ok, angle = _test_at(shapes.cylinder(0.025, 0.06), [0, 0, 0.03, 1, 0, 0, 0], [0, 0], 0.04,
                         YAWS)
    assert ok.all() and np.degrees(angle).max() < 180 / 32 + 1e-6  # the hull's facet spacing
    off, _ = _test_at(shapes.cylinder(0.025, 0.06), [0, 0, 0.03, 1, 0, 0, 0], [0, 0.02], 0.04,
                      0.0)  # the pads' edges meet the side 24° off the closing axis
    assert not off.any()


def test_a_lying_prism_refuses_its_sloped_faces_and_takes_its_end_faces():
    d = shapes.prism(0.05, 0.05 * np.sqrt(3) / 2, 0.045)  # equilateral: normals 30° off level
    ok, angle = _test_at(d, [0, 0, 0.0217, 1, 0, 0, 0], [0, 0], 0.0233, [0.0, np.pi / 2])
    assert ok[:, 0].tolist() == [False, True]
    assert np.degrees(angle[:, 0]) == pytest.approx([30.0, 0.0], abs=0.01)  # dims in 0.01 mm


def test_an_arch_is_antipodal_across_a_leg_and_a_sphere_through_its_centre():
    arch = shapes.arch(0.09, 0.045, 0.05, 0.045, 0.025)
    ok, _ = _test_at(arch, [0, 0, 0.025, 1, 0, 0, 0], [[0.035, 0], [0.035, 0]], 0.03,
                     [np.pi / 2, 0.0])
    assert ok[:, 0].tolist() == [True, False]  # across the leg's depth; not along 9 cm
    ball = {"parts": [{"type": "sphere", "size": [0.024]}]}
    ok, angle = _test_at(ball, [0, 0, 0.024, 1, 0, 0, 0], [0, 0], 0.028, YAWS)
    assert ok.all() and np.degrees(angle).max() < 12  # contacts 4 mm above the equator


def test_a_centroid_is_the_centre_of_mass_of_the_parts():
    spec, _, _ = _spec(shapes.prism(0.06, 0.03, 0.05), [0, 0, 0.015, 1, 0, 0, 0])
    np.testing.assert_allclose(object_centroid(spec), [0, 0, -0.015 + 0.01], atol=1e-9)


BOX_ORACLE = [
    ["pile", 3, 49, 49, 0.9817476868629456, True], ["pile", 3, 61, 49, -0.5890486240386963, True],
    ["pile", 3, 56, 70, 0.9817476868629456, True], ["pile", 3, 53, 35, -0.9817476868629456, True],
    ["pile", 4, 54, 38, 1.1780972480773926, True], ["pile", 4, 42, 53, 1.3744467496871948, True],
    ["pile", 4, 46, 47, 0.0, True], ["pile", 4, 55, 59, -1.1780972480773926, True],
    ["packed", 3, 45, 32, 0.9817476868629456, True],
    ["packed", 3, 22, 18, 0.9817476868629456, True],
    ["packed", 3, 44, 56, -0.19634954631328583, True],
    ["packed", 3, 79, 69, 0.9817476868629456, True],
    ["packed", 4, 43, 84, -1.3744467496871948, True],
    ["packed", 4, 29, 64, -0.39269909262657166, True],
    ["packed", 4, 78, 42, -0.7853981852531433, False],
    ["packed", 4, 56, 49, -0.19634954631328583, True]]
"""The oracle's actions on branch issue19-integrate, before the any-shape test (10 blocks), at
that branch's finger damping of 25 N·s/m (a fallback grasp's outcome depends on the close)."""


def test_the_oracle_acts_on_box_scenes_exactly_as_before():
    rows = []
    for family in ("pile", "packed"):
        env = make_family_env(family, SimConfig(gripper=GripperConfig(finger_damping=25.0)),
                              num_objects=10)
        oracle = FreeSideOraclePolicy(env.sim_cfg)
        for seed in (3, 4):
            obs, info = env.reset(seed=seed)
            for _ in range(4):
                a = oracle.act(obs, info)
                rows.append([family, seed, int(a["pixel"][0]), int(a["pixel"][1]),
                             float(np.asarray(a["angle"]).reshape(-1)[0]), oracle.found])
                obs, _, term, trunc, info = env.step(a)
                if term or trunc:
                    break
    assert rows == BOX_ORACLE


def _scene(*objects) -> dict:
    return {"objects": [{**d, "pose": list(p)} for d, p in objects]}


@pytest.fixture(scope="module")
def env():
    return ClutterEnv(num_objects=1)


def _grasp(env, scene: dict, pixel, yaw: float):
    """(test's verdict, lifted) for one grasp on a fresh scene."""
    obs, info = env.reset(seed=0, options={"scene": scene})
    b, hm = info["blocks"], obs["heightmap"]
    r, c = pixel
    ok, _ = antipodal.pad_grasps(posed_hulls(b["objects"][0], b["pos"][0], b["rot"][0]),
                                 pixel_to_world(np.array([[r, c]]), CFG),
                                 clearance.tip_heights(hm[[r], [c]], CFG), np.array([yaw]), CFG)
    _, _, _, _, after = env.step({"primitive": 0, "pixel": np.array(pixel, dtype=float),
                                  "angle": np.array([yaw])})
    return bool(ok[0, 0]), after["grasp_success"]


@pytest.mark.parametrize("name, obj, z, pixel, yaw, expected", [
    ("cylinder", shapes.cylinder(0.025, 0.06), 0.03, (50, 50), 0.3, (True, True)),
    ("arch leg", shapes.arch(0.09, 0.045, 0.05, 0.045, 0.025), 0.025, (50, 57), np.pi / 2,
     (True, True)),
    ("sphere", {"parts": [{"type": "sphere", "size": [0.024]}]}, 0.024, (50, 50), 0.4,
     (True, True)),
    ("prism ends", shapes.prism(0.06, 0.03, 0.05), 0.015, (50, 50), np.pi / 2, (True, True)),
    ("prism slopes", shapes.prism(0.06, 0.03, 0.05), 0.015, (50, 50), 0.0, (False, False)),
])
def test_the_simulator_agrees_with_the_test(env, name, obj, z, pixel, yaw, expected):
    """Lifted where the test says antipodal; the 45° slopes of a prism slip out of the pads."""
    scene = _scene((obj, [CENTRE[0], CENTRE[1], z, 1, 0, 0, 0]))
    assert _grasp(env, scene, pixel, yaw) == expected


def test_the_oracle_clears_a_scene_of_shapes_and_knows_when_no_grasp_holds(env):
    from pushgrasp.episode import successful_grasps

    scene = _scene((shapes.cylinder(0.022, 0.05), [-0.06, 0.0, 0.025, 1, 0, 0, 0]),
                   (shapes.arch(0.09, 0.045, 0.05, 0.045, 0.025), [0.06, 0.0, 0.025, 1, 0, 0, 0]),
                   (shapes.prism(0.06, 0.03, 0.05), [0.0, 0.08, 0.015, 1, 0, 0, 0]))
    oracle = FreeSideOraclePolicy(env.sim_cfg)
    hms, pix, yaws, actions, successes, blocked = successful_grasps(
        env, oracle, 0, options={"scene": scene})
    assert successes == 3 and len(hms) == 3 and not blocked[0]
    # an equilateral prism too long to close along: no grasp inside the cone anywhere
    long_prism = shapes.prism(0.05, 0.05 * np.sqrt(3) / 2, 0.08)
    obs, info = env.reset(seed=0, options={"scene": _scene(
        (long_prism, [CENTRE[0], CENTRE[1], 0.0217, 1, 0, 0, 0]))})
    oracle.act(obs, info)
    assert not oracle.found
    assert not oracle.antipodal_grasp_exists(obs, info).any()
