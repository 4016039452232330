"""render() honours render_mode and draws the last action's gripper; color_view() never draws."""

import numpy as np
import pytest

from pushgrasp.config import SimConfig
from pushgrasp.env import ClutterEnv
from pushgrasp.sim.drawing import GRIPPER_RGB, draw_gripper

CFG = SimConfig()
WHITE = np.array(GRIPPER_RGB)


def drawn(image: np.ndarray) -> set[tuple[int, int]]:
    return {tuple(p) for p in np.argwhere(np.all(image == WHITE, axis=-1))}


def test_grasp_draws_two_fingers_across_the_closing_axis():
    image = draw_gripper(np.zeros((100, 100, 3), np.uint8), 0, (50, 50), 0.0, CFG)
    px = drawn(image)
    # closing axis along world x = columns; inner faces 32.5 mm = 6.5 px from the centre,
    # fingers 10 mm (2 px) thick and 20 mm (4 px) wide: pixel centres 6.5-8.5 px out
    assert sorted({c for _, c in px}) == [42, 43, 57, 58]
    assert sorted({r for r, _ in px}) == [48, 49, 50, 51, 52]
    assert (50, 50) not in px  # the gap between the fingers stays clear


def test_grasp_drawing_turns_with_the_yaw():
    image = draw_gripper(np.zeros((100, 100, 3), np.uint8), 0, (50, 50), np.pi / 2, CFG)
    px = np.array(sorted(drawn(image)))
    assert px[:, 1].min() >= 47 and px[:, 1].max() <= 53  # fingers now above and below
    assert px[:, 0].min() <= 44 and px[:, 0].max() >= 56


def test_push_draws_an_arrow_of_the_push_length():
    image = draw_gripper(np.zeros((100, 100, 3), np.uint8), 1, (50, 30), 0.0, CFG)
    px = drawn(image)
    assert {(50, c) for c in range(30, 51)} <= px  # 10 cm = 20 px along +x
    assert max(c for _, c in px) == 50 and any(r != 50 for r, _ in px)  # the head


@pytest.fixture(scope="module")
def env():
    e = ClutterEnv(num_objects=1, render_mode="rgb_array")
    yield e
    e.close()


def test_render_shows_the_last_action_and_nothing_after_reset(env):
    env.reset(seed=3)
    assert np.array_equal(env.render(), env.color_view())
    corner = {"primitive": 1, "pixel": np.array([10.0, 10.0]), "angle": np.array([0.0])}
    env.step(corner)  # a push over empty table: the scene stays, the arrow is drawn
    image, plain = env.render(), env.color_view()
    assert image.shape == plain.shape == (100, 100, 3) and image.dtype == np.uint8
    changed = np.argwhere(np.any(image != plain, axis=-1))
    assert len(changed) >= 20
    assert np.all(image[tuple(changed.T)] == WHITE)
    assert changed[:, 0].min() >= 5 and changed[:, 1].min() >= 10 and changed[:, 1].max() <= 30
    env.reset(seed=3)
    assert np.array_equal(env.render(), env.color_view())


def test_render_without_render_mode_warns_and_returns_none_as_in_gymnasium():
    e = ClutterEnv(num_objects=1)
    e.reset(seed=0)
    with pytest.warns(UserWarning, match="without a render mode"):
        assert e.render() is None
    e.step({"primitive": 1, "pixel": np.array([10.0, 10.0]), "angle": np.array([0.0])})
    with pytest.warns(UserWarning, match="render_mode='rgb_array'"):
        assert e.render() is None
    assert e.color_view().shape == (100, 100, 3)  # the plain view, whatever the render_mode
    e.close()
