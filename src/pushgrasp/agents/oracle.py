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
        (B, A) whether each block's grasp at each tested yaw is antipodal."""
        from pushgrasp.agents import antipodal, clearance

        blocks = info["blocks"]
        if blocks.get("half_sizes") is None:
            raise ValueError(f"the {self.name} oracle's antipodal test is for boxes; this scene "
                             f"holds other objects (use the 'oracle' policy, or a learnt one)")
        hm = np.asarray(obs["heightmap"], dtype=np.float32)
        clear = clearance.clear_maps(hm, self.cfg)
        score = np.where(clear, clearance.robustness(clear), 0.0)
        good = antipodal.antipodal(blocks["rot"], blocks["half_sizes"], clearance.angles(),
                                   self.cfg, self.antipodal_mu)
        return score, good

    def antipodal_grasp_exists(self, obs: dict, info: dict) -> np.ndarray:
        """(B,) whether each block on the table has a clear antipodal grasp on its visible top."""
        score, good = self.scores(obs, info)
        top = info["blocks"]["top_view"]
        return np.array([bool(np.any((top == i)[None] & good[i][:, None, None] & (score > 0)))
                         for i in range(len(good))])

    def act(self, obs: dict, info: dict) -> dict:
        from pushgrasp.agents import antipodal, clearance

        blocks = info["blocks"]
        score, good = self.scores(obs, info)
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

    @staticmethod
    def _pick(score: np.ndarray, centre, rows, cols, penalty=0.0) -> dict:
        """The grasp of highest score less the penalties, among those with a positive score."""
        from pushgrasp.agents import clearance

        dist = np.hypot(rows - centre[0], cols - centre[1])
        value = np.where(score > 0, score - penalty - CENTRE_WEIGHT * dist[None], -np.inf)
        k, r, c = np.unravel_index(int(np.argmax(value)), score.shape)
        return make_action(0, (r, c), float(clearance.angles()[k]))
