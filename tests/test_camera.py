"""The depth-camera path: simulated pinhole depth → projected heightmap → `pushgrasp act`."""

import json

import numpy as np
import pytest

from pushgrasp.cli import main
from pushgrasp.env import ClutterEnv
from pushgrasp.geometry import world_to_pixel_index
from pushgrasp.perception import heightmap_from_depth
from pushgrasp.sim import primitives
from pushgrasp.sim.rgbd_camera import CAMERA_HEIGHT, default_intrinsics, depth_image, look_at

K = default_intrinsics(320, 240)  # the 70° camera at half resolution: 2.2 mm per ray on the table


def camera(tilt_deg: float) -> np.ndarray:
    t = np.radians(tilt_deg)
    return look_at((0.0, -CAMERA_HEIGHT * np.sin(t), CAMERA_HEIGHT * np.cos(t)))


@pytest.mark.parametrize("tilt", [0.0, 30.0])
def test_projected_heightmap_matches_the_exact_one_where_seen(tilt):
    env = ClutterEnv(num_objects=12)
    for seed in (3, 4):
        obs, _ = env.reset(seed=seed)
        depth = depth_image(K, camera(tilt), *env.scene.active_boxes()[:3])
        p = heightmap_from_depth(depth, K, camera(tilt))
        err = np.abs(p.heightmap - obs["heightmap"])[p.seen]
        assert p.seen.mean() > 0.9
        assert (err < 0.005).mean() >= 0.95


def _write_inputs(folder, depth, pose, k=K):
    np.save(folder / "depth.npy", depth.astype(np.float32))
    (folder / "K.json").write_text(json.dumps(
        {f: getattr(k, f) for f in ("fx", "fy", "cx", "cy", "width", "height")}))
    (folder / "T.json").write_text(json.dumps({"camera_to_world": pose.tolist()}))
    return ["--depth", str(folder / "depth.npy"), "--intrinsics", str(folder / "K.json"),
            "--camera-pose", str(folder / "T.json")]


@pytest.mark.parametrize("tilt", [0.0, 30.0])
def test_act_decides_as_the_env_side_policy_and_its_world_grasp_lifts_a_block(tilt, tmp_path):
    from pushgrasp.agents import make_policy

    env = ClutterEnv(num_objects=3)
    env.reset(seed=11)
    depth = depth_image(K, camera(tilt), *env.scene.active_boxes()[:3])
    argv = _write_inputs(tmp_path, depth, camera(tilt))
    assert main(["act", *argv, "--out", str(tmp_path / "d.json")]) == 0
    decision = json.loads((tmp_path / "d.json").read_text())
    projected = heightmap_from_depth(depth, K, camera(tilt)).heightmap
    action = make_policy("full-camera", threshold=0.7).act({"heightmap": projected}, {})
    assert decision["primitive"] == "grasp" and action["primitive"] == 0
    assert decision["pixel"] == [int(v) for v in np.rint(action["pixel"])]
    g = decision["grasp"]
    assert abs(np.mod(g["yaw"] - float(action["angle"][0]) + np.pi / 2, np.pi) - np.pi / 2) < 1e-5
    pixel = world_to_pixel_index([g["x"], g["y"]], env.sim_cfg)
    outcome = primitives.grasp(env.scene, projected, pixel, g["yaw"])
    assert outcome.success and len(outcome.removed) == 1


@pytest.mark.parametrize("what, content, words", [
    ("K.json", "{\"fx\": 100}", "missing field 'fy'"),
    ("K.json", "not json", "not valid JSON"),
    ("K.json", json.dumps({"fx": -1, "fy": 1, "cx": 1, "cy": 1, "width": 320, "height": 240}),
     "fx must be positive"),
    ("T.json", json.dumps({"camera_to_world": [[1, 0, 0], [0, 1, 0]]}), "4 × 4"),
    ("T.json", json.dumps({"camera_to_world": (2 * np.eye(4)).tolist()}), "orthonormal"),
    ("T.json", json.dumps({"pose": []}), "missing field 'camera_to_world'"),
])
def test_malformed_camera_files_are_one_line_errors(what, content, words, tmp_path, capsys):
    argv = _write_inputs(tmp_path, np.full((240, 320), 0.5), camera(0.0))
    (tmp_path / what).write_text(content)
    assert main(["act", *argv, "--out", str(tmp_path / "d.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err
    assert not (tmp_path / "d.json").exists()


def test_a_depth_image_of_the_wrong_size_or_dtype_is_refused(tmp_path, capsys):
    argv = _write_inputs(tmp_path, np.full((100, 100), 0.5), camera(0.0))
    assert main(["act", *argv, "--out", str(tmp_path / "d.json")]) == 2
    assert "intrinsics say 320 × 240" in capsys.readouterr().err
    np.save(tmp_path / "depth.npy", np.full((240, 320), 500, dtype=np.int32))
    assert main(["act", *argv, "--out", str(tmp_path / "d.json")]) == 2
    assert "float metres" in capsys.readouterr().err


def test_robot_policy_report_feeds_the_failed_grasp_memory():
    import pushgrasp

    env = ClutterEnv(num_objects=2)
    obs, _ = env.reset(seed=5)
    policy = pushgrasp.load_policy("grasp", threshold=None)
    first = policy.decide(obs["heightmap"])
    policy.report(success=False)
    second = policy.decide(obs["heightmap"])  # the same scene: the failed pixel is avoided
    assert first.primitive == second.primitive == "grasp"
    assert np.abs(np.subtract(first.pixel, second.pixel)).max() > 2


def test_env_camera_option_projects_the_depth_image_and_noise_leaves_the_scene_alone():
    import dataclasses

    from pushgrasp.config import ConfigError, SimConfig

    def env(camera):
        return ClutterEnv(sim=dataclasses.replace(SimConfig(), num_objects=6, camera=camera))

    exact, projected, noisy = env("exact"), env("projected"), env("projected-noisy")
    hm_e = exact.reset(seed=21)[0]["heightmap"]
    hm_p = projected.reset(seed=21)[0]["heightmap"]
    hm_n = noisy.reset(seed=21)[0]["heightmap"]
    assert np.array_equal(exact.scene.block_positions(), noisy.scene.block_positions())
    assert (np.abs(hm_p - hm_e) < 0.005).mean() >= 0.95
    assert not np.array_equal(hm_n, hm_p)
    assert np.array_equal(hm_n, env("projected-noisy").reset(seed=21)[0]["heightmap"])
    with pytest.raises(ConfigError, match="camera"):
        SimConfig(camera="kinect").validate()


def test_depth_noise_grows_with_range_and_drops_edges():
    from pushgrasp.sim.rgbd_camera import DepthNoise

    rng = np.random.default_rng(0)
    flat = np.full((200, 200), 0.4), np.full((200, 200), 1.4)
    near, far = (DepthNoise(dropout=0.0).apply(d, rng) - d for d in flat)
    assert far.std() > 1.5 * near.std() > 0
    step = np.full((50, 50), 0.5)
    step[:, 25:] = 0.45  # a 5 cm jump: an edge
    out = DepthNoise(dropout=1.0).apply(step, rng)
    assert np.all(out[:, 24:26] == 0) and np.all(out[:, :20] > 0)
