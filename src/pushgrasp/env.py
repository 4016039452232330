"""Gymnasium environment ``pushgrasp/Clutter-v0``: clear a table of blocks by grasping and pushing.

| | |
|---|---|
| Observation | ``Dict(heightmap=Box(0, 1, (100, 100), float32))`` — metres above the table, top-down, 5 mm/pixel, row ↔ −y, col ↔ +x (see `geometry`). |
| Action | ``Dict(primitive=Discrete(2), pixel=Box(0, 99, (2,)), angle=Box(−π, π, (1,)))``; primitive 0 = grasp at pixel (row, col) with the finger-closing axis at world yaw `angle`; 1 = push from pixel for 10 cm along world direction `angle`. Pixels may be float; they are rounded. |
| Reward | 1 for a successful grasp, else 0 (the learning agents compute their own shaped rewards from `info`). |
| Terminated | every block is off the table (grasped or lost). |
| Truncated | `max_consecutive_failures` failed grasps in a row, the action cap `ceil(actions_per_object × num_objects) + max_consecutive_failures`, or a physics blow-up (`info["sim_error"]`). |
| Info | `grasp_success`, `is_success` (table cleared), `primitive`, counts `grasps`, `successes`, `pushes`, `actions`, `picked`, `lost`, `consecutive_failures`, `end_reason`, `sim_error`, `push_aborted` (after a step: the guarded push descent touched a block early and the push was called off), and `blocks`: ground truth of the blocks on the table (`ids`, `pixel` (n, 2) centre pixels, `yaw` closing yaw across the narrower side, `height` top above the table, `half_sizes`, `rot` (n, 3, 3) orientations (columns: the block's axes), `top_view` (H, W) index into these of the block each pixel sees, −1 for table), `family`, the scene family of the episode, and `physics`: the episode's contact physics (`finger_friction`, `block_friction`, `block_density`, `finger_force`; drawn per episode with `sim.randomize_physics`). |
| Scenes | `sim.scene_family`: `pile` (25 boxes of 2–5 cm dropped near the centre; the default), `dense` (25 boxes of 2–8 cm dropped into a 25 cm square), `packed` (rows, grids and slabs laid edge to edge with 0–5 mm gaps at random yaws, plus a few loose blocks; placed, then settled) `tight` (flush grids of cubes and rows of books in which no block has a clear antipodal grasp until something is pushed) or `mixture` (one of the four per episode, `sim.mixture_weights`); see `pushgrasp.sim.families`. Gymnasium ids `pushgrasp/Clutter-v0` (= `Pile-v0`), `Dense-v0`, `Packed-v0`, `Tight-v0`, `Mixture-v0`. |
| Arguments | `num_objects` (25), `sim` (a `SimConfig`), `episode` (an `EpisodeConfig`), `render_mode` ("rgb_array"). |

``reset(seed=s)`` fully determines the scene; ``reset(options={"scene": {"half_sizes": ...,
"poses": ...}})`` places given blocks instead of dropping random ones.

The env refuses what it cannot simulate, with a ValueError naming the field and its state
unchanged: an invalid SimConfig (at construction, `SimConfig.validate`); a given scene that is
malformed or that holds a block outside the workspace, two overlapping blocks, or a block
whose smallest side does not fit between the open fingers (`scenes.validate_options`, the
validator scene files go through too); an action whose primitive is not exactly 0 or 1
(1.7, True and "1" are refused, not truncated), or whose pixel or angle is out of range.
"""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pushgrasp.config import EpisodeConfig, SimConfig
from pushgrasp.geometry import direction_in_pixels, world_to_pixel_index
from pushgrasp.sim import primitives
from pushgrasp.sim.camera import HeightmapCamera
from pushgrasp.sim.scene import BlockSet, Scene, SimError

GRASP, PUSH = 0, 1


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


GRIPPER_RGB = (255, 255, 255)
"""Colour render() draws the gripper in (blocks are saturated colours, the table grey)."""


def _fill_polygon(image: np.ndarray, corners: np.ndarray, rgb) -> None:
    """Colour the pixels of image whose centres lie inside the convex polygon corners (k, 2)
    in (row, col), edges included."""
    n_rows, n_cols = image.shape[:2]
    lo = np.clip(np.floor(corners.min(0)).astype(int), 0, [n_rows - 1, n_cols - 1])
    hi = np.clip(np.ceil(corners.max(0)).astype(int), 0, [n_rows - 1, n_cols - 1])
    rows, cols = np.mgrid[lo[0]:hi[0] + 1, lo[1]:hi[1] + 1]
    pts = np.stack([rows.ravel(), cols.ravel()], axis=1).astype(np.float64)
    edges = np.roll(corners, -1, axis=0) - corners
    rel = pts[:, None, :] - corners[None, :, :]
    cross = edges[None, :, 0] * rel[:, :, 1] - edges[None, :, 1] * rel[:, :, 0]
    inside = np.all(cross >= -1e-9, axis=1) | np.all(cross <= 1e-9, axis=1)
    image[pts[inside, 0].astype(int), pts[inside, 1].astype(int)] = rgb


def _draw_segment(image: np.ndarray, start, end, rgb) -> None:
    """Colour the pixels along the segment start → end (row, col), clipped to the image."""
    start, end = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
    steps = max(2, int(np.ceil(4 * np.linalg.norm(end - start))) + 1)
    pts = np.rint(start + np.linspace(0, 1, steps)[:, None] * (end - start)).astype(int)
    keep = np.all((pts >= 0) & (pts < image.shape[:2]), axis=1)
    image[pts[keep, 0], pts[keep, 1]] = rgb


def draw_gripper(image: np.ndarray, primitive: int, pixel, angle: float, cfg: SimConfig,
                 rgb=GRIPPER_RGB) -> np.ndarray:
    """Draw an executed action on a top view (H, W, 3) in place, in heightmap pixels.

    A grasp (0) draws the open gripper's two finger footprints at ``pixel``: each finger
    ``finger_thickness`` along the closing axis (world yaw ``angle``) by ``finger_width``
    across it, its inner face ``max_opening / 2`` from the centre (at least one pixel each way,
    so fingers stay visible on coarse grids). A push (1) draws an arrow from ``pixel``,
    ``push_length`` along ``angle``. Returns image.
    """
    g, s = cfg.gripper, cfg.pixel_size
    p = np.asarray(pixel, dtype=np.float64)
    along, across = direction_in_pixels(angle), direction_in_pixels(angle + np.pi / 2)
    if int(primitive) == GRASP:
        half_t = max(g.finger_thickness / 2 / s, 0.5)
        half_w = max(g.finger_width / 2 / s, 1.0)
        offset = g.max_opening / 2 / s + half_t
        for side in (1, -1):
            c = p + side * offset * along
            corners = np.array([c + a * half_t * along + b * half_w * across
                                for a, b in ((1, 1), (1, -1), (-1, -1), (-1, 1))])
            _fill_polygon(image, corners, rgb)
    else:
        end = p + along * g.push_length / s
        _draw_segment(image, p, end, rgb)
        head = max(2.0, 0.25 * g.push_length / s)
        for turn in (np.pi * 5 / 6, -np.pi * 5 / 6):
            _draw_segment(image, end, end + head * direction_in_pixels(angle + turn), rgb)
    return image


def make_family_env(family: str, sim: SimConfig | None = None, **kwargs) -> ClutterEnv:
    """A ClutterEnv whose scenes come from `family` (the entry point of pushgrasp/<Family>-v0)."""
    sim = dataclasses.replace(sim or SimConfig(), scene_family=family)
    return ClutterEnv(sim=sim, **kwargs)


class ClutterEnv(gym.Env):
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
        self.camera = HeightmapCamera(self.sim_cfg)
        self.max_actions = (math.ceil(self.episode_cfg.actions_per_object * self.sim_cfg.num_objects)
                            + self.episode_cfg.max_consecutive_failures)
        self._heightmap = np.zeros((n, n), dtype=np.float32)
        self._counts: dict = {}
        self._done = True

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        # Refuse what cannot be simulated before anything changes (ValueError naming the field).
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"options must be a dict or None, got {type(options).__name__}")
        scene_spec = (options or {}).get("scene")
        if scene_spec is not None:
            from pushgrasp.scenes import validate_options

            given = validate_options(scene_spec, self.sim_cfg)
        super().reset(seed=seed)
        if self.sim_cfg.camera == "projected-noisy":  # its own stream: scenes stay as without it
            from pushgrasp.sim import rgbd_camera as rc

            self._camera_rng = np.random.default_rng(
                [int(self.np_random.bit_generator.state["state"]["state"] % 2**63), 17])
            self._true_camera_pose = rc.DepthNoise().miscalibrate(rc.overhead_pose(),
                                                                  self._camera_rng)
        if scene_spec is not None:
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
        pos, rot, half, rgb = self.scene.active_boxes()
        return self.camera.color_image(pos, rot, half, rgb)

    # ------------------------------------------------------------------ helpers
    @property
    def heightmap(self) -> np.ndarray:
        return self._heightmap.copy()

    def _refresh(self) -> None:
        pos, rot, half, _ = self.scene.active_boxes()
        if self.sim_cfg.camera == "exact":
            self._heightmap = self.camera.heightmap(pos, rot, half)
            return
        from pushgrasp.perception import heightmap_from_depth
        from pushgrasp.sim import rgbd_camera as rc

        k, believed = rc.default_intrinsics(), rc.overhead_pose()
        true_pose, noise = believed, None
        if self.sim_cfg.camera == "projected-noisy":
            noise = rc.DepthNoise()
            true_pose = self._true_camera_pose
        depth = rc.depth_image(k, true_pose, pos, rot, half)
        if noise is not None:
            depth = noise.apply(depth, self._camera_rng)
        ws = self.sim_cfg.workspace_size / 2
        self._heightmap = heightmap_from_depth(depth, k, believed, (-ws, ws, -ws, ws),
                                               self.sim_cfg.heightmap_size).heightmap

    def _obs(self) -> dict:
        return {"heightmap": self._heightmap.copy()}

    def block_truth(self) -> dict:
        """Ground truth of the blocks on the table (for oracles and reward functions)."""
        ids = np.flatnonzero(self.scene.active)
        pos, rot, half, _ = self.scene.active_boxes()
        tops = self.scene.block_tops()[ids]
        return {"ids": ids, "pixel": world_to_pixel_index(pos[:, :2], self.sim_cfg),
                "xy": pos[:, :2], "yaw": closing_yaw(rot, half), "height": tops,
                "half_sizes": half, "rot": rot, "top_view": self.camera.top_boxes(pos, rot, half)}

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
            raise ValueError(f"action must be a dict with primitive, pixel, angle; got {type(action).__name__}")
        for key in ("primitive", "pixel", "angle"):
            if key not in action:
                raise ValueError(f"action is missing field {key!r}")
        primitive = _primitive(action["primitive"])
        pixel = np.asarray(action["pixel"], dtype=np.float64).reshape(-1)
        n = self.sim_cfg.heightmap_size
        if pixel.shape != (2,) or not np.all(np.isfinite(pixel)) or np.any(pixel < 0) or np.any(pixel > n - 1):
            raise ValueError(f"action field 'pixel' must be 2 finite values in [0, {n - 1}], got {action['pixel']!r}")
        angle = np.asarray(action["angle"], dtype=np.float64).reshape(-1)
        if angle.shape != (1,) or not np.isfinite(angle[0]):
            raise ValueError(f"action field 'angle' must be one finite value (radians), got {action['angle']!r}")
        return primitive, np.rint(pixel).astype(np.int64), float(angle[0])
