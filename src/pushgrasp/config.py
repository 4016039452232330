"""Every constant of the world in one place: geometry, physics, gripper and episode rules.

Modules read these dataclasses; no number describing the table, the camera or the gripper is
written anywhere else. All lengths are metres, angles radians, times seconds.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field


class ConfigError(ValueError):
    """An invalid configuration value; the message names the field."""


# ---------------------------------------------------------------------------- shared facts
# Each fact below is written here only (tests/test_config_facts.py keeps it so); the modules
# that need one import it.

GRASP, PUSH = 0, 1
"""The env's action encoding of the two primitives (action["primitive"])."""
WORKSPACE_SIZE = 0.5
"""Side of the square workspace on the table (m), centred on the world origin."""
WORKSPACE_BOUNDS = (-WORKSPACE_SIZE / 2, WORKSPACE_SIZE / 2, -WORKSPACE_SIZE / 2,
                    WORKSPACE_SIZE / 2)
"""(xmin, xmax, ymin, ymax) of the workspace (m): ±0.25 m."""
OCCUPIED_HEIGHT = 0.005
"""Metres: a heightmap pixel higher than this above the table is part of a block (5 mm)."""
CHANGE_HEIGHT = 0.01
"""Metres a heightmap pixel must move between two views to count as changed (1 cm, VPG's)."""
CHANGED_PIXELS = 10
"""A scene (or the neighbourhood of a failed grasp) changed when at least this many heightmap
pixels moved by more than CHANGE_HEIGHT."""
DEFAULT_THRESHOLD = 0.7
"""The full system's default push threshold τ (a grasp is executed when Q ≥ τ)."""

TRAIN_SEED_START = 0
"""Training and data collection use seeds [TRAIN_SEED_START, VALIDATION_SEED_START)."""
VALIDATION_SEED_START = 900_000
"""Seeds [VALIDATION_SEED_START, TEST_SEED_START) are kept for choosing settings; no training
run draws them."""
TEST_SEED_START = 1_000_000
"""Evaluation uses seeds from here on, so test scenes are never trained on."""


@dataclass(frozen=True)
class GripperConfig:
    """Floating parallel-jaw gripper (slide x/y/z + yaw hinge, two coupled fingers)."""

    max_opening: float = 0.065
    """Largest gap between the inner finger faces; a 5 cm block side fits."""
    finger_thickness: float = 0.010
    """Finger size along the closing axis."""
    finger_width: float = 0.020
    """Finger size across the closing axis."""
    finger_length: float = 0.050
    """Vertical finger length below the palm."""
    finger_force: float = 20.0
    """Force limit of the finger actuator (N); measured on this simulator, at least 15 N is
    needed for a grasp to hold."""
    finger_friction: float = 0.8
    """Sliding friction of the finger pads (μ), used as it is for every finger–block and
    finger–table contact: the finger geoms have contact priority 1 (sim.scene.build_mjcf), and
    MuJoCo takes the friction of the higher-priority geom, where between equal priorities it
    would take the larger of the two. 0.8: rubber or silicone pads on wood, cardboard or plastic
    measure about 0.5–1.0 (Dex-Net scores grasps at μ = 0.5; GraspNet-1Billion grades them at μ
    0.1–1.0). The earlier 1.5 held grasps closing up to atan(1.5) = 56° off a face normal, so a
    cube lifted by two corners; at 0.8 the friction cone is 39°, at 0.5 27°. Results across
    0.5–1.5 are in the README's robustness table."""
    finger_kp: float = 2000.0
    """Position-servo gain of each finger (N/m)."""
    finger_damping: float = 100.0
    """Viscous damping of each finger slide (N·s/m). The fingers close no faster than
    finger_force / finger_damping: 0.2 m/s a finger at 20 N. Real parallel grippers close at
    most about that fast (a Schunk WSG 50 at 420 mm/s in all, 0.21 m/s a finger; a Robotiq
    2F-85 at up to 150 mm/s in all). Faster fingers fling neighbours: the first version's 5
    N·s/m (4 m/s) caused most lost blocks, and 25 (0.8 m/s, the default until the agents were
    retrained for this value) still flung blocks out of packed rows. On validation scenes
    (seeds 900 000+) with the agents trained at 25, 100 lost no block on pile, packed, tight
    and dense scenes with grasp success level (docs/results.md, "Losses")."""
    grasp_depth: float = 0.020
    """How far below the heightmap value at the pixel the fingertips descend."""
    min_tip_height: float = 0.004
    """Fingertips never go lower than this above the table."""
    home: tuple[float, float, float] = (0.6, 0.6, 0.3)
    """Where the gripper waits between actions: beside the table, clear of falling blocks."""
    lift_height: float = 0.20
    """Fingertip height after a grasp's lift (≥ 15 cm above the table)."""
    push_clearance: float = 0.010
    """Fingertip height above the heightmap value at the push start pixel."""
    push_length: float = 0.10
    """Distance travelled by a push."""
    speed: float = 0.5
    """Cartesian speed of scripted motions (m/s)."""
    push_speed: float = 0.25
    """Speed along a push: slow enough that pushed blocks barely slide on after it stops."""

    @property
    def finger_travel(self) -> float:
        """Travel of one finger from closed (faces touching) to fully open."""
        return self.max_opening / 2

    def validate(self, where: str = "sim.gripper") -> GripperConfig:
        """Raise ConfigError naming the first invalid field; return self for chaining."""
        for name, lo, hi, lo_open in (
                ("max_opening", 0, 0.5, True), ("finger_thickness", 0, 0.1, True),
                ("finger_width", 0, 0.2, True), ("finger_length", 0, 0.5, True),
                ("finger_force", 0, None, True), ("finger_friction", 0, None, True),
                ("finger_kp", 0, None, True), ("finger_damping", 0, None, False),
                ("grasp_depth", 0, 0.5, False), ("min_tip_height", 0, 0.5, False),
                ("lift_height", 0, 1.0, True), ("push_clearance", 0, 0.5, False),
                ("push_length", 0, 2.0, True), ("speed", 0, 10.0, True),
                ("push_speed", 0, 10.0, True)):
            _finite(f"{where}.{name}", getattr(self, name), lo, hi, lo_open=lo_open)
        h = self.home
        if (not isinstance(h, (tuple, list)) or len(h) != 3
                or not all(_is_real(x) and math.isfinite(x) for x in h) or not 0 < h[2] <= 2.0):
            raise ConfigError(f"{where}.home must be 3 finite numbers (x, y, z) with z in "
                              f"(0, 2] m, got {h!r}")
        return self


CAMERAS = ("exact", "projected", "projected-noisy")
"""How the observation's heightmap is made (SimConfig.camera)."""
BOX_FAMILIES = ("pile", "dense", "packed", "tight")
"""The families of boxes (the shipped weights were trained on these)."""
GENERATED_FAMILIES = (*BOX_FAMILIES, "shapes", "novel")
"""The families a mixture draws from, in the order of SimConfig.mixture_weights."""
HELDOUT_FAMILIES = ("novel-heldout",)
"""Families for evaluation only: no training stage accepts them (check_training_family)."""
ARRANGED_FAMILIES = ("shape-clusters",)
"""Families of objects laid in arrangements (sim.shape_clusters), outside the mixture."""
SCENE_FAMILIES = (*GENERATED_FAMILIES, "mixture", *ARRANGED_FAMILIES, *HELDOUT_FAMILIES)
"""Scene families (pushgrasp.sim.families): loose piles, VPG-like dense piles, packed
clusters, tight clusters that no grasp can open, VPG's toy shapes, novel training objects, a
per-episode mixture for training, VPG-case-like clusters of toy shapes (sim.shape_clusters),
and the held-out novel objects (test only)."""
OBJECT_FAMILY_OBJECTS = 12
"""Default object count of the shapes, novel and novel-heldout families (family_num_objects;
--objects / num_objects overrides it). VPG trains and tests with 10 objects on a 0.448 m square;
the same density on our 0.5 m workspace is 10 × (0.5 / 0.448)² = 12.5 objects. The shapes are up
to 10 cm long, several times a 2–5 cm block's volume, so 25 of them would heap far above a block
pile."""
SHAPE_CLUSTER_OBJECTS = 8
"""Most objects of a shape-clusters scene (2 clusters of up to 5 each and 2 loose shapes would
be 12; VPG's cases hold 3–6)."""
FAMILY_OBJECTS = {"shapes": OBJECT_FAMILY_OBJECTS, "novel": OBJECT_FAMILY_OBJECTS,
                  "novel-heldout": OBJECT_FAMILY_OBJECTS, "shape-clusters": SHAPE_CLUSTER_OBJECTS}
"""Families whose default object count is not SimConfig.num_objects (25 blocks)."""


def family_num_objects(family: str, num_objects: int | None = None) -> int | None:
    """Objects per scene of `family` when it is chosen by name (a Gymnasium id, --family,
    a table suite): num_objects if given, else the family's default (FAMILY_OBJECTS), else
    None (SimConfig.num_objects applies)."""
    return num_objects if num_objects is not None else FAMILY_OBJECTS.get(family)


@dataclass(frozen=True)
class SimConfig:
    """The simulated table, camera and block distribution."""

    num_objects: int = 25
    workspace_size: float = WORKSPACE_SIZE
    """Side of the square workspace centred on the world origin; the table top is z = 0."""
    heightmap_size: int = 100
    """Pixels per heightmap side (5 mm/pixel on the default workspace)."""
    block_min_side: float = 0.02
    block_max_side: float = 0.05
    drop_height: float = 0.30
    """Height of the top layer of falling blocks above the table."""
    drop_radius: float = 0.06
    """Blocks fall from random points within this radius of the workspace centre."""
    drop_damping: float = 8.0
    """Damping rate (1/s) on falling blocks while the pile forms; removed once it rests."""
    drop_interval: float = 0.05
    """Simulated time between the release of one block and the next."""
    timestep: float = 0.002
    block_friction: float = 0.5
    """Sliding friction (μ) of every block–block and block–table contact (the table geom has
    the same coefficient, so MuJoCo's larger-of-two rule gives exactly this value). 0.5: wood
    on wood is about 0.25–0.5 and ABS plastic on itself about 0.5 (engineering handbook
    tables); the earlier 1.0 let piles and clusters hold each other up more than real blocks
    do."""
    rolling_friction: float = 0.001
    """Rolling resistance (m: the lever arm of the normal force) of every contact of an
    object's round or mesh part (a cylinder, sphere, capsule, ellipsoid or hull; condim 6).
    Engineering tables give about 1.5 mm for wood rolling on wood and 1.3 mm for wood on steel
    (0.06 in and 0.05 in); 1 mm is below both. Without it (MuJoCo's condim 4) a cylinder
    lying on the table rolls on at any speed it is given until it leaves the table, as no real
    one does. Box parts keep condim 4: a face resting on the table cannot roll."""
    block_density: float = 500.0
    """kg/m³: pine or beech wood is about 400–700, ABS plastic about 1050 (solid)."""
    randomize_physics: bool = False
    """Draw the contact friction, block density and finger force per episode from the ranges
    below (domain randomisation for training; pushgrasp.sim.physics). Off by default: every
    episode then uses the fields above. The draw comes from its own stream of the episode's
    seed, so scenes are the same with it on or off, and it is recorded in info["physics"]."""
    finger_friction_range: tuple[float, float] = (0.4, 1.2)
    """Finger–block μ drawn per episode when randomize_physics (covers real pads, 0.5–1.0)."""
    block_friction_range: tuple[float, float] = (0.3, 1.0)
    """Block–block and block–table μ drawn per episode when randomize_physics."""
    density_range: tuple[float, float] = (250.0, 1000.0)
    """Block density (kg/m³) drawn per episode when randomize_physics: ×0.5 to ×2 of 500."""
    finger_force_range: tuple[float, float] = (15.0, 25.0)
    """Finger force limit (N) drawn per episode when randomize_physics (15 N was the least
    that held, measured on this simulator; 20 N is the default)."""
    settle_time: float = 1.5
    """Longest simulated time a drop may take to come to rest."""
    settle_speed: float = 0.01
    """Blocks are at rest when every block moves slower than this (m/s)."""
    max_redrops: int = 5
    """Attempts to re-drop blocks that settled outside the workspace."""
    escape_distance: float = 2.0
    """A block farther than this from the origin means the physics blew up."""
    scene_family: str = "pile"
    """How scenes are made: one of SCENE_FAMILIES (see pushgrasp.sim.families)."""
    mixture_weights: tuple[float, ...] = (0.15, 0.25, 0.3, 0.3, 0.0, 0.0)
    """Probabilities of pile, dense, packed, tight, shapes and novel scenes in the ``mixture``
    family (training); tight clusters are where the push agent has work to do. shapes and
    novel have weight 0 by default, so the mixture's draws are those of the box-only mixture
    the shipped weights were trained on (trailing zeros leave NumPy's choice unchanged); four
    weights are accepted too and mean the box families only."""
    dense_max_side: float = 0.08
    """Longest block side of a dense scene (at most one side per block exceeds block_max_side)."""
    dense_square: float = 0.25
    """Side of the square, centred on the workspace, into which dense scenes are dropped."""
    packed_max_gap: float = 0.005
    """Widest gap between neighbours in a packed cluster (narrower than a finger)."""
    camera: str = "exact"
    """What the agents see: "exact" (the top-down map ray-cast at each cell centre), "projected"
    (the paper's path: a pinhole depth camera 0.5 m above the workspace centre, its depth image
    projected into the grid; pushgrasp.perception) or "projected-noisy" (the same with
    sim.rgbd_camera.DepthNoise: range noise, edge dropouts, a small calibration error)."""
    gripper: GripperConfig = field(default_factory=GripperConfig)

    @property
    def pixel_size(self) -> float:
        return self.workspace_size / self.heightmap_size

    def validate(self) -> SimConfig:
        """Raise ConfigError naming the first invalid field (``sim.<field>``, or
        ``sim.gripper.<field>``); return self for chaining. Every number must be finite and in
        its range, and the fields must agree with each other: the gripper fits in the
        workspace and waits outside it, some block fits between the fingers, drops stay within
        the workspace and below escape_distance."""
        self._check_sizes()
        self._check_drop()
        self._check_family_and_physics()
        self._check_family_sizes()
        return self

    def _check_sizes(self) -> None:
        """The gripper, the counts, and the block and workspace sizes, which must agree."""
        self.gripper.validate()
        _integer("sim.num_objects", self.num_objects, 1, MAX_OBJECTS,
                 f"a positive integer, at most {MAX_OBJECTS}")
        _integer("sim.heightmap_size", self.heightmap_size, *HEIGHTMAP_SIZES)
        _finite("sim.workspace_size", self.workspace_size, 0, 2.0, lo_open=True)
        _finite("sim.block_min_side", self.block_min_side, 0, None, lo_open=True)
        _finite("sim.block_max_side", self.block_max_side, 0, None, lo_open=True)
        if not self.block_min_side <= self.block_max_side:
            raise ConfigError(
                f"block sides must satisfy 0 < block_min_side <= block_max_side, got "
                f"sim.block_min_side={self.block_min_side}, "
                f"sim.block_max_side={self.block_max_side}"
            )
        g = self.gripper
        needed = g.max_opening + 2 * g.finger_thickness
        if self.workspace_size < 2 * needed:
            raise ConfigError(
                f"sim.workspace_size {self.workspace_size} m is too small for the gripper "
                f"(needs at least {2 * needed:.3f} m)"
            )
        if not max(abs(g.home[0]), abs(g.home[1])) > self.workspace_size / 2:
            raise ConfigError(f"sim.gripper.home {tuple(g.home)} must lie outside the "
                              f"{self.workspace_size:g} m workspace (|x| or |y| > "
                              f"{self.workspace_size / 2:g}), clear of falling blocks")
        if not self.block_min_side < g.max_opening:
            raise ConfigError(f"sim.block_min_side {self.block_min_side} must be smaller than "
                              f"sim.gripper.max_opening {g.max_opening}: no block could be held")
        if not self.block_max_side <= self.workspace_size / 2:
            raise ConfigError(f"sim.block_max_side must be at most half of sim.workspace_size "
                              f"({self.workspace_size / 2:g} m), got {self.block_max_side}")

    def _check_drop(self) -> None:
        """Time step, drop, settling and escape."""
        _finite("sim.timestep", self.timestep, 0, MAX_TIMESTEP, lo_open=True)
        _finite("sim.drop_height", self.drop_height, 0, 1.0)
        _finite("sim.drop_radius", self.drop_radius, 0, self.workspace_size / 2)
        _finite("sim.drop_damping", self.drop_damping, 0, None)
        _finite("sim.drop_interval", self.drop_interval, 0, 1.0)
        _finite("sim.block_friction", self.block_friction, 0, None, lo_open=True)
        _finite("sim.rolling_friction", self.rolling_friction, 0, 0.01)
        _finite("sim.block_density", self.block_density, 0, None, lo_open=True)
        _finite("sim.settle_time", self.settle_time, 0, 60.0)
        _finite("sim.settle_speed", self.settle_speed, 0, None, lo_open=True)
        _integer("sim.max_redrops", self.max_redrops, 0, 100)
        reach = max(self.workspace_size / math.sqrt(2), self.drop_height + 2 * self.block_max_side)
        _finite("sim.escape_distance", self.escape_distance, reach, None, lo_open=True)

    def _check_family_and_physics(self) -> None:
        """The scene family, its mixture weights and the physics ranges."""
        if self.scene_family not in SCENE_FAMILIES:
            raise ConfigError(f"sim.scene_family must be one of {', '.join(SCENE_FAMILIES)}, "
                              f"got {self.scene_family!r}")
        w = self.mixture_weights
        n = len(GENERATED_FAMILIES)
        if (not isinstance(w, (tuple, list)) or len(w) not in (len(BOX_FAMILIES), n)
                or any(not _is_real(x) or not math.isfinite(x) or x < 0 for x in w)
                or sum(w) <= 0):
            raise ConfigError(f"sim.mixture_weights must be {n} finite non-negative numbers "
                              f"({', '.join(GENERATED_FAMILIES)}; or the first "
                              f"{len(BOX_FAMILIES)}) with a positive sum, got {w}")
        if not isinstance(self.randomize_physics, bool):
            raise ConfigError(f"sim.randomize_physics must be true or false, got "
                              f"{self.randomize_physics!r}")
        for name, lo, hi in (("finger_friction_range", 0, 3.0), ("block_friction_range", 0, 3.0),
                             ("density_range", 0, 20000.0), ("finger_force_range", 0, 1000.0)):
            r = getattr(self, name)
            if (not isinstance(r, (tuple, list)) or len(r) != 2
                    or not all(_is_real(x) and math.isfinite(x) for x in r)
                    or not lo < r[0] <= r[1] <= hi):
                raise ConfigError(f"sim.{name} must be 2 finite numbers (low, high) with "
                                  f"{lo:g} < low <= high <= {hi:g}, got {r!r}")

    def _check_family_sizes(self) -> None:
        """The sizes the packed and dense families and the push use."""
        g = self.gripper
        _finite("sim.packed_max_gap", self.packed_max_gap, 0, None)
        if not 0 <= self.packed_max_gap < g.finger_thickness:
            raise ConfigError(f"sim.packed_max_gap must lie in [0, finger_thickness), got "
                              f"{self.packed_max_gap}")
        _finite("sim.dense_max_side", self.dense_max_side, 0, None, lo_open=True)
        if not self.block_max_side <= self.dense_max_side < g.max_opening * 2:
            raise ConfigError(f"sim.dense_max_side must lie in [block_max_side, 2 × max_opening), "
                              f"got {self.dense_max_side}")
        if self.camera not in CAMERAS:
            raise ConfigError(f"sim.camera must be one of {', '.join(CAMERAS)}, "
                              f"got {self.camera!r}")
        _finite("sim.dense_square", self.dense_square, 0, None, lo_open=True)
        if not 0 < self.dense_square <= self.workspace_size:
            raise ConfigError(f"sim.dense_square must lie in (0, workspace_size], got "
                              f"{self.dense_square}")
        if not g.push_length <= self.workspace_size:
            raise ConfigError(f"sim.gripper.push_length must be at most sim.workspace_size "
                              f"({self.workspace_size:g} m), got {g.push_length}")


PART_TYPES = ("box", "cylinder", "capsule", "ellipsoid", "sphere", "mesh")
"""Shapes an object's part may have (scene format 2, sim.objects), with MJCF's `size` meaning;
a mesh part is the convex hull of its vertices."""
MAX_HULL_VERTICES = 256
"""Most vertices a part's convex hull may have. MuJoCo itself sets no limit (a mesh's
maxhullvert defaults to unlimited), but its convex collision searches the hull for support
points on every contact, so the project bounds it; VPG's shapes need at most a few dozen."""
MAX_OBJECTS = 100
"""Most blocks a scene may hold (SimConfig.num_objects, --objects)."""
HEIGHTMAP_SIZES = (16, 512)
"""Smallest and largest heightmap side in pixels (SimConfig.heightmap_size)."""
MAX_TIMESTEP = 0.01
"""Longest physics step (s); grasps need about 2 ms (measured on this simulator: with 5 ms
and the default gripper they failed)."""


def _is_real(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def _interval(lo, hi, lo_open, hi_open) -> str:
    if hi is None:
        return f"{'>' if lo_open else '≥'} {lo:g}"
    return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def _finite(name: str, value, lo=None, hi=None, lo_open=False, hi_open=False) -> None:
    """ConfigError unless value is a finite real number within the interval."""
    ok = _is_real(value) and math.isfinite(value)
    if ok and lo is not None:
        ok = value > lo if lo_open else value >= lo
    if ok and hi is not None:
        ok = value < hi if hi_open else value <= hi
    if not ok:
        where = "" if lo is None else " " + _interval(lo, hi, lo_open, hi_open)
        raise ConfigError(f"{name} must be a finite number{where}, got {value!r}")


def _integer(name: str, value, lo: int, hi: int, what: str | None = None) -> None:
    if not (isinstance(value, numbers.Integral) and not isinstance(value, bool)
            and lo <= value <= hi):
        raise ConfigError(f"{name} must be {what or f'an integer in [{lo}, {hi}]'}, "
                          f"got {value!r}")


@dataclass(frozen=True)
class EpisodeConfig:
    """When an episode ends (the metrics over episodes are in eval.metrics)."""

    max_consecutive_failures: int = 10
    """Truncate after this many failed grasps in a row."""
    actions_per_object: float = 3.0
    """Hard cap on actions = ceil(actions_per_object × num_objects) + max_consecutive_failures,
    so that even a one-block episode can end by the failure rule."""


PATCH_SIZE = 24
"""Side in pixels of the local patch the angle and push branches see (paper §2.2)."""

EPISODE_TIMEOUT_S = 600.0
"""Default wall-clock limit of one episode on a local worker process; a 25-block episode takes
seconds, so only a hung one reaches it (see pushgrasp.executors)."""


def check_training_seeds(first: int, count: int = 1, name: str = "seed_start") -> None:
    """ConfigError unless the seeds [first, first + count) all lie in the training range
    [TRAIN_SEED_START, VALIDATION_SEED_START): every trainer and collector checks its seeds
    here, so that none trains on validation or test scenes."""
    if not (isinstance(first, numbers.Integral) and not isinstance(first, bool)):
        raise ConfigError(f"{name} must be an integer, got {first!r}")
    last = int(first) + max(int(count), 1)
    if not TRAIN_SEED_START <= first or last > VALIDATION_SEED_START:
        span = f"{first}" if count <= 1 else f"[{first}, {last})"
        raise ConfigError(f"{name}: training seeds {span} must lie in the training range "
                          f"[{TRAIN_SEED_START}, {VALIDATION_SEED_START}) (validation seeds "
                          f"start at {VALIDATION_SEED_START}, test seeds at {TEST_SEED_START})")


def training_sim(num_objects: int, scene_family: str, camera: str, randomize_physics: bool,
                 mixture_weights=None) -> SimConfig:
    """The SimConfig of a training stage's scenes (every stage's ``sim()``; also recorded in its
    model card): None mixture weights keep SimConfig's default mixture."""
    mixture = {"mixture_weights": tuple(mixture_weights)} if mixture_weights else {}
    return SimConfig(num_objects=num_objects, scene_family=scene_family, camera=camera,
                     randomize_physics=randomize_physics, **mixture).validate()


def check_training_family(family: str, name: str = "scene_family") -> None:
    """ConfigError unless `family` may be trained on: the held-out families
    (HELDOUT_FAMILIES) are for evaluation only, so that no training run sees their objects."""
    if family in HELDOUT_FAMILIES:
        raise ConfigError(f"{name}: {family!r} is a held-out test family (evaluation only); "
                          f"train on {', '.join(GENERATED_FAMILIES)} or mixture")


def replace(cfg, **changes):
    """dataclasses.replace that reports unknown keys as ConfigError."""
    names = {f.name for f in dataclasses.fields(cfg)}
    unknown = sorted(set(changes) - names)
    if unknown:
        raise ConfigError(f"unknown config key(s) for {type(cfg).__name__}: {', '.join(unknown)}")
    return dataclasses.replace(cfg, **changes)
