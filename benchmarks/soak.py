"""Soak test: many oracle episodes in one process (memory, speed, sim errors), then the same
evaluation on 1 and 2 local worker processes and on Ray workers (throughput).

    .venv/bin/python benchmarks/soak.py [--episodes 500] [--throughput-episodes 60]
        [--objects 25] [--ray-workers 2] [--out results/soak.json]

Memory is the resident set size (/proc/self/statm) of this process, sampled every
``--sample-every`` episodes; "start" is taken after the first ``--warmup`` episodes (lazy
allocations of MuJoCo, numpy and the first scene), "growth" = end / start − 1 (limit 5%).
The machine's load average is kept beside each figure: on a shared machine the throughput
rows are comparable only when it was similar. The throughput runs use the same test seeds and
must give identical records; the check is in
the JSON (``identical_records``). Ray is skipped when it is not installed; with RAY_ADDRESS
set it runs on that cluster.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def soak(episodes: int, objects: int, warmup: int, sample_every: int) -> dict:
    from tqdm import tqdm

    from pushgrasp.eval.evaluate import test_seeds
    from pushgrasp.executors import EpisodeTask, InProcessExecutor

    seeds = test_seeds(episodes)
    samples = [{"episodes": 0, "rss_mb": rss_mb()}]
    bar = tqdm(total=episodes, desc="soak (one process)", unit="ep")
    sim_errors, done, t_warm = [0], [0], [None]

    def on_done(o):
        done[0] += 1
        sim_errors[0] += o.record is not None and o.record.sim_error is not None
        if done[0] == warmup:
            t_warm[0] = time.perf_counter()
        if done[0] == warmup or done[0] % sample_every == 0 or done[0] == episodes:
            samples.append({"episodes": done[0], "rss_mb": rss_mb(),
                            "wall_s": time.perf_counter() - t0})
        bar.update()

    t0 = time.perf_counter()
    outcomes = InProcessExecutor().run(EpisodeTask("oracle", {}, {"num_objects": objects}),
                                       seeds, on_done=on_done)
    wall = time.perf_counter() - t0
    bar.close()
    start = next(s for s in samples if s["episodes"] == warmup)
    end = samples[-1]
    measured = episodes - warmup
    return {
        "episodes": episodes, "objects": objects, "wall_s": wall,
        "load_avg_15min_at_end": os.getloadavg()[2],
        "episodes_per_min": 60 * episodes / wall,
        "episodes_per_min_after_warmup": 60 * measured / (time.perf_counter() - t_warm[0])
        if measured > 0 else None,
        "rss_mb_first": samples[0]["rss_mb"], "rss_mb_start": start["rss_mb"],
        "rss_mb_end": end["rss_mb"], "rss_growth": end["rss_mb"] / start["rss_mb"] - 1,
        "rss_growth_ok": end["rss_mb"] / start["rss_mb"] - 1 <= 0.05,
        "sim_errors": sim_errors[0],
        "failed_episodes": sum(o.record is None for o in outcomes),
        "cleared": sum(bool(o.record and o.record.cleared) for o in outcomes),
        "samples": samples,
    }


def throughput(episodes: int, objects: int, ray_workers: int) -> dict:
    from pushgrasp.eval.evaluate import evaluate, summarize, test_seeds
    from pushgrasp.executors import ProcessExecutor

    seeds = test_seeds(episodes)
    env = {"num_objects": objects}
    rows, records = [], {}
    configs = [("processes", 1, lambda: ProcessExecutor(1)),
               ("processes", 2, lambda: ProcessExecutor(2))]
    try:
        import ray  # noqa: F401

        from pushgrasp.executors import RayExecutor

        configs.append(("ray", ray_workers, lambda: RayExecutor(ray_workers)))
    except ImportError:
        print("ray not installed: Ray throughput skipped", file=sys.stderr)
    for name, workers, make in configs:
        t = time.perf_counter()
        ex = make()
        t_start = time.perf_counter() - t
        try:
            t = time.perf_counter()
            recs = evaluate("oracle", seeds, env_kwargs=env, executor=ex)
            wall = time.perf_counter() - t
        finally:
            ex.close()
        s = summarize(recs, "oracle")
        key = f"{name}-{workers}"
        records[key] = [{k: v for k, v in r.__dict__.items() if k not in ("seconds", "decision_ms")}
                        for r in recs]
        rows.append({"executor": name, "workers": workers, "episodes": episodes,
                     "startup_s": t_start, "wall_s": wall, "load_avg_1min": os.getloadavg()[0],
                     "episodes_per_min": 60 * episodes / wall,
                     "sim_errors": s["sim_errors"], "failed_episodes": s["failed_episodes"],
                     "completion": s["completion"]})
        print(f"{key}: {rows[-1]['episodes_per_min']:.1f} episodes/min "
              f"({wall:.1f} s, start-up {t_start:.1f} s)")
    first = next(iter(records.values()))
    return {"rows": rows, "identical_records": all(r == first for r in records.values())}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=500)
    p.add_argument("--throughput-episodes", type=int, default=60)
    p.add_argument("--objects", type=int, default=25)
    p.add_argument("--ray-workers", type=int, default=2)
    p.add_argument("--warmup", type=int, default=10)
    p.add_argument("--sample-every", type=int, default=50)
    p.add_argument("--out", default="results/soak.json")
    args = p.parse_args()
    if args.episodes <= args.warmup:
        p.error("--episodes must exceed --warmup")
    result = {"command": " ".join([os.path.basename(sys.executable), *sys.argv]),
              "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                          "platform": platform.platform()},
              "started": time.strftime("%Y-%m-%d %H:%M:%S")}
    result["soak"] = soak(args.episodes, args.objects, args.warmup, args.sample_every)
    s = result["soak"]
    print(f"soak: {s['episodes']} episodes, {s['episodes_per_min']:.1f} episodes/min, RSS "
          f"{s['rss_mb_start']:.1f} → {s['rss_mb_end']:.1f} MB ({100 * s['rss_growth']:+.2f}%), "
          f"sim errors {s['sim_errors']}")
    if args.throughput_episodes > 0:
        result["throughput"] = throughput(args.throughput_episodes, args.objects, args.ray_workers)
    from pushgrasp.eval.evaluate import write_json

    write_json(result, args.out)
    print(f"wrote {args.out}")
    identical = result.get("throughput", {}).get("identical_records", True)
    return 0 if s["rss_growth_ok"] and identical else 1


if __name__ == "__main__":
    sys.exit(main())
