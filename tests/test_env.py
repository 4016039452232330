import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pushgrasp  # noqa: F401  (registers the env id)
from pushgrasp.agents import OraclePolicy, make_action
from pushgrasp.env import ClutterEnv
from pushgrasp.geometry import direction_in_pixels


def test_check_env_passes():
    env = gym.make("pushgrasp/Clutter-v1", num_objects=2)
    check_env(env.unwrapped, skip_render_check=False)


@pytest.mark.parametrize("action, field", [
    ({"primitive": 2, "pixel": [5, 5], "angle": [0.0]}, "primitive"),
    ({"primitive": 0, "pixel": [5, 100], "angle": [0.0]}, "pixel"),
    ({"primitive": 0, "pixel": [-1, 5], "angle": [0.0]}, "pixel"),
    ({"primitive": 0, "pixel": [5, 5], "angle": [float("nan")]}, "angle"),
    ({"primitive": 1, "pixel": [5, 5]}, "angle"),
])
def test_bad_action_names_its_field_and_leaves_state_unchanged(action, field):
    env = ClutterEnv(num_objects=2)
    obs, _ = env.reset(seed=3)
    qpos = env.scene.data.qpos.copy()
    with pytest.raises(ValueError, match=field):
        env.step(action)
    assert np.array_equal(env.scene.data.qpos, qpos)
    assert env.step(make_action(0, (0, 0), 0.0))[4]["actions"] == 1


def test_info_carries_ground_truth_and_counts():
    env = ClutterEnv(num_objects=3)
    _, info = env.reset(seed=11)
    blocks = info["blocks"]
    assert len(blocks["ids"]) == 3 == info["num_objects"]
    assert blocks["pixel"].shape == (3, 2) and np.all(blocks["height"] > 0.015)
    obs, reward, term, trunc, info = env.step(OraclePolicy().act(_, info))
    assert info["grasps"] == info["actions"] == 1 and reward == float(info["grasp_success"])


def test_oracle_clears_two_blocks_and_episode_terminates():
    env = ClutterEnv(num_objects=2)
    obs, info = env.reset(seed=5)
    oracle = OraclePolicy()
    for _ in range(env.max_actions):
        obs, _, term, trunc, info = env.step(oracle.act(obs, info))
        if term or trunc:
            break
    assert term and info["is_success"] and info["end_reason"] == "cleared"
    assert info["successes"] == 2 and obs["heightmap"].max() == 0.0


def test_ten_failed_grasps_truncate_the_episode():
    env = ClutterEnv(num_objects=1)
    env.reset(seed=0)
    for _ in range(10):  # the 10th failure in a row truncates
        _, _, term, trunc, info = env.step(make_action(0, (2, 2), 0.0))
    assert trunc and not term and info["end_reason"] == "failures"


def test_block_pushed_off_the_workspace_is_lost():
    env = ClutterEnv(num_objects=1)
    half = [[0.015, 0.015, 0.015]]
    env.reset(seed=0, options={"scene": {"half_sizes": half,
                                         "poses": [[0.21, 0.0, 0.015, 1, 0, 0, 0]]}})
    # push from 3 cm left of the block towards +x, over the edge at x = 0.25
    obs, _, term, trunc, info = env.step(make_action(1, (49, 86), 0.0))
    assert info["lost"] == 1 and term and not info["is_success"]


def test_sim_error_ends_episode_without_crash(monkeypatch):
    from pushgrasp.sim import primitives
    from pushgrasp.sim.scene import SimError

    env = ClutterEnv(num_objects=1)
    obs, info = env.reset(seed=0)

    def blow_up(*args, **kwargs):
        raise SimError("injected")

    monkeypatch.setattr(primitives, "grasp", blow_up)
    _, _, term, trunc, info = env.step(make_action(0, (50, 50), 0.0))
    assert trunc and info["end_reason"] == "sim_error" and info["sim_error"] == "injected"


def test_render_is_a_colour_top_view():
    env = ClutterEnv(num_objects=2, render_mode="rgb_array")
    env.reset(seed=1)
    image = env.render()
    assert image.shape == (100, 100, 3) and image.dtype == np.uint8
    occupied = env.heightmap > 0.005
    table = np.median(image[~occupied], axis=0)
    differs = np.abs(image.astype(int) - table).sum(axis=-1) > 30
    assert occupied.sum() >= 20  # two blocks of ≥ 2 cm cover ≥ 2 × 16 pixels
    assert differs[occupied].mean() > 0.9 and differs[~occupied].mean() < 0.01


def test_render_draws_the_executed_grasp_at_its_pixel_and_yaw():
    from pushgrasp.sim.drawing import GRIPPER_RGB

    env = ClutterEnv(num_objects=1, render_mode="rgb_array")
    env.reset(seed=1)
    env.step(make_action(0, (40, 60), 0.0))  # closing axis along world x
    drawn = np.all(env.render() == GRIPPER_RGB, axis=-1)
    rows, cols = np.nonzero(drawn)
    assert drawn.sum() >= 8
    assert abs(rows.mean() - 40) <= 1 and abs(cols.mean() - 60) <= 1  # centred on the pixel
    half_gap = env.sim_cfg.gripper.max_opening / 2 / env.sim_cfg.pixel_size
    along = np.abs(np.column_stack([rows - 40, cols - 60]) @ direction_in_pixels(0.0))
    assert along.min() >= half_gap - 1  # both fingers outside the opening, on the closing axis


def test_reset_refuses_an_unknown_option_key_naming_it():
    env = ClutterEnv(num_objects=2)
    with pytest.raises(ValueError, match="'sceen'") as err:
        env.reset(options={"sceen": {}})
    assert "\n" not in str(err.value)
    with pytest.raises(ValueError, match="'blocks'"):
        env.reset(options={"scene": {"blocks": []}})


def test_the_env_is_documented_as_gymnasium_documents_one():
    import gymnasium as gym

    doc = ClutterEnv.__doc__
    for section in ("## Action Space", "## Observation Space", "## Rewards", "## Episode End",
                    "## Arguments", "## Version History"):
        assert section in doc, section
    for family in ("Clutter", "Pile", "Dense", "Packed", "Tight", "Mixture"):
        assert f"pushgrasp/{family}-v1" in gym.registry
        assert f"pushgrasp/{family}-v0" not in gym.registry
