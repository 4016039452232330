"""The MuJoCo table: block sampling, MJCF, dropping and settling, removal of blocks.

A `Scene` owns one MjModel/MjData (no global simulator state). Blocks get new sizes every
episode, so `Scene.reset` builds a fresh model; blocks that are grasped away or leave the
workspace are *parked*: moved off the table, made collision-free and weightless, and ignored by
the camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from pushgrasp.config import SimConfig, replace
from pushgrasp.sim.families import choose_family, dense_half_sizes, packed_layout, tight_layout
from pushgrasp.sim.physics import ContactPhysics, episode_physics


class SimError(RuntimeError):
    """The physics blew up (NaN state, unstable accelerations, or a block flung far away)."""


@dataclass(frozen=True)
class BlockSet:
    """Sizes and colours of one episode's blocks; half sizes in metres, rgb in [0, 1]."""

    half_sizes: np.ndarray  # (K, 3)
    rgb: np.ndarray  # (K, 3)

    @staticmethod
    def sample(cfg: SimConfig, rng: np.random.Generator) -> BlockSet:
        k = cfg.num_objects
        sides = rng.uniform(cfg.block_min_side, cfg.block_max_side, size=(k, 3))
        hue = rng.uniform(0, 1, size=k)
        rgb = _hsv_to_rgb(hue, rng.uniform(0.5, 0.9, size=k), rng.uniform(0.6, 0.95, size=k))
        return BlockSet(half_sizes=sides / 2, rgb=rgb)


def _hsv_to_rgb(h, s, v) -> np.ndarray:
    i = np.floor(h * 6).astype(int) % 6
    f = h * 6 - np.floor(h * 6)
    p, q, t = v * (1 - s), v * (1 - f * s), v * (1 - (1 - f) * s)
    table = np.stack([np.stack(c, -1) for c in
                      [(v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q)]], 1)
    return table[np.arange(len(h)), i]


def build_mjcf(cfg: SimConfig, blocks: BlockSet, physics: ContactPhysics | None = None) -> str:
    """MJCF text of the table, the floating gripper and the blocks (contact settings below).

    Friction: between geoms of equal contact priority MuJoCo takes the larger of the two
    coefficients, and with unequal priorities the higher-priority geom's. The fingers have
    priority 1, so a finger–block contact has exactly physics.finger_friction; the blocks and
    the table share physics.block_friction, so block–block and block–table contacts have it."""
    g = cfg.gripper
    ph = physics or ContactPhysics.from_config(cfg)
    block_xml = "\n".join(
        f'<body name="block{i}" pos="{3 + i * 0.2} 3 0.05"><freejoint name="block{i}"/>'
        f'<geom name="block{i}" class="block" size="{h[0]:.5f} {h[1]:.5f} {h[2]:.5f}" '
        f'rgba="{c[0]:.3f} {c[1]:.3f} {c[2]:.3f} 1"/></body>'
        for i, (h, c) in enumerate(zip(blocks.half_sizes, blocks.rgb))
    )
    return f"""
<mujoco model="pushgrasp">
  <option timestep="{cfg.timestep}" integrator="implicitfast" cone="elliptic" impratio="10">
    <flag sleep="enable"/>
  </option>
  <default>
    <geom condim="4" solref="0.004 1" solimp="0.95 0.99 0.001"/>
    <default class="block"><geom type="box" density="{ph.block_density}"
      friction="{ph.block_friction} 0.005 0.0001"/></default>
    <default class="finger"><geom type="box" friction="{ph.finger_friction} 0.005 0.0001"
      priority="1" group="3" mass="0.05"/></default>
  </default>
  <worldbody>
    <geom name="table" type="plane" size="5 5 0.1" rgba="0.55 0.55 0.58 1"
      friction="{ph.block_friction} 0.005 0.0001"/>
{_gripper_xml(g)}    {block_xml}
  </worldbody>
  <contact><exclude body1="finger_l" body2="finger_r"/></contact>
{_actuator_xml(g, ph)}</mujoco>
"""


def _gripper_xml(g) -> str:
    """The floating gripper's body: slide x/y/z and yaw joints, the palm, two sliding fingers."""
    t, w, length = g.finger_thickness, g.finger_width, g.finger_length
    palm_half_x = g.max_opening / 2 + t
    return f"""    <body name="gripper" pos="0 0 0" gravcomp="1">
      <joint name="gx" type="slide" axis="1 0 0" damping="50"/>
      <joint name="gy" type="slide" axis="0 1 0" damping="50"/>
      <joint name="gz" type="slide" axis="0 0 1" damping="50"/>
      <joint name="gyaw" type="hinge" axis="0 0 1" damping="5"/>
      <geom name="palm" type="box" size="{palm_half_x} {w / 2} 0.01" pos="0 0 {length + 0.01}"
        group="3" mass="0.5" contype="0" conaffinity="0"/>
      <body name="finger_l" gravcomp="1">
        <joint name="finger_l" type="slide" axis="-1 0 0" range="0 {g.finger_travel}"
          damping="{g.finger_damping}"/>
        <geom name="finger_l" class="finger" size="{t / 2} {w / 2} {length / 2}"
          pos="{-t / 2} 0 {length / 2}"/>
      </body>
      <body name="finger_r" gravcomp="1">
        <joint name="finger_r" type="slide" axis="1 0 0" range="0 {g.finger_travel}"
          damping="{g.finger_damping}"/>
        <geom name="finger_r" class="finger" size="{t / 2} {w / 2} {length / 2}"
          pos="{t / 2} 0 {length / 2}"/>
      </body>
    </body>
"""


def _actuator_xml(g, ph: ContactPhysics) -> str:
    """Position servos of the gripper's joints and fingers (finger force: the episode's)."""
    fl = f'forcerange="-{ph.finger_force} {ph.finger_force}"'
    return f"""  <actuator>
    <position name="gx" joint="gx" kp="3000" ctrlrange="-5 5" forcerange="-60 60"/>
    <position name="gy" joint="gy" kp="3000" ctrlrange="-5 5" forcerange="-60 60"/>
    <position name="gz" joint="gz" kp="3000" ctrlrange="-1 5" forcerange="-40 40"/>
    <position name="gyaw" joint="gyaw" kp="300" ctrlrange="-20 20"/>
    <position name="finger_l" joint="finger_l" kp="{g.finger_kp}" {fl}
      ctrlrange="-0.01 {g.finger_travel}"/>
    <position name="finger_r" joint="finger_r" kp="{g.finger_kp}" {fl}
      ctrlrange="-0.01 {g.finger_travel}"/>
  </actuator>
"""


# Joint / actuator order of the gripper in qpos and ctrl (fixed by build_mjcf).
GX, GY, GZ, GYAW, FINGER_L, FINGER_R = range(6)
_GRIPPER_DOF = 6


class Scene:
    """One simulated table: a MuJoCo model and data plus which blocks are still on the table."""

    def __init__(self, cfg: SimConfig | None = None):
        self.cfg = (cfg or SimConfig()).validate()
        self.model: mujoco.MjModel | None = None
        self.data: mujoco.MjData | None = None
        self.blocks: BlockSet | None = None
        self.active = np.zeros(0, dtype=bool)
        self.family = "pile"
        """Family of the current scene (sim.families), or "given" for blocks placed by the
        caller."""
        self.layout = None
        """The packed or tight layout (clusters, gaps) of the current scene, if one."""
        self.physics = ContactPhysics.from_config(self.cfg)
        """The contact physics of the current episode (sim.physics)."""

    # ----------------------------------------------------------------- construction
    def reset(self, rng: np.random.Generator, blocks: BlockSet | None = None,
              poses: np.ndarray | None = None, attempts: int = 3) -> None:
        """New episode: sample blocks (unless given), build the model, drop and settle them.

        poses (K, 7) = (x, y, z, qw, qx, qy, qz) places blocks exactly instead of dropping.
        A drop whose physics blows up is redone (the generator moves on, so a seed still
        determines the outcome); SimError is raised after `attempts` failures.
        """
        self.physics = episode_physics(self.cfg, rng)
        for attempt in range(attempts):
            try:
                return self._reset_once(rng, blocks, poses)
            except SimError:
                if attempt == attempts - 1:
                    raise

    def _reset_once(self, rng, blocks, poses) -> None:
        square, self.layout = None, None
        self.family = "given" if blocks is not None else choose_family(self.cfg, rng)
        if self.family == "dense":
            k = self.cfg.num_objects
            half = dense_half_sizes(self.cfg, rng)
            blocks = BlockSet(half, BlockSet.sample(self.cfg, rng).rgb[:k])
            square = self.cfg.dense_square
        elif self.family in ("packed", "tight"):
            layout = (packed_layout if self.family == "packed" else tight_layout)(self.cfg, rng)
            rgb = BlockSet.sample(replace(self.cfg, num_objects=len(layout.half_sizes)), rng).rgb
            blocks, poses = BlockSet(layout.half_sizes, rgb), layout.poses
            self.layout = layout
        self.blocks = blocks if blocks is not None else BlockSet.sample(self.cfg, rng)
        self.model = mujoco.MjModel.from_xml_string(build_mjcf(self.cfg, self.blocks, self.physics))
        self.data = mujoco.MjData(self.model)
        k = len(self.blocks.half_sizes)
        self.active = np.zeros(k, dtype=bool)
        self._block_body = np.array([self.model.body(f"block{i}").id for i in range(k)])
        self._block_geom = np.array([self.model.geom(f"block{i}").id for i in range(k)])
        self._block_qadr = np.array([self.model.jnt_qposadr[self.model.joint(f"block{i}").id]
                                     for i in range(k)])
        self._block_vadr = np.array([self.model.jnt_dofadr[self.model.joint(f"block{i}").id]
                                     for i in range(k)])
        self.finger_geoms = (self.model.geom("finger_l").id, self.model.geom("finger_r").id)
        self.park_gripper()
        self.park(np.arange(k))
        if poses is not None:
            for i in range(k):
                self._unpark(i)
            self._place(np.arange(k), np.asarray(poses, dtype=np.float64))
            self.settle()
        else:
            self._drop(np.arange(k), rng, square)
            for _ in range(self.cfg.max_redrops):
                outside = np.flatnonzero(self.active & ~self.in_workspace())
                if len(outside) == 0:
                    break
                self._drop(outside, rng, square)
        self.remove_outside()

    def park_gripper(self) -> None:
        """Send the gripper home (beside the table), open and at rest."""
        d, g = self.data, self.cfg.gripper
        d.qpos[:_GRIPPER_DOF] = [*g.home, 0, g.finger_travel, g.finger_travel]
        d.ctrl[:] = d.qpos[:_GRIPPER_DOF]
        d.qvel[:_GRIPPER_DOF] = 0
        mujoco.mj_forward(self.model, d)

    def _place(self, ids: np.ndarray, poses: np.ndarray) -> None:
        for i, pose in zip(ids, poses):
            a, v = self._block_qadr[i], self._block_vadr[i]
            self.data.qpos[a : a + 7] = pose
            self.data.qvel[v : v + 6] = 0
        mujoco.mj_forward(self.model, self.data)

    def _drop(self, ids: np.ndarray, rng: np.random.Generator, square: float | None = None) -> None:
        """Release blocks one after another above the workspace centre, then settle.

        Each block appears at a random point within drop_radius of the centre (or, given
        `square`, of a square of that side centred on the workspace), at drop_height or
        just above the highest block under it so that nothing starts interpenetrating, with a
        random orientation, drop_interval after the previous one; the pile then comes to rest.
        """
        cfg = self.cfg
        interval = max(1, int(cfg.drop_interval / cfg.timestep))
        self._set_drop_damping(ids, cfg.drop_damping)
        for i in ids:
            if square is None:
                r = cfg.drop_radius * np.sqrt(rng.uniform())
                a = rng.uniform(0, 2 * np.pi)
                xy = np.array([r * np.cos(a), r * np.sin(a)])
            else:
                xy = rng.uniform(-square / 2, square / 2, size=2)
            quat = rng.normal(size=4)
            reach = np.linalg.norm(self.blocks.half_sizes, axis=1)
            below = self.active.copy()
            below[i] = False
            below &= np.linalg.norm(self.block_positions()[:, :2] - xy, axis=1) < reach + reach[i]
            top = self.block_tops()[below].max(initial=0.0)
            z = max(cfg.drop_height, top + reach[i] + 0.005)
            self._unpark(i)
            self._place([i], [np.concatenate([xy, [z],
                                              quat / np.linalg.norm(quat)])])
            self.step(interval)
        self.settle(cfg.settle_time)
        self._set_drop_damping(ids, 0.0)
        self.settle(0.2)

    def _set_drop_damping(self, ids, rate: float) -> None:
        """Damp block motion at `rate` (1/s) — a stand-in for a gentle release that keeps
        falling blocks in a pile instead of scattering them across the table."""
        for i in ids:
            v, b = self._block_vadr[i], self._block_body[i]
            self.model.dof_damping[v : v + 3] = rate * self.model.body_mass[b]
            self.model.dof_damping[v + 3 : v + 6] = rate * self.model.body_inertia[b]

    # ----------------------------------------------------------------- stepping
    def step(self, nstep: int) -> None:
        """Advance the physics; raise SimError on a blow-up."""
        mujoco.mj_step(self.model, self.data, nstep=nstep)
        self.check()

    def check(self) -> None:
        d = self.data
        if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0:
            raise SimError("unstable accelerations (MuJoCo reset the state)")
        if not np.all(np.isfinite(d.qpos)) or not np.all(np.isfinite(d.qvel)):
            raise SimError("non-finite state")
        pos = self.block_positions()[self.active]
        if len(pos) and np.abs(pos).max() > self.cfg.escape_distance:
            raise SimError("a block was flung out of the scene")

    def settle(self, max_time: float = 0.6, chunk: int = 25) -> None:
        """Step until every active block is slower than settle_speed or max_time has passed."""
        steps = int(max_time / self.cfg.timestep)
        done = 0
        while done < steps:
            self.step(chunk)
            done += chunk
            if self.max_block_speed() < self.cfg.settle_speed:
                break

    def max_block_speed(self) -> float:
        if not self.active.any():
            return 0.0
        idx = self._block_vadr[self.active][:, None] + np.arange(3)
        return float(np.abs(self.data.qvel[idx]).max())

    # ----------------------------------------------------------------- blocks
    def block_positions(self) -> np.ndarray:
        """(K, 3) block centres (parked blocks included)."""
        return self.data.xpos[self._block_body].copy()

    def block_rotations(self) -> np.ndarray:
        """(K, 3, 3) block orientations; columns are the block's axes in the world."""
        return self.data.xmat[self._block_body].reshape(-1, 3, 3).copy()

    def block_tops(self) -> np.ndarray:
        """(K,) highest corner of each block above the table."""
        rot = self.block_rotations()
        reach = np.einsum("bj,bj->b", np.abs(rot[:, 2, :]), self.blocks.half_sizes)
        return self.block_positions()[:, 2] + reach

    def in_workspace(self) -> np.ndarray:
        """(K,) whether each block centre lies over the workspace square and near the table."""
        pos = self.block_positions()
        half = self.cfg.workspace_size / 2
        return (np.abs(pos[:, 0]) <= half) & (np.abs(pos[:, 1]) <= half) & (pos[:, 2] > -0.05)

    def park(self, ids) -> None:
        """Take blocks off the table for good: collision-free, weightless, far away, at rest."""
        for i in np.atleast_1d(ids):
            i = int(i)
            self.active[i] = False
            g, b = self._block_geom[i], self._block_body[i]
            self.model.geom_contype[g] = 0
            self.model.geom_conaffinity[g] = 0
            self.model.body_gravcomp[b] = 1.0
            a, v = self._block_qadr[i], self._block_vadr[i]
            self.data.qpos[a : a + 7] = [3 + 0.2 * i, 3, 0.05, 1, 0, 0, 0]
            self.data.qvel[v : v + 6] = 0
        mujoco.mj_forward(self.model, self.data)

    def _unpark(self, i: int) -> None:
        """Put a parked block back into play (collisions and gravity on)."""
        self.active[i] = True
        self.model.geom_contype[self._block_geom[i]] = 1
        self.model.geom_conaffinity[self._block_geom[i]] = 1
        self.model.body_gravcomp[self._block_body[i]] = 0.0

    def remove_outside(self) -> np.ndarray:
        """Park active blocks that left the workspace; return their ids (the lost blocks)."""
        lost = np.flatnonzero(self.active & ~self.in_workspace())
        if len(lost):
            self.park(lost)
        return lost

    def active_boxes(self):
        """(pos, rot, half, rgb) of the blocks still on the table, for the camera."""
        a = self.active
        return (self.block_positions()[a], self.block_rotations()[a],
                self.blocks.half_sizes[a], self.blocks.rgb[a])

    def touching_fingers(self) -> np.ndarray:
        """(K,) number of distinct fingers (0–2) each block is in contact with."""
        d = self.data
        counts = np.zeros(len(self.active), dtype=int)
        geom_to_block = {int(g): i for i, g in enumerate(self._block_geom)}
        seen = set()
        for c in d.contact[: d.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            for f, other in ((g1, g2), (g2, g1)):
                if f in self.finger_geoms and other in geom_to_block:
                    key = (f, other)
                    if key not in seen:
                        seen.add(key)
                        counts[geom_to_block[other]] += 1
        return counts
