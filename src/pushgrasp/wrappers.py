"""Gymnasium wrappers that give ClutterEnv the spaces off-the-shelf RL code expects.

ClutterEnv acts through ``Dict(primitive=Discrete(2), pixel=Box(0, H-1, (2,)),
angle=Box(-π, π, (1,)))`` and observes ``Dict(heightmap=Box(0, 1, (H, W)))``. Neither fits a
Stable-Baselines3 algorithm or a CleanRL script, which want one ``Box`` action and an image
observation. These wrappers translate, and change nothing else (rewards, ``info`` and episode
ends are the env's):

* :class:`BoxAction` — space it exposes: ``Box(-1, 1, (4,), float32)``: ``[primitive, row, col,
  angle]``; maps to the env's: ``primitive`` = 1 (push) if ``a[0] > 0`` else 0 (grasp); ``pixel`` =
  ``(a[1:3] + 1) / 2 · (H − 1)`` (the env rounds it); ``angle`` = ``a[3] · π`` (grasp: closing-axis
  yaw; push: direction of travel)
* :class:`HeightmapImage` — space it exposes: ``Box(0, 1 / height_scale, (1, H, W), float32)``; maps
  to the env's: ``obs["heightmap"] / height_scale``, channel first

Values outside [-1, 1] are clipped (as SB3 does before stepping); a non-finite component is a
ValueError naming it. :func:`box_from_action` is the inverse map, for turning a scripted
policy's actions (the oracle's, say) into demonstrations in the Box space.

Use::

    import pushgrasp  # registers the ids
    import gymnasium as gym
    from pushgrasp.wrappers import BoxAction, HeightmapImage

    env = HeightmapImage(BoxAction(gym.make("pushgrasp/Clutter-v1", num_objects=5)),
                         height_scale=0.1)  # 10 cm → 1.0, as the project's own networks
    obs, info = env.reset(seed=0)          # obs: (1, 100, 100) float32
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

With Stable-Baselines3's ``CnnPolicy`` pass ``policy_kwargs=dict(normalize_images=False)``:
the image is float heights, not uint8 pixels to divide by 255.
"""

from __future__ import annotations

import numpy as np
from gymnasium import ActionWrapper, ObservationWrapper, spaces

PRIMITIVE, ROW, COL, ANGLE = range(4)
"""Indices of the components of a :class:`BoxAction` action."""


def _grid_size(env) -> int:
    pixel = env.action_space["pixel"]
    return int(round(float(pixel.high[0]))) + 1


def action_from_box(a, n: int) -> dict:
    """The ClutterEnv action (dict) of a Box action ``a`` (4,) on an n × n heightmap."""
    a = np.asarray(a, dtype=np.float64).reshape(-1)
    if a.shape != (4,):
        raise ValueError(f"Box action must have 4 components [primitive, row, col, angle], "
                         f"got shape {np.shape(a)}")
    bad = [name for name, v in zip(("primitive", "row", "col", "angle"), a) if not np.isfinite(v)]
    if bad:
        raise ValueError(f"Box action component {bad[0]!r} must be finite, got {a.tolist()}")
    a = np.clip(a, -1.0, 1.0)
    return {"primitive": int(a[PRIMITIVE] > 0),
            "pixel": ((a[ROW:COL + 1] + 1.0) / 2.0 * (n - 1)).astype(np.float32),
            "angle": np.array([a[ANGLE] * np.pi], dtype=np.float32)}


def box_from_action(action: dict, n: int) -> np.ndarray:
    """Inverse of :func:`action_from_box`: a ClutterEnv action → the Box action (4,) float32
    (primitive ±1, pixel in [-1, 1], angle wrapped to [-π, π) then divided by π)."""
    pixel = np.asarray(action["pixel"], dtype=np.float64).reshape(2)
    angle = float(np.asarray(action["angle"], dtype=np.float64).reshape(-1)[0])
    angle = (angle + np.pi) % (2 * np.pi) - np.pi
    prim = 1.0 if int(np.asarray(action["primitive"]).item()) == 1 else -1.0
    return np.array([prim, *(2.0 * pixel / (n - 1) - 1.0), angle / np.pi], dtype=np.float32)


class BoxAction(ActionWrapper):
    """One ``Box(-1, 1, (4,))`` action ``[primitive, row, col, angle]`` for ClutterEnv's Dict
    action; the mapping is in the module docstring (:func:`action_from_box`)."""

    def __init__(self, env):
        super().__init__(env)
        self.grid = _grid_size(env)
        self.action_space = spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)

    def action(self, action) -> dict:
        return action_from_box(action, self.grid)


class HeightmapImage(ObservationWrapper):
    """The heightmap as a channel-first image ``(1, H, W)`` float32, in units of
    ``height_scale`` metres (1.0: metres, as the env; 0.1: a 10 cm stack reads 1.0)."""

    def __init__(self, env, height_scale: float = 1.0):
        super().__init__(env)
        if not height_scale > 0:
            raise ValueError(f"height_scale must be positive (metres), got {height_scale!r}")
        self.height_scale = float(height_scale)
        box = env.observation_space["heightmap"]
        self.observation_space = spaces.Box(
            0.0, float(box.high.max()) / self.height_scale, (1, *box.shape), dtype=np.float32)

    def observation(self, observation) -> np.ndarray:
        h = np.asarray(observation["heightmap"], dtype=np.float32) / np.float32(self.height_scale)
        return np.clip(h, 0.0, self.observation_space.high[0])[None]
