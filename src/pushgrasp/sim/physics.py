"""One episode's contact physics: the friction, density and finger force the model is built with.

By default they are SimConfig's fields. With ``SimConfig.randomize_physics`` each episode draws
them uniformly from the config's ranges (domain randomisation for training), from a stream of
its own derived from the episode's generator without advancing it, so a seed gives the same
blocks and poses with randomisation on or off, and the same physics every time.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from pushgrasp.config import SimConfig

_STREAM = 29
"""Tag of the physics stream (the camera noise has its own, 17)."""


@dataclass(frozen=True)
class ContactPhysics:
    """Values build_mjcf writes into the model; the episode's record keeps them (as_dict)."""

    finger_friction: float
    """μ of every finger–block and finger–table contact (the fingers have contact priority)."""
    block_friction: float
    """μ of every block–block and block–table contact."""
    block_density: float
    """kg/m³ of every block."""
    finger_force: float
    """N, the force limit of each finger's actuator."""

    @classmethod
    def from_config(cls, cfg: SimConfig) -> ContactPhysics:
        return cls(finger_friction=float(cfg.gripper.finger_friction),
                   block_friction=float(cfg.block_friction),
                   block_density=float(cfg.block_density),
                   finger_force=float(cfg.gripper.finger_force))

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def physics_stream(rng: np.random.Generator) -> np.random.Generator:
    """A generator seeded from rng's state that leaves rng where it was."""
    state = rng.bit_generator.state["state"]["state"]
    return np.random.default_rng([int(state % 2**63), _STREAM])


def episode_physics(cfg: SimConfig, rng: np.random.Generator) -> ContactPhysics:
    """The physics of the episode about to be built from rng (drawn only if randomised)."""
    if not cfg.randomize_physics:
        return ContactPhysics.from_config(cfg)
    r = physics_stream(rng)
    draw = lambda lo_hi: float(r.uniform(*lo_hi))
    return ContactPhysics(finger_friction=draw(cfg.finger_friction_range),
                          block_friction=draw(cfg.block_friction_range),
                          block_density=draw(cfg.density_range),
                          finger_force=draw(cfg.finger_force_range))
