"""One replay buffer for every trainer (grasp RL, push RL, VPG): a fixed-capacity ring of named
numpy fields, oldest row overwritten first.

Each trainer declares its fields once (:func:`grasp_fields`, :func:`push_fields`,
:func:`vpg_fields`: name → (row shape, dtype)) and samples in its own way:

* :meth:`ReplayBuffer.sample` — uniform indices, ``rng.integers(len(buffer), size=batch)``
  (grasp and push TD3);
* :meth:`ReplayBuffer.ranked` — VPG's prioritized draw: among the rows a mask selects, ranked by a
  priority field ascending (stable), the row at rank ⌊power-law(power)·(n − 1)⌉.

The buffer's arrays and counters go into the run's checkpoint (train/checkpoint.py) as one unit
with the weights: :meth:`state` / :meth:`load`. A checkpoint of the same capacity is restored
verbatim (bit-identical continuation); a different capacity (VPG's buffer holds the whole
budget, so ``--resume`` with more steps grows it) keeps every saved row, oldest first.
"""

from __future__ import annotations

import numpy as np

from pushgrasp.config import PATCH_SIZE, SimConfig

Fields = dict[str, tuple[tuple[int, ...], type]]


def grasp_fields(size: int = SimConfig.heightmap_size, patch: int = PATCH_SIZE) -> Fields:
    """Grasp transitions. Heightmaps as float16 metres (0.1 mm at these heights): half the
    memory."""
    return {"heightmap": ((size, size), np.float16), "pixel": ((2,), np.int64),
            "r_pos": ((), np.float32), "patch": ((patch, patch), np.float32),
            "code": ((2,), np.float32), "r_ang": ((), np.float32),
            "next_patch": ((patch, patch), np.float32), "done": ((), np.float32)}


def push_fields(patch: int = PATCH_SIZE) -> Fields:
    """Push transitions: the patch at the pushed pixel, the push code [sinφ, cosφ], R_push."""
    return {"patch": ((patch, patch), np.float32), "code": ((2,), np.float32),
            "reward": ((), np.float32)}


def vpg_fields(size: int = SimConfig.heightmap_size) -> Fields:
    """VPG transitions with the stored target (label) and surprise |Q − y| for prioritized
    replay."""
    return {"heightmap": ((size, size), np.float16), "primitive": ((), np.int64),
            "rotation": ((), np.int64), "pixel": ((2,), np.int64), "reward": ((), np.float32),
            "label": ((), np.float32), "surprise": ((), np.float32)}


class ReplayBuffer:
    """Ring buffer of rows with fixed named fields; ``data[name]`` is a (capacity, *shape) array."""

    def __init__(self, capacity: int, fields: Fields):
        if capacity <= 0:
            raise ValueError(f"replay capacity must be positive, got {capacity}")
        self.capacity = int(capacity)
        self.data = {k: np.zeros((self.capacity, *shape), dtype) for k, (shape, dtype) in
                     fields.items()}
        self.pos = 0
        """Slot the next row goes to."""
        self.added = 0
        """Rows ever added (len is min(added, capacity))."""

    def __len__(self) -> int:
        return min(self.added, self.capacity)

    @property
    def full(self) -> bool:
        return self.added >= self.capacity

    def add(self, **row) -> int:
        """Write one row (every field) at the next slot; return its index."""
        if row.keys() != self.data.keys():
            missing, extra = set(self.data) - set(row), set(row) - set(self.data)
            raise ValueError(f"replay row: missing field(s) {sorted(missing)}, "
                             f"unknown field(s) {sorted(extra)}")
        i = self.pos
        for k, v in row.items():
            self.data[k][i] = v
        self.pos = (i + 1) % self.capacity
        self.added += 1
        return i

    def set(self, i: int, **fields) -> None:
        """Overwrite some fields of row i (e.g. a grasp's next patch once it is known)."""
        for k, v in fields.items():
            self.data[k][i] = v

    def sample(self, batch: int, rng: np.random.Generator) -> np.ndarray:
        """Uniform row indices (with replacement)."""
        return rng.integers(len(self), size=batch)

    def ranked(self, mask: np.ndarray, priority: str, rng: np.random.Generator,
               power: float = 2.0) -> int | None:
        """One row among those `mask` (over the first len rows) selects, high `priority`
        favoured: rows ranked ascending by priority (stable), rank ⌊power-law(power)·(n − 1)⌉
        (VPG's prioritized replay). None when the mask selects nothing."""
        idx = np.flatnonzero(mask)
        if len(idx) == 0:
            return None
        order = idx[np.argsort(self.data[priority][idx], kind="stable")]
        rank = int(np.round(rng.power(power) * (len(order) - 1)))
        return int(order[rank])

    # ------------------------------------------------------------------ checkpoints
    def state(self) -> tuple[dict[str, np.ndarray], dict]:
        """(arrays, counters) for a checkpoint."""
        return dict(self.data), {"capacity": self.capacity, "pos": self.pos, "added": self.added}

    def load(self, arrays: dict[str, np.ndarray], counters: dict) -> None:
        """Restore a saved buffer; ValueError (one line) when it does not fit this one."""
        try:
            cap, pos, added = (int(counters[k]) for k in ("capacity", "pos", "added"))
        except (KeyError, TypeError, ValueError):
            raise ValueError("replay counters lack capacity, pos or added") from None
        n = min(added, cap)
        for k, mine in self.data.items():
            if k not in arrays:
                raise ValueError(f"replay lacks field {k!r}")
            a = arrays[k]
            if a.shape != (cap, *mine.shape[1:]) or a.dtype != mine.dtype:
                raise ValueError(f"replay field {k!r} is {a.shape} {a.dtype}, expected "
                                 f"{(cap, *mine.shape[1:])} {mine.dtype}")
        if not 0 <= pos < cap or added < 0:
            raise ValueError(f"replay counters out of range: pos {pos}, added {added}, "
                             f"capacity {cap}")
        if cap == self.capacity:
            for k in self.data:
                self.data[k][:] = arrays[k]
            self.pos, self.added = pos, added
            return
        if n > self.capacity:
            raise ValueError(f"replay holds {n} transitions, more than the capacity "
                             f"{self.capacity} of this run")
        order = np.arange(n) if added < cap else (np.arange(cap) + pos) % cap  # oldest first
        for k in self.data:
            self.data[k][:n] = arrays[k][order]
        self.pos, self.added = n % self.capacity, n
