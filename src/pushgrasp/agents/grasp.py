"""The dual-branch grasp agent (paper §2.2): position FCN → pixel, angle actor on the patch → θ,
angle critic → Q of the decision (kept in ``last_decision`` for the push gate, Q < τ).

Greedy at evaluation. Heightmap-only rules wrap the argmax (documented decisions, all
off-able): pixels no higher than ``OCCUPIED_HEIGHT`` (empty table) are never chosen while any
block is visible; after a failed grasp the pixels within ``avoid_radius`` of it are avoided
until the scene around it changes (greedy decisions with ``local_forget``: within
``forget_radius_px``; while exploring, until the next successful grasp anywhere). A
deterministic policy would otherwise repeat an identical failing grasp on an unchanged scene
until the episode is truncated, and with the memory cleared by every success it came back to
it after each (7 failures on one object of a validation shapes scene). With ``centre`` the
greedy grasp is moved along its closing axis onto the middle of what the fingers would close
on (`agents.centring`), with θ kept and the patch and Q taken at the moved pixel.

With ``clearance`` (ours, for packed clutter) a greedy proposal whose open fingers would come
down on something above the fingertips (`agents.clearance`) is replaced by the best clear grasp
the networks rank highest: the highest-scoring pixel of the position branch that has a clear
yaw, with the angle actor's θ there if that is clear, else the clear yaw that best survives a
pixel and a yaw step of error. ``decide`` reports ``clear``: False when no pixel has a clear
grasp, which the full system treats as a grasp that would fail (it pushes).

With ``align`` (greedy decisions only) θ is turned onto the faces of the block at the pixel
(`agents.face_align`); where no face-aligned yaw there is clear, the top ALIGN_SEARCH pixels are
searched for one. With ``partial_faces`` a top that is not a whole rectangle (partly covered)
still turns θ onto the directions of its bounding rectangle (`face_align.partial_directions`),
but such a grasp is never ``aligned``, so the gate's trust in aligned grasps does not reach it.
A failed grasp's yaw is not tried again near it (RETRY_PX) or anywhere on
the same top surface: the next grasp on that block closes across its other pair of faces, or,
with none left, is marked not clear. With ``jaw_check`` an aligned grasp with a neighbour
standing across the jaw (`agents.jaw`) does not count as clear either: the search goes on, and
where no pixel has a clear aligned grasp without one, the first such grasp is kept, marked not
clear (the grasp agent alone makes it; the full system pushes). With ``clean_jaw`` (off by
default: level on most validation suites, lower on novel objects) the search also goes on past a
grasp with only a corner of another object in its jaw, which is kept (clear) where no searched
pixel has one with nothing else in the jaw. With ``slopes`` a direction of a top surface
whose sides ramp down beyond it (`face_align.ramps`: a prism's ridge, seen across) is no pair
of faces to close on, so the grasp turns to the other direction or is judged by Q alone
(validation shape clusters, 200 scenes: full system 91.1 → 97.4% grasp success). A block
that fits the opening but not with the clearance margin (`face_align.near_limit_faces`) is
closed across its faces, centred on its top surface, and counts as clear until that yaw fails
on it. With ``near_aligned`` such a clear grasp on a square top (a cube's or a square slab's)
is also ``aligned``, so the full system's gate trusts it: before, Q alone judged it, and the
gate pushed a lone 6 cm cube up to 7 times in one validation scene (seed 900 063) where the
grasp held every time (validation shape clusters, 200 scenes: 1.00 → 0.80 pushes an episode).

Exploration (training only): ε-greedy over the occupied pixels and Gaussian noise of std
``angle_noise`` (rad) on θ (TD3's exploration noise). With ``explore_clearance`` the greedy
(non-random) proposals pass through the clearance check before the noise, so that the angle
critic learns the value of the grasps the agent will actually make at evaluation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pushgrasp.agents import clearance
from pushgrasp.agents.base import make_action
from pushgrasp.agents.centring import centre_grasp
from pushgrasp.agents.face_align import (
    PARTIAL_RECTANGULARITY,
    WHOLE_WINDOW_PX,
    aligned_yaws,
    centred_on_surface,
    is_face_aligned,
    near_limit_faces,
    surface_directions,
    top_surface,
    without_ramps,
)
from pushgrasp.agents.jaw import neighbour_in_jaw, others_in_jaw
from pushgrasp.agents.memory import FailureMemory, avoid_all
from pushgrasp.config import CHANGED_PIXELS, OCCUPIED_HEIGHT, PATCH_SIZE, SimConfig
from pushgrasp.geometry import decode_grasp_angle, encode_grasp_angle, wrap_half_turn, zero_pad
from pushgrasp.models.grasp import HEIGHT_SCALE, GraspNets
from pushgrasp.models.runtime import RUNTIMES, make_runtime

SEARCH_FIRST = 32
"""The replacement search first checks only this many top-ranked pixels (a few ms); the
whole clearance maps are computed only when none of them has a robust clear yaw."""
ALIGN_SEARCH = 128
"""Face alignment searches this many top-ranked pixels for a clear face-aligned grasp. With 32,
a third of the grasp agent's failures on validation piles at μ = 0.5 (seeds 900 000+, 20
episodes) closed more than 27° off the faces because none of them had one; 128 raised its grasp
success from 95.2% to 97.5% there, and 512 gave the same."""
ALONE, PARTLY, CROWDED = 2, 1, 0
"""Grades of an aligned grasp's jaw (_aligned_grasp): nothing else in it, part of another
object (a corner poking in), a neighbour across its whole width."""
SEARCH_CHUNK = 8
"""Of those, the first this many are checked alone first (most searches end there)."""
RETRY_PX = 6
"""Within this many pixels (3 cm, about one block) of a failed grasp, or on the top surface
through it (`face_align.top_surface` within `face_align.WHOLE_WINDOW_PX`), face alignment
does not close at the failed yaw again: it tries the block's other pair of faces (a block
leaning on another reads as a strip across its slope, the same failed yaw each time). The
surface covers long blocks: on validation packed scenes at μ = 1.5 the grasp agent failed on
one 11.6 cm block ten times, at pixels 9–10 apart."""
RETRY_TURN = np.radians(30.0)
"""A yaw this near a failed one counts as the same."""
MIN_ROBUSTNESS = 0.5
"""A replacement grasp must stay clear for at least half of the grasps within a pixel and a yaw
step of it (clearance.robustness), so that execution error does not defeat it."""


@dataclass(frozen=True)
class GraspDecision:
    """One decision of the grasp agent: where and how to grasp, and how the agent rates it."""

    pixel: np.ndarray
    """(row, col) int64 heightmap pixel of the grasp centre."""
    theta: float
    """Finger-closing yaw (world, radians, in [−π/2, π/2))."""
    code: np.ndarray
    """The angle code [sin2θ, cos2θ] the critic scored."""
    q: float
    """The critic's min(Q1, Q2) of the grasp."""
    patch: np.ndarray
    """The PATCH_SIZE² heightmap patch (metres) centred on pixel."""
    clear: bool | None
    """Whether the fingers land clear of neighbours (None: the check was not run)."""
    position_score: float
    """The position branch's score at pixel."""
    position_prob: float
    """sigmoid(position_score)."""
    aligned: bool | None = None
    """Whether the heightmap shows the grasp closing across its block's faces, with the fingers
    clear (`agents.face_align.is_face_aligned`; None: alignment was not run)."""
    alternative: int = 0
    """Index of the proposal in the full system's best-response search (0: the first)."""

    def summary(self, keys=("pixel", "theta", "q", "position_score")) -> dict:
        """The decision as the dict kept in ``last_decision`` (and the episode's records)."""
        return {k: getattr(self, k) for k in keys}


def check_heightmap(hm, size: int) -> np.ndarray:
    a = np.asarray(hm, dtype=np.float32)
    if a.shape != (size, size):
        raise ValueError(f"heightmap must have shape ({size}, {size}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("heightmap contains NaN or inf")
    return a


class DualBranchGraspPolicy:
    name = "grasp"

    def __init__(self, nets: GraspNets | None = None, weights=None, epsilon: float = 0.0,
                 angle_noise: float = 0.0, avoid_failed: bool = True, avoid_radius: int = 2,
                 mask_table: bool = True, centre: bool = True, clearance: bool = True,
                 align: bool = True, jaw_check: bool = True, explore_clearance: bool = False,
                 partial_faces: bool = True, local_forget: bool = True, clean_jaw: bool = False,
                 slopes: bool = True, near_aligned: bool = True, sim: SimConfig | None = None,
                 name: str | None = None, runtime: str = "torch"):
        from pushgrasp.weights import load_weights

        if runtime not in RUNTIMES:
            raise ValueError(f"runtime must be one of {', '.join(RUNTIMES)}, got {runtime!r}")

        self.nets = nets if nets is not None else GraspNets()
        if weights is not None:
            load_weights(self.nets, weights)
        self.nets.eval()
        self.cfg = sim or SimConfig()
        self.epsilon, self.angle_noise = float(epsilon), float(angle_noise)
        self.avoid_failed, self.avoid_radius = avoid_failed, avoid_radius
        self.mask_table = mask_table
        self.centre = centre
        self.clearance = clearance
        self.align = align
        self.jaw_check = jaw_check
        self.partial_faces = partial_faces
        self.local_forget = local_forget
        self.clean_jaw = clean_jaw
        self.slopes = slopes
        self.near_aligned = near_aligned
        self.explore_clearance = explore_clearance
        if name:
            self.name = name
        self.rng = np.random.default_rng(0)
        self.failed = FailureMemory()
        """Pixels of failed grasps since the scene last changed (avoided when avoid_failed)."""
        self.last_decision: dict | None = None
        """Summary of the decision last acted on (GraspDecision.summary)."""
        self.last_full_decision: GraspDecision | None = None
        """The whole decision last acted on (the grasp trainer reads its patch and code)."""
        self._memo: dict = {}
        """Position scores (and clearance maps) of the last heightmap decided on (`decide`)."""
        self.runtime = runtime
        """The decision-time backend (models.runtime): "torch" runs the live networks (training
        needs it), "onnx" freezes them at the first decision and runs them in ONNX Runtime."""
        self._runtime = None

    def __getstate__(self):
        """Pickled without the ONNX Runtime sessions (rebuilt at the next decision)."""
        state = dict(self.__dict__)
        state["_runtime"] = None
        return state

    def _backend(self):
        if self._runtime is None:
            self._runtime = make_runtime(self.runtime, self.nets, self.cfg.heightmap_size)
        return self._runtime

    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng([int(seed), 11])
        self.failed.forget()
        self.last_decision = None
        self.last_full_decision = None

    # ------------------------------------------------------------------ failure memory
    def forget_failures(self, heightmap=None) -> None:
        """The scene changed: failed pixels may be grasped again; given the heightmap now, only
        those around which it changed (FailureMemory.forget_changed within forget_radius_px)."""
        if heightmap is None:
            self.failed.forget()
        else:
            self.failed.forget_changed(heightmap, forget_radius_px(self.cfg), CHANGED_PIXELS)

    def remember_failure(self, pixel, theta: float | None = None, heightmap=None) -> None:
        """A grasp at yaw theta (or a push the full system made from it: no theta) at pixel
        failed; heightmap: the view after it, for forget_failures(heightmap)."""
        self.failed.remember(pixel, theta, heightmap)

    def acted_on(self, decision: GraspDecision, keys=("pixel", "theta", "q")) -> None:
        """Record decision as the one taken (another policy, the full system, acted on it), so
        that observe() remembers its pixel if the grasp fails."""
        self.last_decision = decision.summary(keys)

    # ------------------------------------------------------------------ decision
    def candidate_mask(self, hm: np.ndarray, also_avoid=(), radius: int | None = None
                       ) -> np.ndarray:
        """Pixels the position branch may choose: block pixels (all on an empty map), without
        the neighbourhoods (avoid_radius, or radius) of failed pixels and of also_avoid."""
        mask = np.ones(hm.shape, dtype=bool)
        if self.mask_table and (hm > OCCUPIED_HEIGHT).any():
            mask = hm > OCCUPIED_HEIGHT
        if self.avoid_failed:
            r = self.avoid_radius if radius is None else radius
            mask = avoid_all(mask, [*self.failed, *also_avoid], r)
        return mask

    def decide(self, hm: np.ndarray, explore: bool = False, also_avoid=(),
               radius: int | None = None, reuse: bool = False) -> GraspDecision:
        """The grasp for heightmap hm (metres). also_avoid and radius steer the full system's
        best-response search (candidate_mask) without touching the failure memory; with reuse,
        the position scores and clearance maps of the previous call are taken if it saw the
        same heightmap (the search asks for several proposals on one heightmap with unchanged
        networks), and the decision is the same either way."""
        hm = check_heightmap(hm, self.cfg.heightmap_size)
        net = self._backend()
        key = hm.tobytes()
        if not (reuse and self._memo.get("key") == key):
            norm = hm / np.float32(HEIGHT_SCALE)  # models.grasp.normalize_heights, in numpy
            half = PATCH_SIZE // 2
            self._memo = {"key": key, "scores": net.position(norm),
                          "padded": zero_pad(hm, half), "padded_norm": zero_pad(norm, half),
                          "codes": {}}
        memo = self._memo
        scores = memo["scores"]

        def patches(p):
            """(patch in metres, normalized patch) centred on pixel p (geometry.crop_patch)."""
            r, c = int(p[0]), int(p[1])
            return (memo["padded"][r:r + PATCH_SIZE, c:c + PATCH_SIZE].copy(),
                    memo["padded_norm"][r:r + PATCH_SIZE, c:c + PATCH_SIZE].copy())

        mask = self.candidate_mask(hm, also_avoid, radius)
        random_pick = explore and self.rng.uniform() < self.epsilon
        if random_pick:
            idx = np.flatnonzero(mask.ravel())
            flat = int(idx[self.rng.integers(len(idx))])
        else:
            flat = int(np.argmax(np.where(mask, scores, -np.inf)))
        pixel = np.array(np.unravel_index(flat, hm.shape), dtype=np.int64)
        patch, pt = patches(pixel)
        code = self._code_at(pixel, pt)
        theta = float(decode_grasp_angle(code))
        clear = None
        if self.clearance and (not explore or (self.explore_clearance and not random_pick)):
            pixel, theta, code, clear = self._clear_grasp(hm, scores, mask, pixel, theta, code,
                                                          patches)
            patch, pt = patches(pixel)
        if explore and self.angle_noise > 0:
            theta = float(np.mod(theta + self.rng.normal(0, self.angle_noise) + np.pi / 2, np.pi)
                          - np.pi / 2)
            code = encode_grasp_angle(theta)
        aligned = None
        if not explore:
            pixel, theta, code, clear, aligned = self._refine(hm, scores, mask, pixel, theta,
                                                              code, clear, patches)
        patch, pt = patches(pixel)
        q = net.critic_q(pt, code)
        score = float(scores[pixel[0], pixel[1]])
        return GraspDecision(pixel=pixel, theta=theta, code=code, q=q, patch=patch, clear=clear,
                             aligned=aligned, position_score=score,
                             position_prob=float(1 / (1 + np.exp(-score))))

    def _refine(self, hm, scores, mask, pixel, theta, code, clear, patches):
        """(pixel, θ, code, clear, aligned) of a greedy proposal after face alignment (with
        ``align``) and centring (with ``centre``); aligned is None without ``align``."""
        aligned = None
        if self.align:
            pixel, theta, code, clear = self._aligned_grasp(hm, scores, mask, pixel, theta,
                                                            code, clear, patches)
        if self.align and self._near(hm, pixel) is not None:
            pixel = centred_on_surface(self._top(hm, pixel), pixel, theta)
        elif self.centre:
            moved = centre_grasp(hm, pixel, theta, self.cfg)
            if not np.array_equal(moved, pixel) and (
                    not clear or clearance.is_clear(hm, moved, theta, self.cfg)):
                pixel = moved
        if self.align:
            aligned = bool(clear) and (
                is_face_aligned(self._faces(hm, pixel), theta, self.cfg)
                or (self.near_aligned
                    and is_face_aligned(self._near(hm, pixel), theta, self.cfg, near=True)))
        return pixel, theta, code, clear, aligned

    def _top(self, hm, pixel) -> np.ndarray:
        """The whole top surface through pixel (face_align.top_surface within WHOLE_WINDOW_PX)
        in the heightmap decided on, once per pixel."""
        tops = self._memo.setdefault("tops", {})
        key = (int(pixel[0]), int(pixel[1]))
        if key not in tops:
            tops[key] = top_surface(hm, key, WHOLE_WINDOW_PX)
        return tops[key]

    def _on_surface(self, hm, surface_pixel, pixel) -> bool:
        """Whether pixel lies on the whole top surface (_top) through surface_pixel."""
        top = self._top(hm, surface_pixel)
        return bool(np.any((top[:, 0] == int(pixel[0])) & (top[:, 1] == int(pixel[1]))))

    def _near(self, hm, pixel):
        """face_align.near_limit_faces at pixel of the heightmap decided on, once per pixel."""
        near = self._memo.setdefault("near", {})
        key = (int(pixel[0]), int(pixel[1]))
        if key not in near:
            near[key] = near_limit_faces(hm, key, self.cfg, self._top(hm, key))
        return near[key]

    def _yaws(self, hm, pixel, theta: float) -> list[float]:
        """face_align.aligned_yaws at pixel: by the whole surface's faces for a block near the
        limit, else by face_directions."""
        near = self._near(hm, pixel)
        if near is not None:
            return aligned_yaws(near, theta, self.cfg, near=True)
        whole, partial = self._directions(hm, pixel)
        return aligned_yaws(whole if whole is not None else partial, theta, self.cfg)

    def _faces(self, hm, pixel):
        """face_directions at pixel of the heightmap decided on (the aligned flag)."""
        return self._directions(hm, pixel)[0]

    def _directions(self, hm, pixel):
        """(face_directions, face_align.partial_directions where those are None and
        partial_faces is on, else None) at pixel of the heightmap decided on, from one top
        surface, once per pixel (the alignment search, the aligned flag and the best response
        ask again)."""
        memo = self._memo.setdefault("faces", {})
        key = (int(pixel[0]), int(pixel[1]))
        if key not in memo:
            pts = top_surface(hm, key)
            whole = surface_directions(pts, self.cfg)
            partial = (surface_directions(pts, self.cfg, PARTIAL_RECTANGULARITY)
                       if whole is None and self.partial_faces else None)
            if self.slopes:
                whole = without_ramps(hm, pts, whole, self.cfg)
                partial = without_ramps(hm, pts, partial, self.cfg)
            memo[key] = (whole, partial)
        return memo[key]

    def _code_at(self, pixel, patch_norm) -> np.ndarray:
        """The angle actor's code at pixel of the heightmap decided on (once per pixel: the
        clearance search and the best response ask again for pixels already seen)."""
        codes = self._memo["codes"]
        key = (int(pixel[0]), int(pixel[1]))
        if key not in codes:
            codes[key] = self._backend().actor(patch_norm)
        return codes[key].copy()

    def _clear_grasp(self, hm, scores, mask, pixel, theta, code, patches):
        """(pixel, θ, code, clear): the proposal if its fingers are clear, else the best clear
        grasp by position score (see the module docstring); the proposal and False if none.
        patches(pixel) gives the (metres, normalized) patches at a pixel."""
        if clearance.is_clear(hm, pixel, theta, self.cfg):
            return pixel, theta, code, True
        p, robust_p = self._best_clear(hm, scores, mask)
        if p is None:
            return pixel, theta, code, False
        c = self._code_at(p, patches(p)[1])
        th = float(decode_grasp_angle(c))
        if clearance.is_clear(hm, p, th, self.cfg):
            return p, th, c, True
        off = np.abs(wrap_half_turn(clearance.angles() - th))
        k = int(np.argmax(robust_p - 1e-3 * off))
        th = float(clearance.angles()[k])
        return p, th, encode_grasp_angle(th), True

    def _aligned_grasp(self, hm, scores, mask, pixel, theta, code, clear, patches):
        """(pixel, θ, code, clear) turned onto the faces of the block at pixel
        (`agents.face_align`). Where the clearance check is on and no face-aligned yaw at pixel
        is clear, the best-ranked of the ALIGN_SEARCH top pixels that has one is taken; where
        none has, the proposal stays, with clear False (its grasp would slip: the full system
        pushes). With jaw_check, a yaw with a neighbour across the jaw (`agents.jaw`) does not
        end the search; if nothing better is found, the first such grasp is returned with clear
        False. A proposal already without a clear grasp (clear False) is only turned, but for a
        block near the limit (_near_limit_grasp)."""
        def fits(p, yaw):
            return not clear or clearance.is_clear(hm, p, yaw, self.cfg)

        def same_block(failed, p):
            return self._on_surface(hm, failed, p)

        def at(p, th):
            return self._graded_yaw(hm, p, th, fits, same_block, clear)

        if not clear and self.clearance and self._near(hm, pixel) is not None:
            return self._near_limit_grasp(hm, pixel, theta, code, same_block)
        yaw, grade = at(pixel, theta)
        if grade == ALONE or not clear:
            if yaw is None:
                yaw = self._fallback_yaw(pixel, theta, self._yaws(hm, pixel, theta), same_block)
            return pixel, yaw, code if yaw == theta else encode_grasp_angle(yaw), clear
        partly = (pixel, yaw) if grade == PARTLY else None
        crowded = (pixel, yaw) if yaw is not None and grade == CROWDED else None
        for r, c in zip(*np.divmod(_ranked(scores, mask, ALIGN_SEARCH), hm.shape[1])):
            p = np.array([r, c], dtype=np.int64)
            th = float(decode_grasp_angle(self._code_at(p, patches(p)[1])))
            y, grade = at(p, th)
            if grade == ALONE:
                return p, y, encode_grasp_angle(y), True
            if grade == PARTLY and partly is None:
                partly = (p, y)
            if crowded is None and y is not None:
                crowded = (p, y)
        if partly is not None:  # only a corner in the jaw: the closing finger may push it aside
            p, y = partly
            return p, y, code if (p is pixel and y == theta) else encode_grasp_angle(y), True
        if crowded is not None:  # fingers clear, but another object in the jaw: it would slip
            p, y = crowded
            return p, y, code if (p is pixel and y == theta) else encode_grasp_angle(y), False
        if self._near(hm, pixel) is not None:
            return self._near_limit_grasp(hm, pixel, theta, code, same_block)
        return pixel, theta, code, False

    def _graded_yaw(self, hm, p, th, fits, same_block, clear: bool):
        """(yaw, grade) of the first aligned yaw at p that fits and was not failed there: grade
        ALONE if nothing else stands in the jaw at it (with clean_jaw, not even a corner:
        `agents.jaw.anything_in_jaw`), PARTLY if only part of another object does, CROWDED if
        a neighbour stands across the jaw at every such yaw; (None, CROWDED) where there is
        none. Without jaw_check (or for a proposal not clear) the first such yaw is ALONE."""
        ok = [y for y in self._yaws(hm, p, th) if fits(p, y) and self._untried(p, y, same_block)]
        if not (clear and self.jaw_check):
            return (ok[0], ALONE) if ok else (None, CROWDED)
        partly = None
        for y in ok:  # the jaw is sampled only for the yaws needed until one passes
            others = others_in_jaw(hm, p, y, self.cfg)
            if others.all(axis=1).any():  # a neighbour across the jaw
                continue
            if not (self.clean_jaw and others.any()):
                return y, ALONE
            partly = y if partly is None else partly
        if partly is not None:
            return partly, PARTLY
        return (ok[0], CROWDED) if ok else (None, CROWDED)

    def _near_limit_grasp(self, hm, pixel, theta, code, same_block):
        """(pixel, θ, code, clear) on a block nearly as wide as the opening
        (face_align.near_limit_faces): the first face yaw not failed on it whose grasp, centred
        on its top (face_align.centred_on_surface), keeps both fingers clear of everything but
        that top (5 mm pixels cannot check its 2–3 mm a side) and, with jaw_check, has no
        neighbour across the jaw. Else, not clear: the first face yaw not failed on it, or
        _fallback_yaw."""
        yaws = self._yaws(hm, pixel, theta)
        pts = self._top(hm, pixel)
        top = np.zeros(hm.shape, dtype=bool)
        top[pts[:, 0], pts[:, 1]] = True
        fresh = [y for y in yaws if self._untried(pixel, y, same_block)]
        for y in fresh:
            p = centred_on_surface(pts, pixel, y)
            if clearance.is_clear(hm, p, y, self.cfg, ignore=top) and not (
                    self.jaw_check and neighbour_in_jaw(hm, p, y, self.cfg)):
                return p, y, code if y == theta else encode_grasp_angle(y), True
        y = fresh[0] if fresh else self._fallback_yaw(pixel, theta, yaws, same_block)
        return pixel, y, code if y == theta else encode_grasp_angle(y), False

    def _untried(self, pixel, yaw: float, same_block) -> bool:
        """Whether no grasp near pixel, or on its block, failed at about this yaw."""
        return not self.failed.failed_near(pixel, yaw, RETRY_PX, RETRY_TURN, same_block)

    def _fallback_yaw(self, pixel, theta: float, yaws: list[float], same_block) -> float:
        """The yaw of a grasp that has no untried face yaw at pixel: the actor's θ if it is
        untried there, else the first face yaw (a grasp executed anyway, by the grasp agent
        alone or a forced one, does not repeat a failure while another yaw is left)."""
        return theta if self._untried(pixel, theta, same_block) else yaws[0]

    def _best_clear(self, hm, scores, mask):
        """(pixel, its (NUM_ANGLES,) robustness) of the highest-scoring candidate with a robust
        clear yaw (ties to the first pixel in row-major order), or (None, None)."""
        ranked = _ranked(scores, mask, SEARCH_FIRST)
        for chunk in (ranked[:SEARCH_CHUNK], ranked[SEARCH_CHUNK:]):
            # the first robust pixel of the ranking is the same whether it is found in the
            # first chunk or after both: robustness_at is per pixel
            rows, cols = np.divmod(chunk, hm.shape[1])
            robust = clearance.robustness_at(hm, rows, cols, self.cfg)
            ok = np.flatnonzero(robust.max(axis=0) >= MIN_ROBUSTNESS) if len(chunk) else []
            if len(ok):
                return np.array([rows[ok[0]], cols[ok[0]]], dtype=np.int64), robust[:, ok[0]]
        if "maps" not in self._memo:
            self._memo["maps"] = clearance.clear_maps(hm, self.cfg)
        maps = self._memo["maps"]
        robust = clearance.robustness(maps) * maps
        has_clear = mask & (robust.max(axis=0) >= MIN_ROBUSTNESS)
        if not has_clear.any():
            return None, None
        best = int(np.argmax(np.where(has_clear, scores, -np.inf)))
        p = np.array(np.unravel_index(best, hm.shape), dtype=np.int64)
        return p, robust[:, p[0], p[1]]

    def view_for_memory(self, heightmap, explore: bool):
        """The heightmap observe() forgets failures by (the greedy agent's local rule), or None
        (every failure forgotten at a success: exploration, or local_forget off)."""
        return None if explore or not self.local_forget else np.asarray(heightmap)

    def observe(self, info: dict, heightmap=None) -> None:
        """Update the failed-grasp memory from the info of the step just taken; with the
        heightmap it produced (greedy decisions), a success forgets only the failures around
        which the scene changed, without it (exploration, as the shipped weights were trained)
        every failure."""
        if self.last_decision is None or info.get("primitive") != 0:
            return
        if info.get("grasp_success"):
            self.forget_failures(heightmap)
        else:
            self.remember_failure(self.last_decision["pixel"], self.last_decision.get("theta"),
                                  heightmap)

    def act(self, obs: dict, info: dict, explore: bool = False) -> dict:
        if not isinstance(obs, dict) or "heightmap" not in obs:
            raise ValueError("observation must be a dict with a 'heightmap' array")
        self.observe(info or {}, self.view_for_memory(obs["heightmap"], explore))
        d = self.decide(obs["heightmap"], explore=explore)
        self.last_decision = d.summary()
        self.last_full_decision = d
        return make_action(0, d.pixel, d.theta)


def forget_radius_px(cfg) -> int:
    """Pixels around a failed grasp within which a change of the scene makes it worth trying
    again: the reach of its open fingers from the grasp centre (half the opening plus a
    finger's thickness, 4.25 cm: 9 pixels)."""
    reach = cfg.gripper.max_opening / 2 + cfg.gripper.finger_thickness
    return int(np.ceil(reach / cfg.pixel_size - 1e-9))


def _ranked(scores: np.ndarray, mask: np.ndarray, n: int) -> np.ndarray:
    """Flat indices of the n highest-scoring pixels of mask, best first (ties in row-major
    order)."""
    flat = np.flatnonzero(mask.ravel())
    return flat[np.argsort(-scores.ravel()[flat], kind="stable")][:n]


def build(weights, name: str = "grasp", runtime: str = "onnx", **kw) -> DualBranchGraspPolicy:
    """Registry builder (agents/registry.py declares its options, its shipped weights and the
    paper-faithful ``grasp-paper``). Built weights are frozen, so they run in ONNX Runtime."""
    return DualBranchGraspPolicy(weights=weights, name=name, runtime=runtime, **kw)
