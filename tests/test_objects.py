"""Objects of any convex parts (scene format 2): the parts' hulls, the ray-cast cameras against
MuJoCo's own ray casts, physics of a cylinder, the refusals, a format-2 file with a mesh, and
box scenes unchanged."""

import hashlib
import json

import mujoco
import numpy as np
import pytest
from scipy.spatial import Delaunay

from pushgrasp import scenes
from pushgrasp.config import GripperConfig, SimConfig, replace
from pushgrasp.env import ClutterEnv
from pushgrasp.geometry import pixel_centres, world_to_pixel_index
from pushgrasp.sim import rgbd_camera as rc
from pushgrasp.sim.camera import HeightmapCamera
from pushgrasp.sim.objects import ObjectSpec, Part, parse_object, quat_to_rot
from pushgrasp.sim.scene import BlockSet, Scene, build_mjcf

BOX_MJCF_SHA = "8f10699654a3a5f6049a70bb9a012745ce5fdfcc0ebed39d76c0c706e231e9dc"
"""sha256 of build_mjcf(SimConfig(), the BlockSet below) on main before objects existed, when
the fingers' damping was 25 N·s/m (PRE_V8_SIM)."""
PRE_V8_SIM = SimConfig(gripper=GripperConfig(finger_damping=25.0))


def _quat(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return (float(np.cos(angle / 2)), *map(float, np.sin(angle / 2) * axis))


def _every_type():
    """One object per part type (and a two-part compound), with their poses: apart, tilted."""
    rng = np.random.default_rng(3)
    specs = [
        ObjectSpec((Part("box", (0.02, 0.01, 0.015), (0.01, 0, 0), _quat([1, 2, 0], 0.4)),
                    Part("cylinder", (0.012, 0.02), (-0.01, 0, 0.01), _quat([0, 1, 1], 1.0)))),
        ObjectSpec((Part("sphere", (0.015,)),)),
        ObjectSpec((Part("ellipsoid", (0.02, 0.012, 0.01), quat=_quat([1, 0, 1], 0.7)),)),
        ObjectSpec((Part("capsule", (0.01, 0.02), quat=_quat([1, 1, 0], 1.1)),)),
        ObjectSpec((Part.mesh(rng.uniform(-0.02, 0.02, (15, 3)), (0, 0.005, 0),
                              _quat([0, 0, 1], 0.3)),)),
        ObjectSpec((Part("cylinder", (0.015, 0.01)),)),
    ]
    xy = [(-0.1, -0.1), (0.1, 0.1), (0.1, -0.1), (-0.1, 0.1), (0.0, 0.0), (0.0, 0.15)]
    poses = [[x, y, 0.06, *_quat([1, 0.3, 0.2], 0.5 * i)] for i, (x, y) in enumerate(xy)]
    return specs, np.array(poses)


def _placed(specs, poses, sim: SimConfig | None = None) -> Scene:
    """A scene with the objects held at their poses (no settling)."""
    scene = Scene(replace(sim or SimConfig(), num_objects=len(specs)))
    scene.reset(np.random.default_rng(0), objects=specs, poses=poses)
    scene._place(np.arange(len(specs)), poses)
    return scene


def _mujoco_heightmap(scene: Scene) -> np.ndarray:
    """Heights of MuJoCo's own mj_ray, straight down through every pixel centre (groups 0–2:
    the objects; static geoms, the table, left out)."""
    cfg = scene.cfg
    group = np.array([1, 1, 1, 0, 0, 0], dtype=np.uint8)
    geom = np.zeros(1, dtype=np.int32)
    out = np.zeros(cfg.heightmap_size ** 2)
    for k, (x, y) in enumerate(pixel_centres(cfg).reshape(-1, 2)):
        d = mujoco.mj_ray(scene.model, scene.data, np.array([x, y, 2.0]),
                          np.array([0.0, 0.0, -1.0]), group, 0, -1, geom)
        out[k] = 2.0 - d if d >= 0 else 0.0
    return out.reshape(cfg.heightmap_size, cfg.heightmap_size)


def test_box_mjcf_is_the_main_branch_text():
    blocks = BlockSet(np.array([[0.01, 0.02, 0.015], [0.025, 0.012, 0.02]]),
                      np.array([[0.1, 0.5, 0.9], [0.9, 0.2, 0.3]]))
    assert hashlib.sha256(build_mjcf(PRE_V8_SIM, blocks).encode()).hexdigest() == BOX_MJCF_SHA


def test_box_objects_are_simulated_as_blocks():
    specs = [ObjectSpec.from_box([0.02, 0.015, 0.01], (0.2, 0.4, 0.6))]
    scene = _placed(specs, np.array([[0, 0, 0.0101, 1, 0, 0, 0]]))
    assert scene.boxes_only and scene.blocks.half_sizes.shape == (1, 3)


def test_every_part_type_is_where_mujoco_casts_it():
    """The part ray-caster's heightmap equals MuJoCo's mj_ray at every pixel, for every part
    type, posed and tilted (the hull MuJoCo collides with is the one it casts)."""
    specs, poses = _every_type()
    scene = _placed(specs, poses)
    assert not scene.boxes_only
    ours = HeightmapCamera(scene.cfg).heightmap_parts(scene.active_parts())
    ref = _mujoco_heightmap(scene)
    assert (ours > 0).sum() > 150
    np.testing.assert_allclose(ours, ref, atol=1e-6)
    top = HeightmapCamera(scene.cfg).top_objects(scene.active_parts(), np.arange(len(specs)))
    assert set(np.unique(top)) == {-1, *range(len(specs))}


def test_mesh_top_matches_its_hull_computed_independently():
    """At pixels over a mesh object, the height is the top of the hull of its vertices (scipy's
    Delaunay point-in-hull test, bisected along the vertical)."""
    specs, poses = _every_type()
    scene = _placed(specs[4:5], poses[4:5])
    part = specs[4].parts[0]
    world = (part.vertices @ part.rot.T + part.pos) @ quat_to_rot(poses[4, 3:]).T + poses[4, :3]
    hull = Delaunay(world)
    hm = HeightmapCamera(scene.cfg).heightmap_parts(scene.active_parts())
    centres = pixel_centres(scene.cfg)
    zs = np.linspace(0, 0.2, 2001)
    for row, col in np.argwhere(hm > 0)[::7][:8]:
        x, y = centres[row, col]
        inside = hull.find_simplex(np.c_[np.full_like(zs, x), np.full_like(zs, y), zs]) >= 0
        lo = zs[inside].max()
        hi = lo + zs[1]
        for _ in range(40):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if hull.find_simplex([x, y, mid]) >= 0 else (lo, mid)
        assert abs(hm[row, col] - lo) < 1e-6


def test_settled_objects_show_their_tops():
    """After settling, each object's highest heightmap pixel is its hull's top (block_tops) to
    within the pixel sampling."""
    specs, poses = _every_type()
    scene = _placed(specs, poses)
    scene.settle(1.0)
    assert scene.active.all()
    hm = HeightmapCamera(scene.cfg).heightmap_parts(scene.active_parts())
    top = HeightmapCamera(scene.cfg).top_objects(scene.active_parts(), np.arange(len(specs)))
    for i, height in enumerate(scene.block_tops()):
        assert 0 <= height - hm[top == i].max() < 0.006, i


def test_ray_cast_path_agrees_with_the_box_path():
    env = ClutterEnv(num_objects=15)
    env.reset(seed=5)
    scene = env.scene
    pos, rot, half, rgb = scene.active_boxes()
    parts = scene.active_parts()
    cam = env.camera
    np.testing.assert_allclose(cam.heightmap_parts(parts), cam.heightmap(pos, rot, half),
                               atol=1e-6)
    ids = np.flatnonzero(scene.active)
    same = cam.top_objects(parts, ids) == cam.top_boxes(pos, rot, half)
    assert same.mean() > 0.999
    k, pose = rc.default_intrinsics(160, 120), rc.overhead_pose()
    np.testing.assert_allclose(rc.depth_image_parts(k, pose, parts),
                               rc.depth_image(k, pose, pos, rot, half), atol=1e-6)


def test_a_cylinder_rolls_on_its_side_and_stands_on_its_face():
    lying, standing = (ObjectSpec((Part("cylinder", (0.02, 0.03)),)) for _ in range(2))
    side = _quat([1, 0, 0], np.pi / 2)  # axis along world y
    poses = np.array([[-0.1, 0.0, 0.02, *side], [0.1, 0.1, 0.03, 1, 0, 0, 0]])
    scene = _placed([lying, standing], poses, SimConfig(rolling_friction=0.0))
    scene.settle(0.3)
    start = scene.block_positions()
    v = scene._block_vadr
    for i in range(2):
        scene.data.qvel[v[i]: v[i] + 3] = [0.3, 0.0, 0.0]
    scene.step(250)  # 0.5 s
    moved = scene.block_positions() - start
    axis = scene.block_rotations()[0][:, 2]
    spin = scene.data.qvel[v[0] + 3: v[0] + 6]  # a free joint's angular velocity: body frame
    speed = scene.data.qvel[v[0]]
    assert moved[0, 0] > 0.08 and abs(axis[1]) > 0.99  # still on its side, gone along x
    # rolling without slipping about its own axis (body z): ω r = v, at 2/3 of the start speed
    # once friction has spun it up (a solid cylinder: I = m r² / 2)
    assert abs(abs(spin[2]) * 0.02 - speed) < 0.1 * speed and speed > 0.15
    assert moved[1, 0] < 0.05  # the standing one slides to a stop
    assert scene.block_rotations()[1][2, 2] > 0.999  # still on its flat face


@pytest.mark.parametrize("resistance", [0.0005, 0.001])
def test_a_rolling_cylinder_stops_where_its_rolling_resistance_says(resistance):
    r, v = 0.02, 0.2
    side = _quat([1, 0, 0], np.pi / 2)  # axis along world y: body z is world −y
    scene = _placed([ObjectSpec((Part("cylinder", (r, 0.03)),))],
                    np.array([[-0.2, 0.0, r, *side]]), SimConfig(rolling_friction=resistance))
    scene.settle(0.3)
    start = scene.block_positions()[0]
    a = scene._block_vadr[0]
    scene.data.qvel[a: a + 6] = [v, 0, 0, 0, 0, -v / r]  # rolling along +x without slipping
    scene.step(1500)  # 3 s
    moved = scene.block_positions()[0] - start
    assert abs(scene.data.qvel[a]) < 1e-3  # at rest
    # a solid cylinder: the torque b·m·g slows m v and I ω together, a = b g / (1.5 r)
    expected = v ** 2 * 1.5 * r / (2 * resistance * 9.81)
    assert moved[0] == pytest.approx(expected, rel=0.15)


def _write_scene(tmp_path, objects, mesh_lines=None):
    if mesh_lines is not None:
        (tmp_path / "meshes").mkdir(exist_ok=True)
        (tmp_path / "meshes" / "part.obj").write_text("\n".join(mesh_lines) + "\n")
    path = tmp_path / "scene.json"
    path.write_text(json.dumps({"format": 2, "name": "t", "description": "a test scene",
                                "objects": objects}))
    return path


def _refusal(path) -> str:
    with pytest.raises(ValueError) as err:
        scenes.load(path)
    text = str(err.value)
    assert "\n" not in text and str(path) in text
    return text


def test_a_mesh_with_nan_vertices_is_refused_in_one_line(tmp_path):
    lines = ["v 0 0 0", "v 0.02 0 0", "v 0 0.02 0", "v nan 0 0.02", "v 0.01 0.01 0.02"]
    path = _write_scene(tmp_path, [{"pose": [0, 0, 0.01, 1, 0, 0, 0], "parts": [
        {"type": "mesh", "file": "meshes/part.obj"}]}], lines)
    text = _refusal(path)
    assert "objects[0].parts[0]" in text and "non-finite" in text


def test_a_missing_mesh_and_a_flat_one_are_refused(tmp_path):
    path = _write_scene(tmp_path, [{"pose": [0, 0, 0.01, 1, 0, 0, 0], "parts": [
        {"type": "mesh", "file": "meshes/nothing.obj"}]}])
    assert "objects[0].parts[0].file" in _refusal(path)
    flat = {"type": "mesh", "vertices": [[0, 0, 0], [0.02, 0, 0], [0, 0.02, 0], [0.02, 0.02, 0]]}
    path = _write_scene(tmp_path, [{"pose": [0, 0, 0.01, 1, 0, 0, 0], "parts": [flat]}])
    assert "no volume" in _refusal(path)
    ball = np.random.default_rng(0).normal(size=(300, 3))
    ball = 0.02 * ball / np.linalg.norm(ball, axis=1, keepdims=True)  # every point on the hull
    path = _write_scene(tmp_path, [{"pose": [0, 0, 0.03, 1, 0, 0, 0], "parts": [
        {"type": "mesh", "vertices": ball.tolist()}]}])
    assert "300 vertices; at most 256" in _refusal(path)


def test_an_object_too_wide_for_the_opening_is_refused(tmp_path):
    path = _write_scene(tmp_path, [{"pose": [0, 0, 0.01, 1, 0, 0, 0], "parts": [
        {"type": "box", "size": [0.04, 0.04, 0.01]}]}])
    text = _refusal(path)
    assert "objects[0].parts" in text and "wider than the 0.065 m opening" in text
    # a 6 cm disc is narrower than the opening at every yaw: it fits
    parse_object({"parts": [{"type": "cylinder", "size": [0.03, 0.01]}]})


def test_an_unknown_type_and_a_wrong_size_are_refused(tmp_path):
    path = _write_scene(tmp_path, [{"pose": [0, 0, 0.01, 1, 0, 0, 0], "parts": [
        {"type": "cone", "size": [0.01, 0.02]}]}])
    assert "objects[0].parts[0].type" in _refusal(path)
    path = _write_scene(tmp_path, [{"pose": [0, 0, 0.01, 1, 0, 0, 0], "parts": [
        {"type": "cylinder", "size": [0.01, 0.02, 0.03]}]}])
    assert "objects[0].parts[0].size of a cylinder must be 2" in _refusal(path)


def test_objects_outside_the_workspace_or_interpenetrating_are_refused(tmp_path):
    part = {"type": "sphere", "size": [0.02]}
    path = _write_scene(tmp_path, [{"pose": [0.3, 0, 0.02, 1, 0, 0, 0], "parts": [part]}])
    assert "objects[0].pose" in _refusal(path)
    path = _write_scene(tmp_path, [{"pose": [0, 0, 0.02, 1, 0, 0, 0], "parts": [part]},
                                   {"pose": [0.01, 0, 0.02, 1, 0, 0, 0], "parts": [part]}])
    assert "objects[0].pose and objects[1].pose overlap" in _refusal(path)


def test_a_format2_file_with_a_mesh_beside_it_runs_a_grasp(tmp_path, monkeypatch):
    """A 4 × 3 × 3 cm brick as an OBJ mesh: loaded through the scenes loader (from another
    working directory), grasped at its centre across its 3 cm side, and lifted away."""
    lines = [f"v {x} {y} {z}" for x in (-0.02, 0.02) for y in (-0.015, 0.015)
             for z in (-0.015, 0.015)]
    _write_scene(tmp_path, [
        {"pose": [0.02, -0.03, 0.0151, 1, 0, 0, 0], "rgb": [0.9, 0.2, 0.2],
         "parts": [{"type": "mesh", "file": "meshes/part.obj"}]},
        {"pose": [-0.12, 0.1, 0.0201, 1, 0, 0, 0], "parts": [
            {"type": "cylinder", "size": [0.02, 0.02]}]}], lines)
    monkeypatch.chdir(tmp_path.parent)
    [(_, scene)] = scenes.load_path(tmp_path)
    kwargs, options = scenes.episode_setup(scene, {})
    env = ClutterEnv(**kwargs)
    obs, info = env.reset(seed=0, options=options)
    assert info["num_objects"] == 2 and not env.scene.boxes_only
    assert abs(obs["heightmap"].max() - 0.04) < 1e-3
    blocks = info["blocks"]
    assert abs(abs(blocks["yaw"][0]) - np.pi / 2) < 1e-6  # across the 3 cm side (world y)
    pixel = world_to_pixel_index(np.array([[0.02, -0.03]]), env.sim_cfg)[0]
    obs, reward, _, _, info = env.step({"primitive": 0, "pixel": pixel,
                                        "angle": np.array([np.pi / 2])})
    assert reward == 1.0 and list(info["blocks"]["ids"]) == [1]
    assert env.color_view().shape == (100, 100, 3)


def test_reset_options_drop_objects_without_poses():
    obj = {"parts": [{"type": "box", "size": [0.015, 0.01, 0.01]},
                     {"type": "sphere", "size": [0.012], "pos": [0, 0, 0.015]}],
           "rgb": [0.2, 0.7, 0.3]}
    env = ClutterEnv(num_objects=4)
    obs, info = env.reset(seed=1, options={"scene": {"objects": [obj] * 4}})
    assert info["num_objects"] == 4 and env.scene.family == "given"
    assert env.scene.in_workspace().all() and obs["heightmap"].max() > 0.02
    with pytest.raises(ValueError, match="unknown field"):
        env.reset(seed=1, options={"scene": {"objects": [obj], "poses": []}})


def test_an_object_spec_round_trips_through_its_dict():
    specs, poses = _every_type()
    for spec, pose in zip(specs, poses):
        again = parse_object({k: v for k, v in spec.to_dict(pose).items() if k != "pose"})
        u = np.random.default_rng(0).normal(size=(20, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        np.testing.assert_allclose(again.support(u), spec.support(u), atol=1e-12)


def test_evaluate_runs_a_folder_of_format2_files_with_their_meshes(tmp_path):
    from pushgrasp.eval.evaluate import evaluation_jobs

    lines = [f"v {x} {y} {z}" for x in (-0.02, 0.02) for y in (-0.015, 0.015)
             for z in (-0.015, 0.015)]
    _write_scene(tmp_path, [{"pose": [0.0, 0.05, 0.0151, 1, 0, 0, 0],
                             "parts": [{"type": "mesh", "file": "meshes/part.obj"}]}], lines)
    jobs = evaluation_jobs(1, scenes=str(tmp_path))
    [record] = jobs.run("oracle", workers=1, progress=False)
    assert record.cleared and record.successes == 1
