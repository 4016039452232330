"""Uniformly random grasps over pixels where something stands, at uniformly random yaw."""

from __future__ import annotations

import numpy as np

from pushgrasp.agents.base import make_action
from pushgrasp.config import OCCUPIED_HEIGHT


class RandomPolicy:
    """Grasps at a random occupied pixel (any pixel if the map is empty) and random yaw;
    with push_probability it pushes instead, along a random direction."""

    name = "random"

    def __init__(self, push_probability: float = 0.0):
        self.push_probability = push_probability
        self.rng = np.random.default_rng(0)

    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng([seed, 7])

    def act(self, obs: dict, info: dict) -> dict:
        hm = obs["heightmap"]
        occupied = np.argwhere(hm > OCCUPIED_HEIGHT)
        if len(occupied) == 0:
            occupied = np.argwhere(np.ones_like(hm, dtype=bool))
        pixel = occupied[self.rng.integers(len(occupied))]
        primitive = int(self.rng.uniform() < self.push_probability)
        angle = self.rng.uniform(-np.pi, np.pi)
        return make_action(primitive, pixel, angle)
