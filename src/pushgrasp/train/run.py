"""The scaffolding every trainer shares (grasp RL, push RL, VPG): the run folder, its config
record, the counters that go into every checkpoint (episode, per-run stats, the last-100
outcome windows), the wall time across resumes, the TensorBoard writer and the checkpoint
cadence. The update rules stay apart from the rollouts (train/td3.py; VPG's Huber step), and
each trainer keeps its own rollout."""

from __future__ import annotations

import dataclasses
import json
import time
from collections import deque
from pathlib import Path

from pushgrasp.train.checkpoint import CheckpointDir

WINDOW = 100
"""Outcomes each window holds (the last 100 grasps, pushes, ...), kept across --resume."""


class RunState:
    """Base of the trainers: call :meth:`open_run` in ``__init__``; then ``episode``,
    ``stats``, the named windows, ``wall_before``, ``resumes``, ``checkpoints`` and ``writer``
    are attributes of the trainer."""

    def open_run(self, run_dir, name: str, cfg, stats=(), windows=()) -> None:
        """Start the run's scaffolding in run_dir (created) and record cfg under name in its
        config.json. stats: the names of the run's integer counters; windows: the names of its
        outcome windows."""
        from torch.utils.tensorboard import SummaryWriter

        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.episode = 0
        self.stats = dict.fromkeys(stats, 0)
        self._windows = tuple(windows)
        for w in self._windows:
            setattr(self, w, deque(maxlen=WINDOW))
        self.wall_before = 0.0
        """Training seconds of the earlier parts of a resumed run."""
        self.resumes = 0
        self.checkpoints = CheckpointDir(self.run_dir)
        self.writer = SummaryWriter(str(self.run_dir))
        with open(self.run_dir / "config.json", "w") as f:
            json.dump({name: dataclasses.asdict(cfg)}, f, indent=1)

    def run_state(self, wall: float | None = None) -> dict:
        """The scaffolding's part of a checkpoint's state."""
        out = {"episode": self.episode}
        if self.stats:
            out["stats"] = dict(self.stats)
        out.update({w: [bool(x) for x in getattr(self, w)] for w in self._windows})
        out.update(wall_s=self.wall_before if wall is None else wall, resumes=self.resumes)
        return out

    def restore_run(self, ck) -> None:
        """Counters and windows from a loaded checkpoint (wall time and resumes: resume_run)."""
        self.episode = int(ck["episode"])
        self.stats = {k: int(ck[f"stats.{k}"]) for k in self.stats}
        for w in self._windows:
            setattr(self, w, deque((bool(x) for x in ck[w]), maxlen=WINDOW))

    def elapsed(self, t0: float) -> float:
        """Training seconds of the whole run: the earlier parts plus this one since t0."""
        return self.wall_before + time.perf_counter() - t0

    def checkpoint_due(self, count: int, every: int) -> bool:
        """Whether count (steps, pushes, ...) crossed a multiple of every since the last
        checkpoint (every 0: only at the end)."""
        return bool(every) and count // every > (self.checkpoints.last_step or 0) // every

    def close_run(self, count: int, t0: float) -> float:
        """Commit the final checkpoint unless the last one is at count; close the writer;
        return the run's training seconds."""
        wall = self.elapsed(t0)
        if self.checkpoints.last_step != count:
            self.save_checkpoint(wall=wall)
        self.writer.close()
        return wall

    def save_checkpoint(self, wall: float | None = None) -> None:  # pragma: no cover
        raise NotImplementedError
