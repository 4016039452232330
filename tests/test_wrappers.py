"""Box action and image observation wrappers: Gymnasium's checker passes, a few random steps
run, and the documented mapping holds both ways."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pushgrasp  # noqa: F401  (registers the ids)
from pushgrasp.env import ClutterEnv
from pushgrasp.wrappers import BoxAction, HeightmapImage, action_from_box, box_from_action


def small_env(**kw):
    return ClutterEnv(num_objects=1, render_mode="rgb_array", **kw)


@pytest.mark.filterwarnings("ignore:.*is different from the unwrapped version")
@pytest.mark.filterwarnings("ignore:.*alternative render modes")
@pytest.mark.parametrize("wrap", [BoxAction, HeightmapImage,
                                  lambda e: HeightmapImage(BoxAction(e), height_scale=0.1)],
                         ids=["box-action", "image", "both"])
def test_wrapped_env_passes_gymnasiums_checker(wrap):
    env = wrap(small_env())
    check_env(env.unwrapped)  # the raw env too: wrappers must not hide its defects
    check_env(env)  # renders too (render_mode='rgb_array')
    env.close()


def test_random_steps_on_the_wrapped_env():
    env = HeightmapImage(BoxAction(small_env()), height_scale=0.1)
    assert env.action_space == gym.spaces.Box(-1, 1, (4,), np.float32)
    assert env.observation_space.shape == (1, 100, 100)
    assert env.observation_space.dtype == np.float32
    env.action_space.seed(0)
    obs, info = env.reset(seed=5)
    assert obs in env.observation_space and obs.max() > 0.1  # the block, in 10 cm units
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert obs in env.observation_space and reward in (0.0, 1.0)
        assert info["primitive"] in (0, 1)
        if terminated or truncated:
            obs, info = env.reset()
    env.close()


def test_box_mapping_is_the_documented_one():
    a = action_from_box([0.2, -1.0, 1.0, 0.5], 100)
    assert a["primitive"] == 1 and list(a["pixel"]) == [0.0, 99.0]
    assert a["angle"][0] == pytest.approx(np.pi / 2)
    assert action_from_box([0.0, 0.0, 0.0, -1.0], 100)["primitive"] == 0  # > 0 pushes
    clipped = action_from_box([-3.0, 2.0, -2.0, 9.0], 100)  # out of range: clipped
    assert list(clipped["pixel"]) == [99.0, 0.0] and clipped["angle"][0] == pytest.approx(np.pi)
    with pytest.raises(ValueError, match="'row' must be finite"):
        action_from_box([0.0, np.nan, 0.0, 0.0], 100)
    with pytest.raises(ValueError, match="4 components"):
        action_from_box([0.0, 0.0], 100)


def test_box_from_action_inverts_the_map():
    rng = np.random.default_rng(1)
    for _ in range(20):
        action = {"primitive": int(rng.integers(2)), "pixel": rng.uniform(0, 99, 2),
                  "angle": [rng.uniform(-np.pi, np.pi)]}
        back = action_from_box(box_from_action(action, 100), 100)
        assert back["primitive"] == action["primitive"]
        assert np.allclose(back["pixel"], action["pixel"], atol=1e-4)
        assert back["angle"][0] == pytest.approx(action["angle"][0], abs=1e-5)


def test_the_wrapped_env_executes_what_the_dict_env_would():
    """A grasp sent through BoxAction gives the same outcome as the same grasp sent as a Dict."""
    raw = small_env()
    obs, info = raw.reset(seed=2)
    r, c = info["blocks"]["pixel"][0]
    action = {"primitive": 0, "pixel": np.array([r, c], np.float32),
              "angle": np.array([info["blocks"]["yaw"][0]], np.float32)}
    *_, info_dict = raw.step(action)
    wrapped = BoxAction(small_env())
    wrapped.reset(seed=2)
    *_, info_box = wrapped.step(box_from_action(action, 100))
    assert info_box["grasp_success"] == info_dict["grasp_success"]
    assert info_box["picked"] == info_dict["picked"]


def test_wrappers_work_on_a_registered_id_with_another_grid():
    from pushgrasp.config import SimConfig

    env = HeightmapImage(BoxAction(gym.make("pushgrasp/Clutter-v1", num_objects=1,
                                            sim=SimConfig(heightmap_size=64))))
    obs, _ = env.reset(seed=0)
    assert obs.shape == (1, 64, 64) and env.unwrapped.action_space["pixel"].high[0] == 63
    assert list(action_from_box([1, 1, 1, 0], 64)["pixel"]) == [63.0, 63.0]
    env.step(np.zeros(4, np.float32))


def test_bad_height_scale_is_refused():
    with pytest.raises(ValueError, match="height_scale must be positive"):
        HeightmapImage(small_env(), height_scale=0)
