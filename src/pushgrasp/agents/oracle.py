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


class FreeSideOraclePolicy(OraclePolicy):
    """An oracle that knows which sides of a block are free and grasps antipodally.

    Blocks are taken tallest first (as the paper's oracle), using ground truth for which block
    each heightmap pixel shows (`info["blocks"]["top_view"]`) and for its orientation. On that
    block's visible top it chooses, among every pixel and the yaws of `agents.clearance`, a grasp
    whose fingers are clear (`clearance.clear_maps`), stay clear under a pixel and a yaw step of
    error (`clearance.robustness`), and close inside the friction cone of the block's faces at
    ``antipodal_mu`` (`agents.antipodal`; None skips that test, the earlier oracle): the most
    robust, then the one closest to a face normal, then nearest the block's centre. A block with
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
        for i in order:
            on_block = blocks["top_view"] == i
            best = np.where(on_block[None] & good[i][:, None, None], score, 0.0)
            if best.max() <= 0:
                continue
            return self._pick(best - 0.02 * off_face[i][:, None, None], blocks["pixel"][i],
                              rows, cols)
        self.found = False
        for i in order:  # no antipodal grasp anywhere: the best clear one
            best = np.where((blocks["top_view"] == i)[None], score, 0.0)
            if best.max() > 0:
                return self._pick(best, blocks["pixel"][i], rows, cols)
        return super().act(obs, info)  # nothing clear (or no block): the paper oracle's

    @staticmethod
    def _pick(score: np.ndarray, centre, rows, cols) -> dict:
        from pushgrasp.agents import clearance

        dist = np.hypot(rows - centre[0], cols - centre[1])
        k, r, c = np.unravel_index(int(np.argmax(score - 1e-3 * dist[None])), score.shape)
        return make_action(0, (r, c), float(clearance.angles()[k]))
