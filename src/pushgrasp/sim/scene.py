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

from pushgrasp.config import OBJECT_FAMILY_OBJECTS, SimConfig, replace
from pushgrasp.sim.families import (
    OBJECT_FAMILIES,
    choose_family,
    dense_half_sizes,
    object_specs,
    packed_layout,
    tight_layout,
)
from pushgrasp.sim.objects import ROLLING_CLASS, ObjectSpec, body_xml
from pushgrasp.sim.physics import ContactPhysics, episode_physics
from pushgrasp.sim.raycast import PartTable, Posed
from pushgrasp.sim.shape_clusters import shape_cluster_scene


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
    block_xml = "\n".join(
        f'<body name="block{i}" pos="{3 + i * 0.2} 3 0.05"><freejoint name="block{i}"/>'
        f'<geom name="block{i}" class="block" size="{h[0]:.5f} {h[1]:.5f} {h[2]:.5f}" '
        f'rgba="{c[0]:.3f} {c[1]:.3f} {c[2]:.3f} 1"/></body>'
        for i, (h, c) in enumerate(zip(blocks.half_sizes, blocks.rgb))
    )
    return _mjcf(cfg, physics, "block", ' type="box"', "", block_xml)


def build_object_mjcf(cfg: SimConfig, objects, physics: ContactPhysics | None = None) -> str:
    """MJCF text of the table, the gripper and objects of any parts (sim.objects): body
    object{i} with freejoint object{i}, geoms (and hull meshes) object{i}_{j}; the contact
    settings of build_mjcf, an object's own density where it has one."""
    assets, bodies = [], []
    for i, spec in enumerate(objects):
        a, b = body_xml(spec, f"object{i}", (3 + i * 0.2, 3, 0.05), "object")
        assets.append(a)
        bodies.append(b)
    asset = f"  <asset>{''.join(assets)}</asset>\n" if any(assets) else ""
    return _mjcf(cfg, physics, "object", "", asset, "\n".join(bodies))


def _mjcf(cfg: SimConfig, physics, body_class: str, body_type: str, asset: str,
          bodies: str) -> str:
    """The scene's MJCF around its bodies (build_mjcf's text for blocks, unchanged)."""
    g = cfg.gripper
    ph = physics or ContactPhysics.from_config(cfg)
    return f"""
<mujoco model="pushgrasp">
  <option timestep="{cfg.timestep}" integrator="implicitfast" cone="elliptic" impratio="10">
    <flag sleep="enable"/>
  </option>
  <default>
    <geom condim="4" solref="0.004 1" solimp="0.95 0.99 0.001"/>
    <default class="{body_class}"><geom{body_type} density="{ph.block_density}"
      friction="{ph.block_friction} 0.005 0.0001"/>{_rolling_class(cfg, ph, body_class)}</default>
    <default class="finger"><geom type="box" friction="{ph.finger_friction} 0.005 0.0001"
      priority="1" group="3" mass="0.05"/></default>
  </default>
{asset}  <worldbody>
    <geom name="table" type="plane" size="5 5 0.1" rgba="0.55 0.55 0.58 1"
      friction="{ph.block_friction} 0.005 0.0001"/>
{_gripper_xml(g)}    {bodies}
  </worldbody>
  <contact><exclude body1="finger_l" body2="finger_r"/></contact>
{_actuator_xml(g, ph)}</mujoco>
"""


def _rolling_class(cfg: SimConfig, ph: ContactPhysics, body_class: str) -> str:
    """The default class of objects' non-box parts (sim.objects.ROLLING_CLASS): condim 6, so
    their contacts resist rolling by SimConfig.rolling_friction; none for the block scene."""
    if body_class != "object":
        return ""
    return (f'<default class="{ROLLING_CLASS}"><geom condim="6" '
            f'friction="{ph.block_friction} 0.005 {cfg.rolling_friction}"/></default>')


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
    """One simulated table: a MuJoCo model and data plus which objects are still on the table.

    Objects are blocks (a BlockSet: the MJCF of build_mjcf and the analytic box camera, as the
    shipped weights saw them) or any ObjectSpecs (sim.objects: build_object_mjcf, one body of
    several geoms each, and the part ray-caster). `objects` lists them either way; `blocks` and
    `active_boxes` are the box scenes' names, kept for them."""

    def __init__(self, cfg: SimConfig | None = None):
        self.cfg = (cfg or SimConfig()).validate()
        self.model: mujoco.MjModel | None = None
        self.data: mujoco.MjData | None = None
        self.blocks: BlockSet | None = None
        """The blocks of a box scene (None when the scene holds other objects)."""
        self.objects: list[ObjectSpec] = []
        """Every object of the scene, blocks as single-box objects."""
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
              poses: np.ndarray | None = None, attempts: int = 3,
              objects=None) -> None:
        """New episode: sample blocks (unless given), build the model, drop and settle them.

        objects (a list of ObjectSpec) instead of blocks puts those objects on the table; a
        list of boxes only (ObjectSpec.from_box) is simulated exactly as the same BlockSet.
        poses (K, 7) = (x, y, z, qw, qx, qy, qz) places blocks exactly instead of dropping.
        A drop whose physics blows up is redone (the generator moves on, so a seed still
        determines the outcome); SimError is raised after `attempts` failures.
        """
        self.physics = episode_physics(self.cfg, rng)
        for attempt in range(attempts):
            try:
                return self._reset_once(rng, blocks, poses, objects)
            except SimError:
                if attempt == attempts - 1:
                    raise

    def _reset_once(self, rng, blocks, poses, objects=None) -> None:
        square, self.layout = None, None
        if objects is not None:
            blocks = _as_blocks(objects)
            objects = None if blocks is not None else list(objects)
        given = blocks is not None or objects is not None
        self.family = "given" if given else choose_family(self.cfg, rng)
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
        elif self.family == "shape-clusters":
            objects, poses = shape_cluster_scene(self.cfg, rng)
        elif self.family in OBJECT_FAMILIES:
            cfg = self.cfg
            if cfg.scene_family == "mixture":  # a mixture's num_objects is the block piles'
                cfg = replace(cfg, num_objects=min(cfg.num_objects, OBJECT_FAMILY_OBJECTS))
            objects = object_specs(self.family, cfg, rng)
        if objects is None:
            self.blocks = blocks if blocks is not None else BlockSet.sample(self.cfg, rng)
            self._build(build_mjcf(self.cfg, self.blocks, self.physics), "block",
                        [ObjectSpec.from_box(h, c) for h, c in zip(self.blocks.half_sizes,
                                                                   self.blocks.rgb)])
        else:
            self.blocks = None
            self._build(build_object_mjcf(self.cfg, objects, self.physics), "object", objects)
        k = len(self.objects)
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

    def _build(self, xml: str, prefix: str, objects) -> None:
        """Compile the model and look up each object's body, joint and geoms."""
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        m, k = self.model, len(objects)
        self.objects = list(objects)
        self.active = np.zeros(k, dtype=bool)
        self._block_body = np.array([m.body(f"{prefix}{i}").id for i in range(k)], dtype=int)
        self._block_qadr = np.array([m.jnt_qposadr[m.joint(f"{prefix}{i}").id]
                                     for i in range(k)], dtype=int)
        self._block_vadr = np.array([m.jnt_dofadr[m.joint(f"{prefix}{i}").id]
                                     for i in range(k)], dtype=int)
        self.object_geoms = [np.flatnonzero(m.geom_bodyid == b) for b in self._block_body]
        """Geom ids of each object's parts."""
        self._block_geom = np.array([g[0] for g in self.object_geoms], dtype=int)
        """Each object's first geom (a block's only one)."""
        self._geom_object = np.full(m.ngeom, -1)
        for i, g in enumerate(self.object_geoms):
            self._geom_object[g] = i
        self._radius = np.array([s.radius for s in self.objects])
        self.parts = PartTable.from_objects(self.objects)
        """Every part of every object, for the ray-cast camera (sim.raycast)."""
        self.finger_geoms = (m.geom("finger_l").id, m.geom("finger_r").id)

    @property
    def boxes_only(self) -> bool:
        """Whether the scene is a BlockSet (build_mjcf, the analytic box camera)."""
        return self.blocks is not None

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
            reach = (np.linalg.norm(self.blocks.half_sizes, axis=1) if self.boxes_only
                     else self._radius)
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
        """(K,) highest point of each object above the table (a block's highest corner, an
        object's highest hull point)."""
        rot = self.block_rotations()
        if self.boxes_only:
            reach = np.einsum("bj,bj->b", np.abs(rot[:, 2, :]), self.blocks.half_sizes)
        else:
            reach = np.array([s.support(r[2:3, :])[0] for s, r in zip(self.objects, rot)])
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
            g, b = self.object_geoms[i], self._block_body[i]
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
        self.model.geom_contype[self.object_geoms[i]] = 1
        self.model.geom_conaffinity[self.object_geoms[i]] = 1
        self.model.body_gravcomp[self._block_body[i]] = 0.0

    def remove_outside(self) -> np.ndarray:
        """Park active blocks that left the workspace; return their ids (the lost blocks)."""
        lost = np.flatnonzero(self.active & ~self.in_workspace())
        if len(lost):
            self.park(lost)
        return lost

    def active_boxes(self):
        """(pos, rot, half, rgb) of the blocks still on the table, for the box camera (box
        scenes only: other objects go through `active_parts`)."""
        if not self.boxes_only:
            raise ValueError("active_boxes: this scene holds objects other than blocks; use "
                             "active_parts (sim.raycast) for its camera")
        a = self.active
        return (self.block_positions()[a], self.block_rotations()[a],
                self.blocks.half_sizes[a], self.blocks.rgb[a])

    def active_parts(self) -> Posed:
        """The parts of the objects still on the table, placed in the world (sim.raycast)."""
        return self.parts.posed(self.block_positions(), self.block_rotations(), self.active)

    def touching_fingers(self) -> np.ndarray:
        """(K,) number of distinct fingers (0–2) each object is in contact with (by any of its
        geoms)."""
        d = self.data
        counts = np.zeros(len(self.active), dtype=int)
        owner = self._geom_object
        seen = set()
        for c in d.contact[: d.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            for f, other in ((g1, g2), (g2, g1)):
                if f in self.finger_geoms and owner[other] >= 0:
                    key = (f, int(owner[other]))
                    if key not in seen:
                        seen.add(key)
                        counts[owner[other]] += 1
        return counts


def _as_blocks(objects) -> BlockSet | None:
    """The BlockSet of a list of plain boxes (ObjectSpec.is_box, no density of their own), so
    that they are simulated exactly as blocks; None for any other objects."""
    if not objects or not all(s.is_box and s.density is None for s in objects):
        return None
    return BlockSet(np.array([s.half_sizes for s in objects]), np.array([s.rgb for s in objects]))
