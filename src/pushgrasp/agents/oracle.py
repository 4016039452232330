"""The paper's pretraining policy: grasp the tallest block at its centre, across its narrow side."""

from __future__ import annotations

import numpy as np

from pushgrasp.agents.base import make_action


class OraclePolicy:
    """Uses simulator ground truth (`info["blocks"]`): centre pixel and closing yaw of the block
    whose top is highest. Never pushes."""

    name = "oracle"

    def reset(self, seed: int) -> None:
        pass

    def act(self, obs: dict, info: dict) -> dict:
        blocks = info["blocks"]
        if len(blocks["ids"]) == 0:
            raise ValueError("the oracle needs at least one block on the table")
        i = int(np.argmax(blocks["height"]))
        return make_action(0, blocks["pixel"][i], float(blocks["yaw"][i]))


FACE_WEIGHT = 0.5
"""Score lost per friction cone of angle between the closing axis and the face normal: grasps
near the cone's edge slipped (on validation piles at μ = 0.5 the oracle's failed grasps closed
21–25° off the faces with the earlier weight of 0.02), so the face-aligned grasp wins unless it
is far less robust to a pixel or yaw of error."""

CENTRE_WEIGHT = 0.02
"""Score lost per pixel between the grasp and the block's centre pixel: a closing line far from
the centre of mass twists the block between the pads, which slips at low friction (failed grasps
on validation piles at μ = 0.5 sat 4–5 px off the centre with the earlier 0.001)."""


class FreeSideOraclePolicy(OraclePolicy):
    """An oracle that knows which sides of a block are free and grasps antipodally.

    Blocks are taken tallest first (as the paper's oracle), using ground truth for which block
    each heightmap pixel shows (`info["blocks"]["top_view"]`) and for its orientation. On that
    block's visible top it chooses, among every pixel and the yaws of `agents.clearance`, a grasp
    whose fingers are clear (`clearance.clear_maps`), stay clear under a pixel and a yaw step of
    error (`clearance.robustness`), and close inside the friction cone of the block's faces at
    ``antipodal_mu`` (`agents.antipodal`; None skips that test, the earlier oracle): the most
    robust, closest to a face normal (FACE_WEIGHT) and nearest the block's centre (CENTRE_WEIGHT),
    with no other block between the open fingers (`antipodal.alone_between_fingers`). A block with
    no such grasp is passed over for the next tallest. If none has one, ``found`` is False after
    `act` — collection then keeps no label from that step and records the scene as one where a
    grasp cannot hold — and the grasp is the best clear one, else the paper oracle's. Never
    pushes.

    In a scene of objects other than boxes (``half_sizes`` None) the same rules hold with the
    antipodal test of any convex parts, per pixel and tip height (`antipodal.pad_grasps`;
    `object_grasps`); box-only scenes keep the box test, so their labels are as before.
    """

    name = "oracle-free"

    def __init__(self, sim=None, antipodal_mu: float | None = None):
        from pushgrasp.agents.antipodal import ANTIPODAL_MU
        from pushgrasp.config import SimConfig

        self.cfg = sim or SimConfig()
        self.antipodal_mu = ANTIPODAL_MU if antipodal_mu is None else antipodal_mu
        self.found = True
        """Whether the last `act` found a clear antipodal grasp."""

    def scores(self, obs: dict, info: dict) -> tuple[np.ndarray, np.ndarray]:
        """(clear, good): (A, H, W) robustness of each clear grasp (0 where not clear), and
        (B, A) whether each block's grasp at each tested yaw is antipodal (None in a scene of
        other objects, whose test depends on the pixel: `object_grasps`)."""
        from pushgrasp.agents import antipodal, clearance

        blocks = info["blocks"]
        hm = np.asarray(obs["heightmap"], dtype=np.float32)
        clear = clearance.clear_maps(hm, self.cfg)
        score = np.where(clear, clearance.robustness(clear), 0.0)
        if blocks.get("half_sizes") is None:  # objects of any parts: tested per pixel
            return score, None
        good = antipodal.antipodal(blocks["rot"], blocks["half_sizes"], clearance.angles(),
                                   self.cfg, self.antipodal_mu)
        return score, good

    def antipodal_grasp_exists(self, obs: dict, info: dict) -> np.ndarray:
        """(B,) whether each block on the table has a clear antipodal grasp on its visible top."""
        score, good = self.scores(obs, info)
        top = info["blocks"]["top_view"]
        if good is None:
            hm = np.asarray(obs["heightmap"], dtype=np.float32)
            return np.array([bool(self.object_grasps(hm, score, info["blocks"], i)[0].max() > 0)
                             for i in range(len(info["blocks"]["ids"]))])
        return np.array([bool(np.any((top == i)[None] & good[i][:, None, None] & (score > 0)))
                         for i in range(len(good))])

    def act(self, obs: dict, info: dict) -> dict:
        from pushgrasp.agents import antipodal, clearance

        blocks = info["blocks"]
        score, good = self.scores(obs, info)
        if good is None:
            return self._act_objects(obs, info, score)
        rows, cols = np.indices(score.shape[1:])
        off_face = antipodal.face_angles(blocks["rot"], clearance.angles()) / antipodal.cone_angle(
            self.antipodal_mu)
        order = np.argsort(-blocks["height"])
        self.found = True
        hm = np.asarray(obs["heightmap"], dtype=np.float32)
        for i in order:
            on_block = blocks["top_view"] == i
            best = np.where(on_block[None] & good[i][:, None, None], score, 0.0)
            if best.max() <= 0:
                continue
            r, c = np.nonzero(on_block)
            alone = antipodal.alone_between_fingers(hm, blocks["top_view"], i, r, c,
                                                    clearance.angles(), self.cfg)
            best[:, r, c] *= alone
            if best.max() <= 0:
                continue
            return self._pick(best, blocks["pixel"][i], rows, cols,
                              FACE_WEIGHT * off_face[i][:, None, None])
        self.found = False
        for i in order:  # no antipodal grasp anywhere: the best clear one
            best = np.where((blocks["top_view"] == i)[None], score, 0.0)
            if best.max() > 0:
                return self._pick(best, blocks["pixel"][i], rows, cols)
        return super().act(obs, info)  # nothing clear (or no block): the paper oracle's

    def object_grasps(self, hm: np.ndarray, score: np.ndarray, blocks: dict,
                      i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(best, penalty, centre) for object i of a scene of any parts: the robustness of each
        clear grasp on its visible top that is antipodal (`antipodal.pad_grasps`, or the box
        test for a box object) with no other object between the fingers, else 0 (A, H, W); the
        face penalty FACE_WEIGHT × (angle to the contact normals / cone) there; and the pixel
        of its volume centroid (its centre of mass at a uniform density)."""
        from pushgrasp.agents import antipodal, clearance
        from pushgrasp.agents.pad_contact import object_centroid, posed_hulls
        from pushgrasp.geometry import pixel_to_world, world_to_pixel_index

        spec, pos, rot = blocks["objects"][i], blocks["pos"][i], blocks["rot"][i]
        centre = world_to_pixel_index((pos + rot @ object_centroid(spec))[None, :2], self.cfg)[0]
        best, penalty = np.zeros_like(score), np.zeros(score.shape)
        r, c = np.nonzero((blocks["top_view"] == i) & (score.max(axis=0) > 0))
        if len(r) == 0:
            return best, penalty, centre
        yaws, cone = clearance.angles(), antipodal.cone_angle(self.antipodal_mu)
        if spec.is_box:
            ok = antipodal.antipodal(rot[None], spec.half_sizes[None], yaws, self.cfg,
                                     self.antipodal_mu)[0][:, None].repeat(len(r), axis=1)
            angle = antipodal.face_angles(rot[None], yaws)[0][:, None].repeat(len(r), axis=1)
        else:
            ok, angle = antipodal.pad_grasps(
                posed_hulls(spec, pos, rot), pixel_to_world(np.c_[r, c], self.cfg),
                clearance.tip_heights(hm[r, c], self.cfg), yaws, self.cfg, self.antipodal_mu)
        if ok.any():
            ok &= antipodal.alone_between_fingers(hm, blocks["top_view"], i, r, c, yaws,
                                                  self.cfg)
        best[:, r, c] = score[:, r, c] * ok
        penalty[:, r, c] = FACE_WEIGHT * np.minimum(angle, np.pi) / cone
        return best, penalty, centre

    def _act_objects(self, obs: dict, info: dict, score: np.ndarray) -> dict:
        """`act` on a scene of any parts: the same rules, the antipodal test per pixel."""
        blocks = info["blocks"]
        hm = np.asarray(obs["heightmap"], dtype=np.float32)
        rows, cols = np.indices(score.shape[1:])
        order = np.argsort(-blocks["height"])
        self.found = True
        centres = {}
        for i in order:
            best, penalty, centres[i] = self.object_grasps(hm, score, blocks, i)
            if best.max() > 0:
                return self._pick(best, centres[i], rows, cols, penalty)
        self.found = False
        for i in order:  # no antipodal grasp anywhere: the best clear one
            best = np.where((blocks["top_view"] == i)[None], score, 0.0)
            if best.max() > 0:
                return self._pick(best, centres[i], rows, cols)
        return super().act(obs, info)  # nothing clear (or no object): the paper oracle's

    @staticmethod
    def _pick(score: np.ndarray, centre, rows, cols, penalty=0.0) -> dict:
        """The grasp of highest score less the penalties, among those with a positive score."""
        from pushgrasp.agents import clearance

        dist = np.hypot(rows - centre[0], cols - centre[1])
        value = np.where(score > 0, score - penalty - CENTRE_WEIGHT * dist[None], -np.inf)
        k, r, c = np.unravel_index(int(np.argmax(value)), score.shape)
        return make_action(0, (r, c), float(clearance.angles()[k]))
