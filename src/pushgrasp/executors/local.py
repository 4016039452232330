"""Local executors: in this process, or in spawned worker processes that are replaced when
they die or hang."""

from __future__ import annotations

import os
import time
from collections import deque
from collections.abc import Callable

from pushgrasp.config import EPISODE_TIMEOUT_S, ConfigError
from pushgrasp.executors.task import (
    EpisodeTask,
    EpisodeWorker,
    ExecutorError,
    Outcome,
    _attempts_exhausted,
    _Executor,
    one_line,
)


class InProcessExecutor(_Executor):
    """Episodes one after another in this process (no isolation: a crash ends the caller)."""

    name = "inprocess"

    def __init__(self, workers: int | None = None, retries: int = 1):
        self.workers = 1

    def run(self, task: EpisodeTask, seeds, on_done: Callable[[Outcome], None] | None = None):
        import sys

        if task.crash_seeds:
            raise ConfigError("crash injection needs worker processes (processes or ray)")
        torch = sys.modules.get("torch")
        threads = torch.get_num_threads() if torch else None
        try:
            worker = EpisodeWorker(task)
            out = []
            for s in seeds:
                status, _, payload = worker.run_safe(int(s))
                o = (Outcome(int(s), record=payload) if status == "ok"
                     else Outcome(int(s), error=payload))
                out.append(o)
                if on_done:
                    on_done(o)
            return out
        finally:
            if threads and "torch" in sys.modules:
                sys.modules["torch"].set_num_threads(threads)



def _process_main(conn, task: EpisodeTask) -> None:
    """Body of a worker process: build, say ready, then run seeds until told to stop."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    try:
        worker = EpisodeWorker(task)
    except BaseException as err:  # noqa: BLE001
        conn.send(("init_error", None, one_line(err)))
        return
    conn.send(("ready", None, None))
    while True:
        try:
            seed = conn.recv()
        except (EOFError, OSError):
            return
        if seed is None:
            return
        conn.send(worker.run_safe(seed))


class _Proc:
    def __init__(self, ctx, task):
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_process_main, args=(child, task), daemon=True)
        self.proc.start()
        child.close()
        self.ready = False
        self.seed: int | None = None
        self.started = 0.0
        """time.monotonic() when the in-flight seed was sent."""
        self.timed_out = False


class _Run:
    """The state of one ProcessExecutor.run: the seeds still queued, attempts per seed, the
    outcomes so far and the worker processes."""

    def __init__(self, ctx, task: EpisodeTask, seeds: list[int], on_done):
        self.ctx, self.task, self.seeds, self.on_done = ctx, task, seeds, on_done
        self.n = 0
        self.queue = deque(seeds)
        self.attempts: dict[int, int] = {}
        self.results: dict[int, Outcome] = {}
        self.procs: list[_Proc] = []
        self.startup_deaths = 0

    def finish(self, o: Outcome) -> None:
        self.results[o.seed] = o
        if self.on_done:
            self.on_done(o)


def _stop(procs: list[_Proc]) -> None:
    """Ask every worker to stop; terminate the ones that do not."""
    for p in procs:
        try:
            p.conn.send(None)
        except (OSError, ValueError):
            pass
    for p in procs:
        p.proc.join(2)
        if p.proc.is_alive():
            p.proc.terminate()
            p.proc.join(2)


class ProcessExecutor(_Executor):
    """Local worker processes (``spawn``), each building env + policy once.

    A worker that dies is replaced; its episode is retried up to ``retries`` times. A worker
    whose episode outlasts ``episode_timeout`` seconds (None: no limit) is killed and its
    episode reported as failed.
    """

    name = "processes"

    def __init__(self, workers: int | None = None, retries: int = 1,
                 episode_timeout: float | None = EPISODE_TIMEOUT_S):
        if workers is not None and workers <= 0:
            raise ConfigError(f"workers must be positive, got {workers}")
        if episode_timeout is not None and episode_timeout <= 0:
            raise ConfigError(f"episode timeout must be positive, got {episode_timeout}")
        self.workers = workers or os.cpu_count() or 1
        self.retries = int(retries)
        self.episode_timeout = episode_timeout

    def run(self, task: EpisodeTask, seeds, on_done: Callable[[Outcome], None] | None = None):
        import multiprocessing as mp
        from multiprocessing.connection import wait

        seeds = [int(s) for s in seeds]
        if not seeds:
            return []
        run = _Run(mp.get_context("spawn"), task, seeds, on_done)
        run.n = min(self.workers, len(seeds))
        try:
            run.procs = [_Proc(run.ctx, task) for _ in range(run.n)]
            while len(run.results) < len(seeds):
                self._dispatch(run)
                procs = run.procs
                waitables = [p.conn for p in procs] + [p.proc.sentinel for p in procs]
                ready = set(wait(waitables, timeout=self._wait_s(procs)))
                self._kill_overdue(procs)
                for p in list(procs):
                    if p.conn not in ready and p.proc.sentinel not in ready:
                        continue
                    dead = self._receive(p, run)
                    if dead or not p.proc.is_alive():
                        self._replace_dead(p, run)
        finally:
            _stop(run.procs)
        return [run.results[s] for s in seeds]

    @staticmethod
    def _dispatch(run: _Run) -> None:
        """Send the next queued seed to every ready, idle worker."""
        for p in run.procs:
            if p.ready and p.seed is None and run.queue:
                p.seed = run.queue.popleft()
                p.started = time.monotonic()
                run.attempts[p.seed] = run.attempts.get(p.seed, 0) + 1
                try:
                    p.conn.send(p.seed)
                except OSError:  # it just died: its sentinel says so below, and the
                    pass         # seed is retried like any other in-flight episode

    @staticmethod
    def _receive(p: _Proc, run: _Run) -> bool:
        """Read every message worker p has sent; True if its pipe is closed (it died)."""
        while True:
            try:
                if not p.conn.poll():
                    return False
                kind, seed, payload = p.conn.recv()
            except (EOFError, OSError):
                return True
            if kind == "ready":
                p.ready = True
            elif kind == "init_error":
                raise ExecutorError(f"worker start-up failed: {payload}")
            else:
                p.seed = None
                run.finish(Outcome(seed, record=payload, attempts=run.attempts[seed])
                           if kind == "ok" else
                           Outcome(seed, error=payload, attempts=run.attempts[seed]))

    def _replace_dead(self, p: _Proc, run: _Run) -> None:
        """Worker p died: report or requeue its episode, and start another worker if needed."""
        p.proc.join(5)
        code = p.proc.exitcode
        run.procs.remove(p)
        p.conn.close()
        s = p.seed
        if s is not None and p.timed_out:
            run.finish(_attempts_exhausted(s, run.attempts[s], f"episode timed out "
                                           f"after {self.episode_timeout:g} s"))
        elif s is None:
            run.startup_deaths += 1
            if run.startup_deaths > 2 * run.n + len(run.seeds):
                raise ExecutorError(f"worker processes keep dying at start-up "
                                    f"(last exit code {code})")
        elif run.attempts[s] <= self.retries:
            run.queue.appendleft(s)
        else:
            run.finish(_attempts_exhausted(s, run.attempts[s], f"worker process died "
                                           f"(exit code {code})"))
        pending = len(run.queue) + sum(q.seed is not None for q in run.procs)
        if pending > len(run.procs):
            run.procs.append(_Proc(run.ctx, run.task))

    def _wait_s(self, procs: list[_Proc]) -> float | None:
        """Seconds until the earliest in-flight episode is overdue (None: wait for events)."""
        started = [p.started for p in procs if p.seed is not None and not p.timed_out]
        if self.episode_timeout is None or not started:
            return None
        return max(0.0, min(started) + self.episode_timeout - time.monotonic())

    def _kill_overdue(self, procs: list[_Proc]) -> None:
        """Kill workers whose episode outlasted the limit; their sentinels then report them."""
        if self.episode_timeout is None:
            return
        now = time.monotonic()
        for p in procs:
            if p.seed is not None and not p.timed_out and now - p.started > self.episode_timeout:
                p.timed_out = True
                p.proc.kill()
