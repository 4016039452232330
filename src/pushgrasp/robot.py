"""The Policy API for robot code: a heightmap in, a world-frame action out.

    policy = pushgrasp.load_policy("full", threshold=0.7)
    projection = heightmap_from_depth(depth, intrinsics, camera_to_world)   # pushgrasp.perception
    decision = policy.decide(projection.heightmap)
    ... the robot executes decision.grasp or decision.push ...
    policy.report(success=True)          # after a grasp: feeds the failed-grasp memory

Frames: the workspace frame (origin at the workspace centre on the table surface, z up, metres;
the workspace is (xmin, xmax, ymin, ymax) in it, cut into the agents' 100 × 100 grid with
row ↔ −y, col ↔ +x). A grasp is a fingertip target (x, y, z) with the yaw of the closing axis
(radians from world +x, mod π) and the opening to use; a push moves the closed fingertips from
``start`` to ``end`` (x, y, z each), along the table at the start height.

``report`` replaces the env's ``info`` contract (``primitive`` and ``grasp_success`` of the last
step), so the failed-grasp memory and the gate's push memory work outside the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pushgrasp.config import DEFAULT_THRESHOLD, WORKSPACE_BOUNDS, ConfigError, SimConfig

DEFAULT_WORKSPACE = WORKSPACE_BOUNDS
"""The simulator's workspace (config.WORKSPACE_BOUNDS), the default for robot heightmaps."""


@dataclass
class Decision:
    primitive: str
    """"grasp" or "push"."""
    pixel: tuple[int, int]
    """(row, col) of the heightmap the decision is about (a push's start pixel for pushes)."""
    q: float | None
    """The frozen angle critic's Q of the proposed grasp (None for policies without a critic)."""
    threshold: float | None
    grasp: dict | None = None
    """{"x", "y", "z", "yaw", "opening"}: fingertip target (m), closing-axis yaw (rad), opening
    (m)."""
    push: dict | None = None
    """{"start": [x, y, z], "end": [x, y, z]} of the closed fingertips (m)."""
    extra: dict = field(default_factory=dict)
    """Policy-specific details (θ, φ, whether the grasp was clear, ...)."""

    def to_json(self) -> dict:
        out = {"primitive": self.primitive, "pixel": [int(p) for p in self.pixel],
               "q": self.q, "threshold": self.threshold}
        if self.grasp is not None:
            out["grasp"] = self.grasp
        if self.push is not None:
            out["push"] = self.push
        return out


class RobotPolicy:
    """Wraps any pushgrasp policy (`agents.make_policy`) for use without the simulator."""

    def __init__(self, policy, workspace=DEFAULT_WORKSPACE, sim: SimConfig | None = None):
        xmin, xmax, ymin, ymax = (float(w) for w in workspace)
        if not (xmax > xmin and ymax > ymin):
            raise ConfigError(f"workspace must satisfy xmin < xmax and ymin < ymax, "
                              f"got {workspace}")
        self.policy = policy
        self.workspace = (xmin, xmax, ymin, ymax)
        self.cfg = sim or SimConfig()
        self.policy.reset(0)
        self._last: dict = {}

    def world_xy(self, pixel) -> tuple[float, float]:
        """World (x, y) of a heightmap pixel's centre in this workspace."""
        n = self.cfg.heightmap_size
        xmin, xmax, ymin, ymax = self.workspace
        r, c = float(pixel[0]), float(pixel[1])
        return xmin + (c + 0.5) * (xmax - xmin) / n, ymax - (r + 0.5) * (ymax - ymin) / n

    def decide(self, heightmap) -> Decision:
        """The next action for `heightmap` (metres above the table, heightmap_size²)."""
        from pushgrasp.agents.grasp import check_heightmap

        hm = check_heightmap(heightmap, self.cfg.heightmap_size)
        action = self.policy.act({"heightmap": hm}, dict(self._last))
        primitive = int(action["primitive"])
        pixel = tuple(int(v) for v in np.rint(action["pixel"]))
        angle = float(action["angle"][0])
        last = getattr(self.policy, "last_decision", None) or {}
        q, tau = last.get("q"), last.get("tau", getattr(self.policy, "threshold", None))
        g = self.cfg.gripper
        x, y = self.world_xy(pixel)
        h = float(hm[pixel])
        self._last = {"primitive": primitive, "grasp_success": False}
        extra = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in last.items()
                 if k in ("theta", "phi", "clear", "forced")}
        if primitive == 0:
            grasp = {"x": x, "y": y, "z": max(h - g.grasp_depth, g.min_tip_height),
                     "yaw": float(np.mod(angle + np.pi / 2, np.pi) - np.pi / 2),
                     "opening": g.max_opening}
            return Decision("grasp", pixel, _num(q), _num(tau), grasp=grasp, extra=extra)
        z = max(h + g.push_clearance, g.min_tip_height)
        end = [x + g.push_length * np.cos(angle), y + g.push_length * np.sin(angle), z]
        return Decision("push", pixel, _num(q), _num(tau),
                        push={"start": [x, y, z], "end": [float(e) for e in end]}, extra=extra)

    def report(self, success: bool) -> None:
        """Tell the policy whether the grasp it last decided succeeded (ignored after a push)."""
        if self._last.get("primitive") == 0:
            self._last["grasp_success"] = bool(success)


def _num(v):
    return None if v is None else float(v)


CAMERA_POLICY = "full-camera"
"""The default of the camera path (load_policy, pushgrasp act): the full system trained on the
noisy simulated depth camera under randomised physics (run v6cam). The rule, set before any
test: the exact-map agents lost more than 3 points of grasp success on the noisy camera (pile
95.7% → 91.2%, packed 93.5% → 74.2%), so the camera path ships agents trained with it. On the
noisy camera they grasp at 93.1% on packed scenes (against 74.2%) and 88.1% on piles (against
91.2%), 20 test episodes each (docs/robots.md)."""


def load_policy(name: str = CAMERA_POLICY, threshold: float | None = DEFAULT_THRESHOLD,
                weights=None, workspace=DEFAULT_WORKSPACE, **kwargs) -> RobotPolicy:
    """A shipped (or given-weights) policy ready for `decide` / `report` on robot heightmaps;
    threshold goes to the policies that take one (the full systems)."""
    from pushgrasp.agents import make_policy
    from pushgrasp.agents.registry import spec

    kw = dict(kwargs)
    if weights is not None:
        kw["weights"] = weights
    if threshold is not None and "threshold" in spec(name).accepted():
        kw["threshold"] = threshold
    return RobotPolicy(make_policy(name, **kw), workspace)


__all__ = ["Decision", "RobotPolicy", "load_policy"]
