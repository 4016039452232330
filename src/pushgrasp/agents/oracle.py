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
    """An oracle that knows which sides of a block are free: the labels for packed clutter.

    Blocks are taken tallest first (as the paper's oracle), using ground truth for which block
    each heightmap pixel shows (`info["blocks"]["top_view"]`). On that block's visible top it
    chooses, among every pixel and the yaws of `agents.clearance`, the grasp whose fingers are
    clear (`clearance.clear_maps`) and stay clear under a pixel and a yaw step of error
    (`clearance.robustness`), nearest the block's centre among equals. A block with no clear
    grasp is passed over for the next tallest; if none has one it falls back to the paper
    oracle's grasp (centre, across the narrow side). Never pushes.
    """

    name = "oracle-free"

    def __init__(self, sim=None):
        from pushgrasp.config import SimConfig

        self.cfg = sim or SimConfig()

    def act(self, obs: dict, info: dict) -> dict:
        from pushgrasp.agents import clearance

        blocks = info["blocks"]
        hm = np.asarray(obs["heightmap"], dtype=np.float32)
        clear = clearance.clear_maps(hm, self.cfg)
        robust = clearance.robustness(clear)
        score = np.where(clear, robust, 0.0)  # (A, H, W)
        rows, cols = np.indices(hm.shape)
        for i in np.argsort(-blocks["height"]):
            on_block = blocks["top_view"] == i
            best = np.where(on_block[None], score, 0.0)
            if best.max() <= 0:
                continue
            centre = blocks["pixel"][i]
            dist = np.hypot(rows - centre[0], cols - centre[1])
            k, r, c = np.unravel_index(int(np.argmax(best - 1e-3 * dist[None])), best.shape)
            return make_action(0, (r, c), float(clearance.angles()[k]))
        return super().act(obs, info)  # no clear grasp (or no block): the paper oracle's
