"""The Gymnasium environment ``pushgrasp/Clutter-v1`` (and one id per scene family): clear a
table of blocks by grasping and pushing. :class:`ClutterEnv` documents it the way Gymnasium
documents its environments; drawing lives in `sim.drawing`, camera selection in `views`.
"""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pushgrasp.config import GRASP, PUSH, EpisodeConfig, SimConfig, family_num_objects
from pushgrasp.geometry import world_to_pixel_index
from pushgrasp.sim import primitives
from pushgrasp.sim.drawing import draw_gripper
from pushgrasp.sim.scene import BlockSet, Scene, SimError
from pushgrasp.views import HeightmapView

RESET_OPTIONS = ("scene",)
"""The keys reset(options=...) takes; any other is a ValueError naming it."""


def closing_yaw(rot: np.ndarray, half_sizes: np.ndarray) -> np.ndarray:
    """(n,) world yaw that closes the fingers across each block's narrower horizontal side.

    Of the block's three axes, the two most horizontal ones span its top view; the closing axis
    is the one of those with the smaller projected extent.
    """
    yaws = np.zeros(len(rot))
    for i, (r, h) in enumerate(zip(rot, half_sizes)):
        order = np.argsort(np.abs(r[2, :]))[:2]  # the two axes closest to the table plane
        proj = [np.linalg.norm(r[:2, a]) * h[a] for a in order]
        a = order[int(np.argmin(proj))]
        yaws[i] = math.atan2(r[1, a], r[0, a])
    return (yaws + np.pi / 2) % np.pi - np.pi / 2


def _primitive(value) -> int:
    """GRASP or PUSH from an action's primitive: an integer (Python, NumPy, or a one-element
    integer array) or an integral float equal to 0 or 1. Anything else — 1.7, True, "1", 2 —
    is a ValueError naming the field, never truncated or coerced."""
    v = value
    if isinstance(v, np.ndarray) and v.size == 1:
        v = v.reshape(()).item() if v.dtype.kind in "iuf" else v
    elif isinstance(v, np.generic) and not isinstance(v, np.bool_):
        v = v.item()
    ok = (isinstance(v, (int, float)) and not isinstance(v, bool)
          and (v == GRASP or v == PUSH))
    if not ok:
        raise ValueError(f"action field 'primitive' must be exactly 0 (grasp) or 1 (push), "
                         f"got {value!r}")
    return int(v)


def make_family_env(family: str, sim: SimConfig | None = None, num_objects: int | None = None,
                    **kwargs) -> ClutterEnv:
    """A ClutterEnv whose scenes come from `family` (the entry point of pushgrasp/<Family>-v1),
    with the family's default object count unless num_objects is given
    (config.family_num_objects)."""
    sim = dataclasses.replace(sim or SimConfig(), scene_family=family)
    return ClutterEnv(num_objects=family_num_objects(family, num_objects), sim=sim, **kwargs)


class ClutterEnv(gym.Env):
    """Clear a table of blocks with a parallel-jaw gripper that grasps and pushes.

    ## Description
    Blocks are dropped (or laid, by scene family) on a 0.5 m square table; the agent sees a
    top-down heightmap and picks blocks off the table one grasp at a time, pushing blocks
    apart where no grasp holds. ``reset(seed=s)`` fully determines the scene.

    ## Action Space
    ``Dict(primitive=Discrete(2), pixel=Box(0, N − 1, (2,)), angle=Box(−π, π, (1,)))``:
    primitive 0 grasps at heightmap pixel (row, col) with the finger-closing axis at world yaw
    ``angle``; 1 pushes from the pixel for ``gripper.push_length`` (10 cm) along world
    direction ``angle``. Pixels may be float; they are rounded. A primitive that is not
    exactly 0 or 1 (1.7, True and "1" are refused, not truncated), or a pixel or angle out of
    range, is a ValueError naming the field.

    ## Observation Space
    ``Dict(heightmap=Box(0, 1, (N, N), float32))``, N = ``sim.heightmap_size`` (100): metres
    above the table, top-down, 5 mm/pixel, row ↔ −y, col ↔ +x (see `geometry`); exact, or
    projected from a simulated depth camera (``sim.camera``, `views`).

    ## Rewards
    1 for a successful grasp, else 0 (the learning agents compute their own shaped rewards
    from ``info``, `rewards`).

    ## Starting State
    ``sim.scene_family``: ``pile`` (25 boxes of 2–5 cm dropped near the centre; the default),
    ``dense`` (25 boxes of 2–8 cm dropped into a 25 cm square), ``packed`` (rows, grids and
    slabs laid edge to edge with 0–5 mm gaps at random yaws, plus a few loose blocks; placed,
    then settled), ``tight`` (flush grids of cubes and rows of books in which no block has a
    clear antipodal grasp until something is pushed), ``shapes``, ``novel`` and ``novel-heldout``
    (12 of VPG's shapes, novel training or held-out objects, dropped into a pile),
    ``shape-clusters`` (VPG-case-like clusters of its shapes, `sim.shape_clusters`) or ``mixture``
    (one family per episode, ``sim.mixture_weights``); see `sim.families`. ``reset(options={"scene":
    {"half_sizes": ..., "poses": ..., "rgb": ...}})`` places given blocks instead; a malformed
    scene, a block outside the workspace, two overlapping blocks or a block whose smallest side
    does not fit between the open fingers is a ValueError (`scenes.validate_options`, the
    validator scene files go through too). ``{"scene": {"objects": [...]}}`` takes objects of
    any parts instead (scene format 2's object dicts, `sim.objects`; mesh files relative to
    ``"base_dir"`` if given): placed at their poses, or, when no object has a pose, dropped
    into a pile. ``"scene"`` is the only key of ``options``; an
    unknown key there or in ``options["scene"]`` is a one-line ValueError naming it. A refused
    reset leaves the env as it was.

    ## Episode End
    Terminated: every block is off the table (grasped or lost). Truncated:
    ``max_consecutive_failures`` (10) failed grasps in a row, the action cap
    ``ceil(actions_per_object × num_objects) + max_consecutive_failures``, or a physics blow-up
    (``info["sim_error"]``).

    ## Info
    ``grasp_success``, ``is_success`` (table cleared), ``primitive``, counts ``grasps``,
    ``successes``, ``pushes``, ``actions``, ``picked``, ``lost``, ``consecutive_failures``,
    ``end_reason``, ``sim_error``, ``push_aborted`` (after a step: the guarded push descent
    touched a block early and the push was called off), ``blocks``: ground truth of the blocks
    on the table (``ids``, ``pixel`` (n, 2) centre pixels, ``yaw`` closing yaw across the
    narrower side, ``height`` top above the table, ``half_sizes``, ``rot`` (n, 3, 3)
    orientations (columns: the block's axes), ``top_view`` (H, W) index into these of the
    block each pixel sees, −1 for table), ``family``, the episode's scene family, and
    ``physics``: its contact physics (``finger_friction``, ``block_friction``,
    ``block_density``, ``finger_force``; drawn per episode with ``sim.randomize_physics``).

    ## Arguments
    ``num_objects`` (25), ``sim`` (a `SimConfig`; refused at construction unless
    ``SimConfig.validate`` passes), ``episode`` (an `EpisodeConfig`), ``render_mode``
    (``"rgb_array"``: :meth:`render` gives the colour top view with the last action drawn).
    Gymnasium ids: ``pushgrasp/Clutter-v1`` (= ``Pile-v1``), ``Dense-v1``, ``Packed-v1``,
    ``Tight-v1``, ``Mixture-v1``; ``gym.make(id, **arguments)``.

    ## Version History
    * v1: contact physics of a real gripper. The finger pads' friction is 0.8 (was 1.5) and is
      used as it is for every finger contact (the finger geoms have contact priority 1, where
      MuJoCo would otherwise take the larger of the two frictions); blocks and table 0.5 (was
      1.0); block density 500 kg/m³; optionally randomised per episode
      (``sim.randomize_physics``). Unknown keys of ``reset(options)`` are refused.
    * v0: initial release (finger friction 1.5, block and table friction 1.0, block density
      500 kg/m³). The v0 ids outlived the change to v1's physics (``Tight-v0`` never ran
      v0's); from this release the ids name the physics they run.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(self, num_objects: int | None = None, sim: SimConfig | None = None,
                 episode: EpisodeConfig | None = None, render_mode: str | None = None):
        sim = sim or SimConfig()
        if num_objects is not None:
            sim = dataclasses.replace(sim, num_objects=num_objects)
        self.sim_cfg = sim.validate()
        self.episode_cfg = episode or EpisodeConfig()
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        n = self.sim_cfg.heightmap_size
        self.observation_space = spaces.Dict(
            {"heightmap": spaces.Box(0.0, 1.0, (n, n), dtype=np.float32)})
        self.action_space = spaces.Dict({
            "primitive": spaces.Discrete(2),
            "pixel": spaces.Box(0, n - 1, (2,), dtype=np.float32),
            "angle": spaces.Box(-np.pi, np.pi, (1,), dtype=np.float32),
        })
        self.scene = Scene(self.sim_cfg)
        self.view = HeightmapView(self.sim_cfg)
        """What the agent sees the table through (sim_cfg.camera; pushgrasp.views)."""
        self.camera = self.view.camera
        """The exact top-down camera: the colour view and the blocks' top view."""
        ep = self.episode_cfg
        self.max_actions = (math.ceil(ep.actions_per_object * self.sim_cfg.num_objects)
                            + ep.max_consecutive_failures)
        self._heightmap = np.zeros((n, n), dtype=np.float32)
        self._counts: dict = {}
        self._done = True

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        # Refuse what cannot be simulated before anything changes (ValueError naming the field).
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"options must be a dict or None, got {type(options).__name__}")
        unknown = [k for k in (options or {}) if k not in RESET_OPTIONS]
        if unknown:
            raise ValueError(f"reset options: unknown key {unknown[0]!r}; the keys are "
                             f"{', '.join(map(repr, RESET_OPTIONS))}")
        scene_spec = (options or {}).get("scene")
        if scene_spec is not None:
            from pushgrasp.scenes import validate_options

            given = validate_options(scene_spec, self.sim_cfg)
        super().reset(seed=seed)
        self.view.reset(self.np_random)  # draws nothing from np_random: scenes stay as without it
        if scene_spec is not None and "objects" in scene_spec:
            objects, poses = given
            self.scene.reset(self.np_random, objects=objects, poses=poses)
        elif scene_spec is not None:
            half, poses, rgb = given
            if rgb is None:
                rgb = BlockSet.sample(dataclasses.replace(self.sim_cfg, num_objects=len(half)),
                                      self.np_random).rgb
            self.scene.reset(self.np_random, blocks=BlockSet(half, rgb), poses=poses)
        else:
            self.scene.reset(self.np_random)
        self._counts = dict(grasps=0, successes=0, pushes=0, actions=0, picked=0, lost=0,
                            consecutive_failures=0)
        # Blocks that could not be made to rest inside the workspace are not part of the task.
        self._num_objects = int(self.scene.active.sum())
        self._done = False
        self._last_action = None  # render() draws no gripper before the first action
        self._refresh()
        return self._obs(), self._info(grasp_success=False, primitive=None)

    def step(self, action):
        if self._done:
            raise RuntimeError("step() called on a finished episode; call reset()")
        primitive, pixel, angle = self._validate(action)
        self._last_action = (primitive, pixel, angle)  # drawn by render()
        c = self._counts
        sim_error = None
        success = False
        aborted = False
        try:
            if primitive == GRASP:
                outcome = primitives.grasp(self.scene, self._heightmap, pixel, angle)
                success = outcome.success
                c["grasps"] += 1
                c["successes"] += int(success)
                c["picked"] += len(outcome.removed)
                c["consecutive_failures"] = 0 if success else c["consecutive_failures"] + 1
            else:
                aborted = primitives.push(self.scene, self._heightmap, pixel, angle).aborted
                c["pushes"] += 1
            c["lost"] += len(self.scene.remove_outside())
        except SimError as err:
            sim_error = str(err)
        c["actions"] += 1
        if sim_error is None:
            self._refresh()
        terminated = sim_error is None and not self.scene.active.any()
        end_reason = None
        if terminated:
            end_reason = "cleared" if c["picked"] == self._num_objects else "emptied"
        elif sim_error is not None:
            end_reason = "sim_error"
        elif c["consecutive_failures"] >= self.episode_cfg.max_consecutive_failures:
            end_reason = "failures"
        elif c["actions"] >= self.max_actions:
            end_reason = "action_cap"
        truncated = end_reason is not None and not terminated
        self._done = terminated or truncated
        info = self._info(grasp_success=success, primitive=primitive, end_reason=end_reason,
                          sim_error=sim_error)
        info["push_aborted"] = aborted
        return self._obs(), float(success), terminated, truncated, info

    def render(self):
        """With ``render_mode="rgb_array"``: the colour top view (H, W, 3) uint8 with the last
        action's gripper drawn on it (:func:`draw_gripper`: the two finger footprints of a
        grasp, the arrow of a push; nothing right after reset).

        With ``render_mode=None`` (the default), as in Gymnasium: a warning through
        ``gymnasium.logger.warn`` and None. :meth:`color_view` gives the plain view whatever the
        render_mode.
        """
        if self.render_mode is None:
            gym.logger.warn("ClutterEnv.render() was called without a render mode, so it returns "
                            "None: build the env with render_mode='rgb_array' (e.g. gym.make("
                            "..., render_mode='rgb_array')), or call color_view()",
                            stacklevel=2)
            return None
        image = self.color_view()
        last = getattr(self, "_last_action", None)
        if last is not None:
            draw_gripper(image, *last, self.sim_cfg)
        return image

    def color_view(self) -> np.ndarray:
        """Colour top view (H, W, 3) uint8 of the blocks on the table, nothing drawn on it,
        whatever the render_mode (for figures that draw the next action themselves)."""
        if not self.scene.boxes_only:
            rgb = np.array([s.rgb for s in self.scene.objects])
            return self.camera.color_image_parts(self.scene.active_parts(), rgb)
        pos, rot, half, rgb = self.scene.active_boxes()
        return self.camera.color_image(pos, rot, half, rgb)

    # ------------------------------------------------------------------ helpers
    @property
    def heightmap(self) -> np.ndarray:
        return self._heightmap.copy()

    def _refresh(self) -> None:
        self._heightmap = self.view.observe(self.scene)

    def _obs(self) -> dict:
        return {"heightmap": self._heightmap.copy()}

    def block_truth(self) -> dict:
        """Ground truth of the blocks on the table (for oracles and reward functions). For
        objects other than blocks: the same keys, ``yaw`` the narrowest width's direction (1°
        steps), ``half_sizes`` None (no box test applies), ``top_view`` cast against every
        part, and for the any-shape antipodal oracle ``pos`` (K, 3) and ``objects`` (the K
        ObjectSpecs, object frames at pos and rot)."""
        ids = np.flatnonzero(self.scene.active)
        if not self.scene.boxes_only:
            return self._object_truth(ids)
        pos, rot, half, _ = self.scene.active_boxes()
        tops = self.scene.block_tops()[ids]
        return {"ids": ids, "pixel": world_to_pixel_index(pos[:, :2], self.sim_cfg),
                "xy": pos[:, :2], "yaw": closing_yaw(rot, half), "height": tops,
                "half_sizes": half, "rot": rot, "top_view": self.camera.top_boxes(pos, rot, half)}

    def _object_truth(self, ids: np.ndarray) -> dict:
        scene = self.scene
        pos, rot = scene.block_positions()[ids], scene.block_rotations()[ids]
        yaw = np.array([scene.objects[i].narrowest_width(r)[1] for i, r in zip(ids, rot)])
        return {"ids": ids, "pixel": world_to_pixel_index(pos[:, :2], self.sim_cfg),
                "xy": pos[:, :2], "yaw": (yaw + np.pi / 2) % np.pi - np.pi / 2,
                "height": scene.block_tops()[ids], "half_sizes": None, "rot": rot,
                "top_view": self.camera.top_objects(scene.active_parts(), ids),
                "pos": pos, "objects": tuple(scene.objects[i] for i in ids)}

    def _info(self, grasp_success: bool, primitive, end_reason=None, sim_error=None) -> dict:
        c = self._counts
        return {**c, "grasp_success": bool(grasp_success), "primitive": primitive,
                "num_objects": self._num_objects, "family": self.scene.family,
                "physics": self.scene.physics.as_dict(),
                "is_success": bool(c["picked"] == self._num_objects),
                "end_reason": end_reason, "sim_error": sim_error, "blocks": self.block_truth()}

    def _validate(self, action):
        """Return (primitive, integer pixel, angle) or raise ValueError naming the bad field."""
        if not isinstance(action, dict):
            raise ValueError(f"action must be a dict with primitive, pixel, angle; got "
                             f"{type(action).__name__}")
        for key in ("primitive", "pixel", "angle"):
            if key not in action:
                raise ValueError(f"action is missing field {key!r}")
        primitive = _primitive(action["primitive"])
        pixel = np.asarray(action["pixel"], dtype=np.float64).reshape(-1)
        n = self.sim_cfg.heightmap_size
        if (pixel.shape != (2,) or not np.all(np.isfinite(pixel)) or np.any(pixel < 0)
                or np.any(pixel > n - 1)):
            raise ValueError(f"action field 'pixel' must be 2 finite values in [0, {n - 1}], "
                             f"got {action['pixel']!r}")
        angle = np.asarray(action["angle"], dtype=np.float64).reshape(-1)
        if angle.shape != (1,) or not np.isfinite(angle[0]):
            raise ValueError(f"action field 'angle' must be one finite value (radians), "
                             f"got {action['angle']!r}")
        return primitive, np.rint(pixel).astype(np.int64), float(angle[0])
