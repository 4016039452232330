"""Every policy declared once: its name, how to build it, the weights it needs, the options it
takes.

The CLI, the executors (which weights files to ship to a worker), the table (which card to
record metrics in) and the model cards all read these specs; nothing else lists policies.

* ``builder`` is "module:callable", imported on first use, so a policy's dependencies load only
  when it is asked for. It is called as ``builder(**fixed, **weights, **options[, sim=...])``.
* ``weights`` maps each option that names a weights file to the shipped files it defaults to,
  tried in order (the full system's grasp agent is ``grasp_for_push`` if shipped, else ``grasp``).
* ``options`` are the further keyword arguments the policy takes; any other is refused with a
  one-line ``ValueError`` before any work, whoever passes it (``--threshold`` to ``vpg``, say).
* ``uses_sim``: the builder takes the run's ``SimConfig`` (``sim=``), so the agent sees the same
  workspace and grid as the env. ``grid``: its networks were trained on the default 100 × 100,
  5 mm grid, so any other is refused at build time (resample the heightmap instead: the Policy
  API's ``heightmap_from_depth`` does).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

GRASP_OPTIONS = ("epsilon", "angle_noise", "avoid_failed", "avoid_radius", "mask_table", "centre",
                 "clearance", "align", "partial_faces", "jaw_check", "local_forget", "clean_jaw",
                 "slopes", "near_aligned", "explore_clearance", "runtime")
"""Options of the dual-branch grasp agent (agents/grasp.py's DualBranchGraspPolicy)."""
FULL_OPTIONS = ("threshold", "alternatives", "trust_aligned", "push_directions", "push_floor",
                "push_pixels", "max_consecutive_pushes",
                *GRASP_OPTIONS)
"""Options of the full system (agents/system.py's build)."""
VPG_OPTIONS = ("avoid_failed", "avoid_radius")


@dataclass(frozen=True)
class PolicySpec:
    name: str
    summary: str
    builder: str | Callable
    weights: dict[str, tuple[str, ...]] = field(default_factory=dict)
    options: tuple[str, ...] | None = ()
    """None: anything goes (a user's own policy, registered without a declaration)."""
    fixed: dict = field(default_factory=dict)
    uses_sim: bool = False
    grid: bool = False

    def accepted(self) -> tuple[str, ...]:
        return (*self.weights, *(self.options or ()))

    def check(self, options: dict) -> None:
        """ValueError naming any option this policy does not take."""
        if self.options is None:
            return
        unknown = sorted(set(options) - set(self.accepted()) - {"sim"})
        if unknown:
            takes = ", ".join(self.accepted()) or "no options"
            raise ValueError(f"policy {self.name!r} takes no {', '.join(unknown)} "
                             f"(it takes: {takes})")

    def shipped_weights(self) -> dict[str, Path]:
        """{weights option: the shipped file it defaults to} (the first of its names shipped,
        else the first name, which may not exist yet)."""
        from pushgrasp.weights import shipped

        out = {}
        for key, names in self.weights.items():
            paths = [shipped(n) for n in names]
            out[key] = next((p for p in paths if p.is_file()), paths[0])
        return out

    def weight_files(self, options: dict) -> dict[str, Path]:
        """The weights files a build with `options` reads: explicit paths, else the shipped."""
        files = self.shipped_weights()
        for key in self.weights:
            if options.get(key) is not None:
                files[key] = Path(options[key])
        return files

    def check_grid(self, sim) -> None:
        from pushgrasp.config import SimConfig

        if not self.grid or sim is None:
            return
        ref = SimConfig()
        if sim.heightmap_size != ref.heightmap_size or abs(sim.pixel_size - ref.pixel_size) > 1e-12:
            raise ValueError(
                f"policy {self.name!r} was trained on {ref.heightmap_size} × {ref.heightmap_size} "
                f"heightmaps of {1000 * ref.pixel_size:g} mm pixels; this run's SimConfig gives "
                f"{sim.heightmap_size} × {sim.heightmap_size} of {1000 * sim.pixel_size:.3g} mm "
                f"(keep heightmap_size and workspace_size, or resample the heightmap)")

    def build(self, sim=None, **options):
        self.check(options)
        self.check_grid(sim)
        if callable(self.builder):
            return self.builder(**options) if sim is None else self.builder(sim=sim, **options)
        module, attr = self.builder.split(":")
        try:
            make = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError):
            raise ValueError(f"policy {self.name!r} is not available in this version") from None
        kwargs = {**self.fixed, **options}
        if self.weights:  # policies without weights never import torch (weights.py does)
            kwargs.update({k: str(p) for k, p in self.weight_files(options).items()})
        if self.uses_sim and sim is not None:
            kwargs["sim"] = sim
        return make(**kwargs)


_SPECS = [
    PolicySpec("random", "a random occupied pixel and yaw (a floor for every metric)",
               "pushgrasp.agents.random_policy:RandomPolicy", options=("push_probability",)),
    PolicySpec("oracle", "the paper's oracle: block centres, across the narrow side (ground truth)",
               "pushgrasp.agents.oracle:OraclePolicy"),
    PolicySpec("oracle-free",
               "free-side oracle: the tallest block's most robust clear antipodal grasp",
               "pushgrasp.agents.oracle:FreeSideOraclePolicy", uses_sim=True),
    PolicySpec("pretrained", "the grasp agent after pretraining on the oracle's grasps",
               "pushgrasp.agents.grasp:build", weights={"weights": ("pretrained",)},
               options=GRASP_OPTIONS, fixed={"name": "pretrained"}, uses_sim=True, grid=True),
    PolicySpec("grasp", "the grasp agent after TD3 refinement (never pushes)",
               "pushgrasp.agents.grasp:build", weights={"weights": ("grasp",)},
               options=GRASP_OPTIONS, fixed={"name": "grasp"}, uses_sim=True, grid=True),
    PolicySpec("grasp-paper", "the paper-faithful grasp agent (centre oracle, loose piles, no "
               "clearance check)", "pushgrasp.agents.grasp:build",
               weights={"weights": ("grasp-paper",)}, options=GRASP_OPTIONS,
               fixed={"name": "grasp-paper", "clearance": False, "align": False}, uses_sim=True,
               grid=True),
    PolicySpec("full", "the full system: the grasp agent, and a push when Q < τ or no grasp is "
               "clear", "pushgrasp.agents.system:build",
               weights={"weights": ("push",), "grasp_weights": ("grasp_for_push", "grasp")},
               options=FULL_OPTIONS, uses_sim=True, grid=True),
    PolicySpec("grasp-camera", "the grasp agent trained on the noisy simulated depth camera "
               "(pipeline --camera projected-noisy; never pushes)", "pushgrasp.agents.grasp:build",
               weights={"weights": ("grasp-camera",)}, options=GRASP_OPTIONS,
               fixed={"name": "grasp-camera"}, uses_sim=True, grid=True),
    PolicySpec("full-camera", "the full system trained on the noisy simulated depth camera: for "
               "heightmaps projected from a real one", "pushgrasp.agents.system:build",
               weights={"weights": ("push-camera",), "grasp_weights": ("grasp-camera",)},
               options=("threshold", *GRASP_OPTIONS), uses_sim=True, grid=True),
    PolicySpec("grasp-objects", "the grasp agent trained on a mixture with VPG's shapes and novel "
               "objects (run v7obj; never pushes)", "pushgrasp.agents.grasp:build",
               weights={"weights": ("grasp-objects",)}, options=GRASP_OPTIONS,
               fixed={"name": "grasp-objects"}, uses_sim=True, grid=True),
    PolicySpec("full-objects", "the full system trained on a mixture with VPG's shapes and novel "
               "objects (run v7obj)", "pushgrasp.agents.system:build",
               weights={"weights": ("push-objects",), "grasp_weights": ("grasp-objects",)},
               options=FULL_OPTIONS, uses_sim=True, grid=True),
    PolicySpec("vpg", "VPG baseline (push and grasp Q maps over 16 rotations)",
               "pushgrasp.baselines.vpg.policy:build", weights={"weights": ("vpg",)},
               options=VPG_OPTIONS, fixed={"name": "vpg"}, grid=True),
    PolicySpec("vpg-grasp-only", "VPG baseline without pushes",
               "pushgrasp.baselines.vpg.policy:build", weights={"weights": ("vpg-grasp-only",)},
               options=VPG_OPTIONS,
               fixed={"name": "vpg-grasp-only"}, grid=True),
    PolicySpec("vpg-objects", "VPG trained on the mixture with VPG's shapes and novel objects "
               "(run v7obj)", "pushgrasp.baselines.vpg.policy:build",
               weights={"weights": ("vpg-objects",)}, options=VPG_OPTIONS,
               fixed={"name": "vpg-objects"}, grid=True),
    PolicySpec("vpg-grasp-only-objects", "VPG without pushes, trained on the mixture with VPG's "
               "shapes and novel objects (run v7obj)", "pushgrasp.baselines.vpg.policy:build",
               weights={"weights": ("vpg-grasp-only-objects",)}, options=VPG_OPTIONS,
               fixed={"name": "vpg-grasp-only-objects"}, grid=True),
]
_BUILTIN: dict[str, PolicySpec] = {s.name: s for s in _SPECS}
_EXTRA: dict[str, PolicySpec] = {}


def register(name: str, builder: Callable, options: tuple[str, ...] | None = None) -> None:
    """Add a policy from outside the package (e.g. a user's own agent); options=None lets
    any keyword argument through to the builder."""
    _EXTRA[name] = PolicySpec(name, "registered by the user", builder, options=options)


def names() -> list[str]:
    return sorted({*_BUILTIN, *_EXTRA})


def spec(name: str) -> PolicySpec:
    if name in _EXTRA:
        return _EXTRA[name]
    if name not in _BUILTIN:
        raise ValueError(f"unknown policy {name!r}; choose from {', '.join(names())}")
    return _BUILTIN[name]


def build(name: str, sim=None, **kwargs):
    return spec(name).build(sim=sim, **kwargs)
