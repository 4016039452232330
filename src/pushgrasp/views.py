"""Which camera the agent sees the table through (SimConfig.camera), in one place:

* ``exact``: the heightmap rendered straight from the block boxes (sim.camera);
* ``projected``: a simulated depth image from the overhead RGB-D camera (sim.rgbd_camera),
  projected into a heightmap as a real camera's would be (perception.heightmap_from_depth);
* ``projected-noisy``: the same with depth noise and a miscalibrated camera pose, drawn per
  episode from a stream of their own, so that the scenes stay as without it.
"""

from __future__ import annotations

import numpy as np

from pushgrasp.config import SimConfig
from pushgrasp.sim.camera import HeightmapCamera


class HeightmapView:
    """The heightmap the agent observes of the blocks on the table, through ``cfg.camera``."""

    def __init__(self, cfg: SimConfig):
        self.cfg = cfg
        self.camera = HeightmapCamera(cfg)
        """The exact top-down camera (also the colour view and the blocks' top view)."""
        self._rng: np.random.Generator | None = None
        self._true_pose: np.ndarray | None = None

    def reset(self, np_random: np.random.Generator) -> None:
        """Start an episode. The noisy camera draws its miscalibrated pose, and seeds its noise,
        from the env's generator state without drawing from it."""
        if self.cfg.camera != "projected-noisy":
            return
        from pushgrasp.sim import rgbd_camera as rc

        self._rng = np.random.default_rng(
            [int(np_random.bit_generator.state["state"]["state"] % 2**63), 17])
        self._true_pose = rc.DepthNoise().miscalibrate(rc.overhead_pose(), self._rng)

    def heightmap(self, pos, rot, half) -> np.ndarray:
        """The (N, N) float32 heightmap of boxes at pos, rot with half sizes half."""
        if self.cfg.camera == "exact":
            return self.camera.heightmap(pos, rot, half)
        from pushgrasp.sim import rgbd_camera as rc

        return self._projected(lambda k, pose: rc.depth_image(k, pose, pos, rot, half))

    def observe(self, scene) -> np.ndarray:
        """The heightmap of the objects on a Scene's table: its blocks through `heightmap`, other
        objects' parts through the part ray-caster (the same cameras)."""
        if scene.boxes_only:
            return self.heightmap(*scene.active_boxes()[:3])
        parts = scene.active_parts()
        if self.cfg.camera == "exact":
            return self.camera.heightmap_parts(parts)
        from pushgrasp.sim import rgbd_camera as rc

        return self._projected(lambda k, pose: rc.depth_image_parts(k, pose, parts))

    def _projected(self, render) -> np.ndarray:
        """The heightmap projected from the depth image render(intrinsics, true pose) gives."""
        from pushgrasp.perception import heightmap_from_depth
        from pushgrasp.sim import rgbd_camera as rc

        k, believed = rc.default_intrinsics(), rc.overhead_pose()
        true_pose, noise = believed, None
        if self.cfg.camera == "projected-noisy":
            noise = rc.DepthNoise()
            true_pose = self._true_pose
        depth = render(k, true_pose)
        if noise is not None:
            depth = noise.apply(depth, self._rng)
        ws = self.cfg.workspace_size / 2
        return heightmap_from_depth(depth, k, believed, (-ws, ws, -ws, ws),
                                    self.cfg.heightmap_size).heightmap
