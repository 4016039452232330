"""The full system: grasp agent as the Stackelberg follower, push agent as the leader.

Each decision: the position branch picks a pixel, the angle actor a yaw θ, and the frozen
angle critic scores the grasp with Q = min(Q1, Q2) (the twin minimum, TD3's pessimistic value,
which is also what the critic was trained to bound). If Q ≥ τ the grasp is executed; if Q < τ
the push agent pushes from the same pixel along its direction φ. Every decision is appended to
``decisions`` (pixel, θ, Q, τ, choice, φ) so that a run can be explained afterwards.

The follower offers its best response (ours; the paper's gate judges the first proposal only):
when the first proposal fails the gate, the grasp agent offers up to ``alternatives`` further
ones, each its position branch's best pixel away from those already offered, and the one with
the highest Q among those that pass (Q ≥ max(τ, ALTERNATIVE_THRESHOLD) and clear) is grasped;
the push comes only when none does. The alternatives need the higher bar because the search
picks the critic's overestimates: of the alternatives it took at Q in [0.7, 0.8) on 20
validation scenes each of tight and packed, 2 of 24 held. With the single
proposal the gate pushed in tight clusters where another block had a grasp that held (24 of 35
pushes on 4 validation scenes were made while the antipodal oracle saw such a block), and in
loose piles where the next-ranked block would have been grasped. ``decision["alternative"]``
is the index of the proposal taken (0: the first).

With ``trust_aligned`` (ours) a proposal that the heightmap shows closing across its block's
faces with the fingers clear (``aligned``, `agents.face_align`) is grasped whatever Q says. The
critic was trained on grasps made without face alignment (training explores without it), and it
pushed where the turned grasps hold: on 8 dense validation scenes (seeds 900 000+) 2.0 pushes an
episode at action efficiency 90.5%, against 0.38 and 96.6% with this rule, grasp success
97.6% and 98.0%. Where no aligned grasp is clear, as in tight clusters, Q decides as before.

Two rules keep the gate from pushing forever (the paper leaves this open; both are ours):

* after a push that changed the scene (≥ ``config.CHANGED_PIXELS`` pixels moved by more than
  1 cm) the grasp agent forgets the failures around which the scene changed (all of them while
  exploring: `agents.grasp`); after one that changed nothing, its pixel is added to that
  memory, so the position branch proposes another place;
* after ``max_consecutive_pushes`` pushes in a row the proposed grasp is executed whatever Q.

With the grasp agent's finger-clearance check on, a proposal for which no pixel has a clear
grasp (``clear`` False: every finger would land on a neighbour) is pushed whatever Q says: that
is where a push earns its action, in packed clusters.

Three push choices are options, off by default (measured on validation scenes, where none
moved action efficiency by more than 0.7 points on shape and box clusters: docs/results.md):
``push_directions`` lets the push critic pick the direction among the actor's and evenly spaced
ones, ``push_floor`` grasps instead of pushing when the critic rates the push below it, and
``push_pixels`` pushes from whichever of the first proposals the critic rates highest.

A push "from the proposed pixel along φ" is executed from just behind the surface that pixel
lies on (:func:`push_start`): the fingers step back along −φ off the block's top, so that the
push sweeps the block at the pixel along φ instead of skimming over it. R_push never sees a block
pushed off the table, so the gate also keeps pushes on it (:func:`keep_on_table`): a direction
whose 10 cm sweep would carry the block within EDGE_MARGIN of the workspace edge is turned, by
the smallest multiple of 15°, to one that does not. The same turn applies when the push would
carry another block within CHAIN_MARGIN of the edge: blocks touching the pushed one, moved the
whole push length, and blocks its sweep reaches along the push line. On 20 validation scenes
each (seeds 900 000+), that rule cut the blocks lost an episode from 0.15 to 0.05 on tight
clusters and from 0.20 to 0.05 on packed ones, where pushes had carried rows of books off.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pushgrasp.agents.base import make_action
from pushgrasp.agents.grasp import GraspDecision
from pushgrasp.config import (
    CHANGE_HEIGHT,
    CHANGED_PIXELS,
    DEFAULT_THRESHOLD,
    ConfigError,
    SimConfig,
)

SAME_SURFACE = 0.01
"""Pixels within this height of the proposed pixel's belong to the same block top."""
MAX_STEP_BACK = 12
"""At most this many pixels (6 cm) back from the proposed pixel."""
FINGER_MARGIN = 3
"""Extra pixels behind the block's edge: the closed fingers reach 1–1.4 cm from their centre."""


GATE_ALTERNATIVES = 12
"""Further proposals the grasp agent offers before the gate pushes (0: the paper's gate, which
judges the first proposal only). On 10 validation scenes (seeds 900 000+) of each family, 4, 12
and 24 were tried: 12 and 24 gave the same decisions (the search stops when the position
branch has nothing new to offer), 4 fewer of the gains."""
ALTERNATIVE_THRESHOLD = 0.8
"""Q an alternative proposal needs (or τ, if higher). Over 20 validation scenes (seeds
900 000+) of each of tight, packed, pile and dense, grasp success / action efficiency were, with
the first alternative at Q ≥ 0.7: 82.9 / 57.4, 94.9 / 81.6, 96.5 / 93.3, 96.0 / 94.0; with the
highest-Q one at Q ≥ 0.7: 84.8 / 58.7, 94.4 / 81.4, 97.6 / 94.7, 97.3 / 95.2; at Q ≥ 0.8 (this):
89.5 / 58.1, 95.2 / 80.3, 97.5 / 94.3, 97.3 / 93.8; the first at Q ≥ 0.85: 91.4 / 57.5,
95.2 / 78.9, 96.9 / 93.3, 97.1 / 92.4."""
ALTERNATIVE_RADIUS = 4
"""Pixels (2 cm) around each proposal already offered that the next one avoids, so that it
lies on another block or another part of the same one."""

EDGE_MARGIN = 0.04
"""Metres: a pushed block's centre should end at least this far inside the workspace edge."""
CHAIN_MARGIN = 0.01
"""Metres: no surface a push carries along (:func:`carries_off`) should end closer than this
to the workspace edge."""


def passes_gate(d: GraspDecision, threshold: float, trust_aligned: bool = False) -> bool:
    """The gate grasps d: its critic's Q reaches τ (or, with trust_aligned, the heightmap shows
    it closing across its block's faces: d.aligned), and its fingers are not blocked."""
    return (d.q >= threshold or (trust_aligned and bool(d.aligned))) and d.clear is not False


def further_proposals(grasp, hm: np.ndarray, offered: list, limit: int):
    """Yield up to `limit` further grasp proposals on hm, each the position branch's best pixel
    outside ALTERNATIVE_RADIUS of the pixels in `offered` (extended as they are yielded); stops
    early when the mask has nothing new to offer. The grasp agent's failure memory is untouched."""
    for _ in range(limit):
        d = grasp.decide(hm, also_avoid=offered, radius=ALTERNATIVE_RADIUS, reuse=True)
        pixel = tuple(int(x) for x in d.pixel)
        if pixel in offered:
            return
        offered.append(pixel)
        yield d


def keep_on_table(pixel, phi: float, cfg, heightmap: np.ndarray | None = None) -> float:
    """φ, or the nearest direction (15° steps) whose push keeps the block on the workspace;
    with the heightmap, also every block the push would carry along: the ones touching it
    (:func:`touching_region`, moved the whole push length) and the ones the sweep reaches
    (:func:`carries_off`)."""
    from pushgrasp.geometry import pixel_to_world, wrap_angle

    xy = pixel_to_world(np.asarray(pixel), cfg)
    limit = cfg.workspace_size / 2 - EDGE_MARGIN
    region = None if heightmap is None else touching_region(heightmap, pixel, cfg)
    for k in range(13):
        for sign in ((0,) if k == 0 else (1, -1)):
            cand = float(phi) if k == 0 else float(wrap_angle(phi + sign * k * np.pi / 12))
            move = cfg.gripper.push_length * np.array([np.cos(cand), np.sin(cand)])
            if not np.all(np.abs(xy + move) <= limit):
                continue
            if heightmap is None or (
                    np.all(np.abs(region + move) <= cfg.workspace_size / 2 - CHAIN_MARGIN)
                    and not carries_off(heightmap, push_start(heightmap, pixel, cand), cand,
                                        cfg)):
                return cand
    return float(phi)


def touching_region(heightmap: np.ndarray, pixel, cfg) -> np.ndarray:
    """World (x, y) of the occupied pixels connected to `pixel` (8-neighbours): the block there
    and every block touching it, which a push can move as one."""
    from scipy import ndimage

    from pushgrasp.config import OCCUPIED_HEIGHT
    from pushgrasp.geometry import pixel_to_world

    labels, _ = ndimage.label(heightmap > OCCUPIED_HEIGHT, structure=np.ones((3, 3)))
    r, c = (int(v) for v in pixel)
    if not labels[r, c]:
        return np.zeros((0, 2))
    return pixel_to_world(np.argwhere(labels == labels[r, c]), cfg)


def carries_off(heightmap: np.ndarray, start, phi: float, cfg) -> bool:
    """Whether a push from `start` along φ would carry a block surface off the workspace.

    Blocks ahead of the fingers that touch, or that the sweep reaches, are pushed as one chain
    (rows of books in tight clusters): walking the push line from start, a surface after a free
    stretch g moves by push_length − g, if that is positive. The line is checked at the centre
    and at both sides of the fingers' width. It is true when any surface would end within
    CHAIN_MARGIN of the workspace edge: chains carried that way lost most pushed blocks.
    """
    from pushgrasp.config import OCCUPIED_HEIGHT
    from pushgrasp.geometry import direction_in_pixels, pixel_to_world

    n, length = heightmap.shape[0], cfg.gripper.push_length
    ahead = direction_in_pixels(phi)
    side = np.array([ahead[1], -ahead[0]])
    half_width = cfg.gripper.finger_width / 2 / cfg.pixel_size
    steps = np.arange(int(np.ceil(np.sqrt(2) * n)))
    limit = cfg.workspace_size / 2 - CHAIN_MARGIN
    move = length * np.array([np.cos(phi), np.sin(phi)])
    for offset in (0.0, -half_width, half_width):
        line = np.asarray(start, np.float64) + offset * side + steps[:, None] * ahead
        idx = np.rint(line).astype(int)
        inside = np.all((idx >= 0) & (idx < n), axis=1)
        idx = idx[: np.argmin(inside) if not inside.all() else len(idx)]
        occupied = heightmap[idx[:, 0], idx[:, 1]] > OCCUPIED_HEIGHT
        gap = np.cumsum(~occupied) * cfg.pixel_size
        carried = occupied & (gap < length)
        if not carried.any():
            continue
        xy = pixel_to_world(idx[carried], cfg)
        shift = (length - gap[carried])[:, None] / length * move
        if np.any(np.abs(xy + shift) > limit):
            return True
    return False


def push_start(heightmap: np.ndarray, pixel, phi: float) -> np.ndarray:
    """Pixel from which to push so that the surface under `pixel` is swept along φ.

    Walks from pixel along −φ while the height stays within SAME_SURFACE of the pixel's (and
    above the table), then FINGER_MARGIN pixels more; a pixel on the bare table is kept.
    """
    from pushgrasp.config import OCCUPIED_HEIGHT
    from pushgrasp.geometry import direction_in_pixels

    n = heightmap.shape[0]
    p = np.asarray(pixel, dtype=np.float64)
    top = float(heightmap[int(p[0]), int(p[1])])
    if top <= OCCUPIED_HEIGHT:
        return np.asarray(pixel, dtype=np.int64)
    back = -direction_in_pixels(phi)
    steps = 0
    for k in range(1, MAX_STEP_BACK + 1):
        q = np.clip(np.rint(p + k * back), 0, n - 1).astype(int)
        steps = k
        if heightmap[q[0], q[1]] < top - SAME_SURFACE:
            break
    return np.clip(np.rint(p + (steps + FINGER_MARGIN) * back), 0, n - 1).astype(np.int64)


class FullSystemPolicy:
    name = "full"

    def __init__(self, grasp_policy, push_nets, threshold: float = DEFAULT_THRESHOLD,
                 push_noise: float = 0.0,
                 max_consecutive_pushes: int = 3,
                 alternatives: int = GATE_ALTERNATIVES, trust_aligned: bool = True,
                 push_directions: int = 0, push_floor: float = 0.0, push_pixels: int = 1):
        if not 0.0 <= float(threshold) <= 1.0:
            raise ConfigError(f"threshold τ must be within [0, 1], got {threshold}")
        self.grasp = grasp_policy
        self.cfg = getattr(grasp_policy, "cfg", None) or SimConfig()
        self.push = push_nets
        self.threshold = float(threshold)
        self.push_noise = float(push_noise)
        self.max_consecutive_pushes = int(max_consecutive_pushes)
        if int(alternatives) < 0:
            raise ConfigError(f"alternatives must be ≥ 0, got {alternatives}")
        self.alternatives = int(alternatives)
        self.trust_aligned = bool(trust_aligned)
        if int(push_directions) < 0:
            raise ConfigError(f"push_directions must be ≥ 0, got {push_directions}")
        self.push_directions = int(push_directions)
        if not 0.0 <= float(push_floor) <= 1.0:
            raise ConfigError(f"push_floor must be within [0, 1], got {push_floor}")
        self.push_floor = float(push_floor)
        if int(push_pixels) < 1:
            raise ConfigError(f"push_pixels must be ≥ 1, got {push_pixels}")
        self.push_pixels = int(push_pixels)
        self._pushes_in_row = 0
        self._before_push: np.ndarray | None = None
        self.rng = np.random.default_rng(0)
        self.decisions: list[dict] = []
        self.last_decision: dict | None = None

    def reset(self, seed: int) -> None:
        self.grasp.reset(seed)
        self.rng = np.random.default_rng([int(seed), 13])
        self.decisions = []
        self.last_decision = None
        self._pushes_in_row = 0
        self._before_push = None

    def _best_response(self, hm, first: GraspDecision) -> GraspDecision:
        """The follower's best response: of up to ``alternatives`` further proposals (each the
        position branch's best pixel outside ALTERNATIVE_RADIUS of its failures and of those
        already offered, with its own θ, clearance and Q), the highest-Q one whose grasp passes
        the gate at max(τ, ALTERNATIVE_THRESHOLD); else `first`. The grasp agent's failure
        memory is left as it was."""
        offered = [tuple(int(x) for x in first.pixel)]
        bar = max(self.threshold, ALTERNATIVE_THRESHOLD)
        best = None
        for d in further_proposals(self.grasp, hm, offered, self.alternatives):
            if passes_gate(d, bar, self.trust_aligned) and (best is None or d.q > best.q):
                best = dataclasses.replace(d, alternative=len(offered) - 1)
        return best or first

    def _rated_direction(self, patch) -> tuple[float, float | None, float]:
        """(φ, its critic value or None, the actor's φ) for a push at this patch: the actor's
        direction, or with ``push_directions`` the one the push critic rates highest of the
        actor's and that many evenly spaced ones. The value is computed only when a rule uses
        it."""
        phi, _ = self.push.direction(patch)
        if not (self.push_directions or self.push_floor > 0 or self.push_pixels > 1):
            return phi, None, phi
        candidates = [phi] if not self.push_directions else [
            phi, *np.linspace(-np.pi, np.pi, self.push_directions, endpoint=False)]
        values = [self.push.value(patch, float(c)) for c in candidates]
        best = int(np.argmax(values))
        return float(candidates[best]), float(values[best]), phi

    def _push_choice(self, hm, d: GraspDecision, explore: bool):
        """(pixel, φ, value, the actor's φ) of the push: from d's pixel, or with ``push_pixels``
        from whichever of d and the next push_pixels − 1 proposals the push critic rates highest
        (the first on a tie); exploration noise on the direction."""
        pixel, (phi, value, phi_actor) = d.pixel, self._rated_direction(d.patch)
        offered = [tuple(int(x) for x in d.pixel)]
        for other in further_proposals(self.grasp, hm, offered, self.push_pixels - 1):
            rated = self._rated_direction(other.patch)
            if rated[1] > value:
                pixel, (phi, value, phi_actor) = other.pixel, rated
        if explore and self.push_noise > 0:
            phi = float(np.angle(np.exp(1j * (phi + self.rng.normal(0, self.push_noise)))))
        return pixel, phi, value, phi_actor

    def act(self, obs: dict, info: dict, explore: bool = False) -> dict:
        if not isinstance(obs, dict) or "heightmap" not in obs:
            raise ValueError("observation must be a dict with a 'heightmap' array")
        info = info or {}
        hm = obs["heightmap"]
        view = self.grasp.view_for_memory(hm, explore)
        self.grasp.observe(info, view)
        if info.get("primitive") == 1 and self._before_push is not None:
            moved = np.abs(np.asarray(hm) - self._before_push) > CHANGE_HEIGHT
            if moved.sum() >= CHANGED_PIXELS:
                self.grasp.forget_failures(view)
            else:
                self.grasp.remember_failure(self.last_decision["pixel"], heightmap=view)
        d = self.grasp.decide(hm, explore=explore)
        passes = passes_gate(d, self.threshold, self.trust_aligned)
        if self.alternatives and not explore and not passes:
            d = self._best_response(hm, d)
        self.grasp.acted_on(d)
        decision = {"pixel": d.pixel, "theta": d.theta, "q": d.q,
                    "tau": self.threshold, "patch": d.patch,
                    "alternative": d.alternative}
        forced = self._pushes_in_row >= self.max_consecutive_pushes
        decision["clear"] = d.clear
        push = None
        if not (passes_gate(d, self.threshold, self.trust_aligned) or forced):
            push = self._push_choice(hm, d, explore)
            if push[2] is not None:
                decision["push_value"] = push[2]
                if push[2] < self.push_floor and d.clear is not False:
                    push, decision["declined"] = None, True  # it would not earn its action
        if push is None:
            self._pushes_in_row = 0
            decision.update(choice="grasp", phi=None, forced=forced)
            action = make_action(0, d.pixel, d.theta)
        else:
            pixel, phi, _, phi_actor = push
            phi = keep_on_table(pixel, phi, self.cfg, np.asarray(hm))
            start = push_start(np.asarray(hm), pixel, phi)
            decision.update(choice="push", phi=phi, phi_actor=phi_actor, push_from=start)
            if pixel is not d.pixel:  # push_pixels chose another proposal's pixel
                decision["push_pixel"] = pixel
            action = make_action(1, start, phi)
            self._pushes_in_row += 1
            self._before_push = np.array(hm, dtype=np.float32)
        self.decisions.append({k: v for k, v in decision.items() if k != "patch"})
        self.last_decision = decision
        return action


def build(weights, grasp_weights, threshold: float = DEFAULT_THRESHOLD,
          alternatives: int = GATE_ALTERNATIVES, runtime: str = "onnx", trust_aligned: bool = True,
          push_directions: int = 0, push_floor: float = 0.0, push_pixels: int | None = None,
          max_consecutive_pushes: int = 3, **kw) -> FullSystemPolicy:
    """Registry builder: the push agent's weights and the grasp agent's it was trained against
    (agents/registry.py's spec supplies the shipped defaults). push_pixels None: as many as the
    push agent's teacher labelled pushes from (its card's push_teacher_config.pixels; 1 for an
    agent without one), so that it picks among the pixels it learned to rate."""
    from pushgrasp.agents.grasp import DualBranchGraspPolicy
    from pushgrasp.models.push import PushNets
    from pushgrasp.weights import load_card, load_weights

    if push_pixels is None:
        teacher = (load_card(weights) or {}).get("push_teacher_config") or {}
        push_pixels = int(teacher.get("pixels", 1))
    grasp = DualBranchGraspPolicy(weights=grasp_weights, runtime=runtime, **kw)
    nets = PushNets()
    load_weights(nets, weights)
    nets.eval()
    return FullSystemPolicy(grasp, nets, threshold=threshold, alternatives=alternatives,
                            trust_aligned=trust_aligned, push_directions=push_directions,
                            push_floor=push_floor, push_pixels=push_pixels,
                            max_consecutive_pushes=max_consecutive_pushes)
