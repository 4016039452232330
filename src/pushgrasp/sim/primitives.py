"""The two motion primitives, executed in physics: a top-down grasp and a 10 cm push.

The gripper is teleported to a point just above the local pile (free-space travel is not what
the agents learn), then every contact-making motion — descent, closing, lifting, pushing — is
simulated with position servos following straight-line setpoints.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from pushgrasp.geometry import pixel_to_world
from pushgrasp.sim.scene import Scene

_CHUNK = 5  # physics steps per setpoint update
_HELD_HEIGHT = 0.08  # a block this high above the table after the lift is in the air


@dataclass
class GraspOutcome:
    success: bool
    """At least one block was held between both fingers after the lift."""
    removed: list[int] = field(default_factory=list)
    """Ids of the blocks taken away (normally one)."""
    tip_height: float = 0.0
    """Fingertip height the descent aimed for."""


@dataclass
class PushOutcome:
    displacement: np.ndarray
    """(K,) how far each block's centre moved in the plane (m)."""
    tip_height: float = 0.0
    aborted: bool = False
    """The closed fingers touched a block on the way down, before reaching push height, so the
    push was called off and the gripper withdrawn (the contact-guarded descent)."""


def _footprint_max(heightmap: np.ndarray, pixel, radius_px: int) -> float:
    r, c = int(pixel[0]), int(pixel[1])
    window = heightmap[max(r - radius_px, 0) : r + radius_px + 1,
                       max(c - radius_px, 0) : c + radius_px + 1]
    return float(window.max()) if window.size else 0.0


def _teleport(scene: Scene, q: np.ndarray) -> None:
    """Place the gripper at joint values q (x, y, z, yaw, finger_l, finger_r) at rest."""
    d = scene.data
    d.qpos[:6] = q
    d.qvel[:6] = 0
    d.ctrl[:6] = q
    mujoco.mj_forward(scene.model, d)


def _move(scene: Scene, target: np.ndarray, duration: float, hold: float = 0.0,
          stop=None) -> bool:
    """Drive the servos from their current setpoints to target along a straight line.

    With `stop` (a callable), the motion ends as soon as stop() is true after a setpoint
    update, without the hold; return whether that happened."""
    d, dt = scene.data, scene.cfg.timestep
    start = d.ctrl[:6].copy()
    chunks = max(1, int(np.ceil(duration / (dt * _CHUNK))))
    for k in range(1, chunks + 1):
        d.ctrl[:6] = start + (target - start) * (k / chunks)
        scene.step(_CHUNK)
        if stop is not None and stop():
            return True
    if hold > 0:
        scene.step(max(1, int(hold / dt)))
    return False


def grasp(scene: Scene, heightmap: np.ndarray, pixel, theta: float) -> GraspOutcome:
    """Top-down grasp at pixel (row, col) with the finger-closing axis at world yaw theta.

    Fingertips descend to grasp_depth below the heightmap at the pixel (never below
    min_tip_height), the fingers close with finger_force, the gripper lifts to lift_height;
    blocks touching both fingers and clear of the table are taken away.
    """
    cfg, g = scene.cfg, scene.cfg.gripper
    x, y = pixel_to_world(pixel, cfg)
    yaw = float(np.mod(theta + np.pi / 2, np.pi) - np.pi / 2)
    reach_px = int(np.ceil((g.max_opening / 2 + g.finger_thickness) / cfg.pixel_size))
    start_z = _footprint_max(heightmap, pixel, reach_px) + 0.02
    tip = max(float(heightmap[int(pixel[0]), int(pixel[1])]) - g.grasp_depth, g.min_tip_height)
    opened = g.finger_travel
    _teleport(scene, np.array([x, y, start_z, yaw, opened, opened]))
    _move(scene, np.array([x, y, tip, yaw, opened, opened]), (start_z - tip) / g.speed, 0.02)
    # close at the fingers' top speed, then hold until the servos have settled (time constant
    # finger_damping / kp)
    close_s = g.finger_travel / (scene.physics.finger_force / g.finger_damping)
    settle_s = 0.04 + 3 * g.finger_damping / g.finger_kp
    _move(scene, np.array([x, y, tip, yaw, -0.01, -0.01]), close_s, settle_s)
    _move(scene, np.array([x, y, g.lift_height, yaw, -0.01, -0.01]),
          (g.lift_height - tip) / (2 * g.speed), 0.04)
    touching = scene.touching_fingers()
    lifted = scene.block_positions()[:, 2] > _HELD_HEIGHT
    held = np.flatnonzero(scene.active & lifted & (touching == 2))
    if len(held):
        scene.park(held)
    scene.park_gripper()
    scene.settle(0.4)
    return GraspOutcome(success=bool(len(held)), removed=[int(i) for i in held], tip_height=tip)


def push(scene: Scene, heightmap: np.ndarray, pixel, phi: float) -> PushOutcome:
    """Push from pixel (row, col) along world direction phi for push_length, fingers closed.

    The closed fingertips go down to push_clearance above the heightmap at the start pixel,
    travel push_length in a straight line, and the gripper is withdrawn. The descent is guarded:
    if a finger touches a block before reaching push height (it came down on a block's top edge
    or corner instead of beside it), the push is called off and the gripper lifted away
    (``aborted``). Riding on a block's edge under the z servo's force and slipping off used to
    squeeze that block out at about 1 m/s, off the table.
    """
    cfg, g = scene.cfg, scene.cfg.gripper
    x, y = pixel_to_world(pixel, cfg)
    before = scene.block_positions()[:, :2]
    yaw = float(phi)
    reach_px = int(np.ceil(g.finger_thickness / cfg.pixel_size)) + 1
    start_z = _footprint_max(heightmap, pixel, reach_px) + 0.02
    tip = max(float(heightmap[int(pixel[0]), int(pixel[1])]) + g.push_clearance,
              g.min_tip_height)
    shut = -0.01  # finger setpoint past closed: the fingers squeeze together and stay shut
    _teleport(scene, np.array([x, y, start_z, yaw, 0.0, 0.0]))
    touched = lambda: scene.touching_fingers().any()  # noqa: E731  (a finger met a block)
    if _move(scene, np.array([x, y, tip, yaw, shut, shut]), (start_z - tip) / g.speed, 0.02,
             stop=touched):
        z = float(scene.data.qpos[2])
        _move(scene, np.array([x, y, z + 0.05, yaw, shut, shut]), 0.05 / g.speed, 0.02)
        scene.park_gripper()
        scene.settle(0.4)
        after = scene.block_positions()[:, :2]
        return PushOutcome(displacement=np.linalg.norm(after - before, axis=1), tip_height=tip,
                           aborted=True)
    ex, ey = x + g.push_length * np.cos(phi), y + g.push_length * np.sin(phi)
    _move(scene, np.array([ex, ey, tip, yaw, shut, shut]), g.push_length / g.push_speed, 0.04)
    # back off 5 mm before rising, so the fingers do not drag the pushed block up with them
    bx, by = ex - 0.005 * np.cos(phi), ey - 0.005 * np.sin(phi)
    _move(scene, np.array([bx, by, tip, yaw, shut, shut]), 0.02)
    _move(scene, np.array([bx, by, tip + 0.05, yaw, shut, shut]), 0.05 / g.speed, 0.02)
    scene.park_gripper()
    scene.settle(0.4)
    after = scene.block_positions()[:, :2]
    return PushOutcome(displacement=np.linalg.norm(after - before, axis=1), tip_height=tip)
