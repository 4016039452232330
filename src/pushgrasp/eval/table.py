"""Table 1 with one command: every policy on the same test scenes, beside the published figures.

Rows (label → policy name and arguments):

* Random — policy: ``random``
* Oracle — policy: ``oracle`` (simulator ground truth; an upper reference, not a learner)
* Free-side oracle — policy: ``oracle-free`` (ground truth of which block is where + finger
  clearance; labels our pretraining)
* VPG grasp-only — policy: ``vpg-grasp-only`` (baseline, trained here)
* VPG — policy: ``vpg`` (baseline, trained here)
* Paper pretraining (grasp agent) — policy: ``grasp-paper``: the paper-faithful grasp agent (centre
  oracle, loose piles, no clearance check)
* Pretrained only — policy: ``pretrained``
* Grasp agent only — policy: ``grasp``
* Full System τ=0.7 — policy: ``full``, threshold 0.7
* Full System τ=0.8 — policy: ``full``, threshold 0.8
* Full System τ=0.7, paper's gate — policy: ``full``, threshold 0.7, alternatives 0 (the gate judges
  the first proposal only)

Metrics are those of :mod:`pushgrasp.evaluate` (completion, here with a binomial 95% CI
1.96·√(p(1−p)/n); grasp success S/G and action
efficiency S/A as means over all episodes with 95% CIs; VPG's variants over completed episodes
with N/A; mean actions and pushes per episode; decision time per action). The published
figures come from *other simulators* and other object sets — the paper's (25 blocks) and VPG's
(30 objects, its own metric variant) — and are printed beside each row, labelled as such, for
orientation only.

Object suites: ``shapes`` (VPG's toy shapes, 12 per scene unless ``--objects``) and
``novel-heldout`` (the held-out novel objects) are scene families; ``vpg-cases`` cycles through
VPG's 11 test cases (``scenes/vpg_cases``; 33 episodes give 3 per case). Every row runs on
them (a row that could not would be skipped with its reason: BOX_ONLY_POLICIES).

Suites (``--suite``): ``pile``, ``dense`` and ``packed`` run the test seeds
(``evaluate.test_seeds``) on scenes of that family (``SimConfig.scene_family``; ``random`` is
an alias of ``pile``, today's random drops); ``challenging`` cycles through the hand-designed
arrangements of :mod:`pushgrasp.scenes` (episode i uses arrangement i mod 12 and seed
TEST_SEED_START + i for the policy); a path to a folder of scene JSON files (that format)
cycles through its files in sorted order the same way. Arrangement suites report per-scene
stats (``per_scene``). Every scene file is validated before the first row runs.

A row whose policy cannot be built (weights not shipped yet) is reported as "not available"
with the reason, and the table goes on.
"""

from __future__ import annotations

import csv
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from pushgrasp.config import DEFAULT_THRESHOLD, TEST_SEED_START
from pushgrasp.eval.evaluate import Jobs, evaluation_jobs


@dataclass(frozen=True)
class Published:
    source: str
    completion: float | None = None
    grasp_success: float | None = None
    action_efficiency: float | None = None


PAPER = "paper (25 blocks, other simulator)"
VPG_PAPER = "VPG paper (30 objects, other simulator, VPG's metrics)"


VPG_CHALLENGING = "VPG paper, its 11 challenging arrangements (other simulator, VPG's metrics)"
PUBLISHED_CHALLENGING = {
    "vpg": Published(VPG_CHALLENGING, 0.827, 0.772, 0.601),
    "vpg-grasp-only": Published(VPG_CHALLENGING, 0.406, 0.517, 0.517),
}
"""Published figures printed instead of the random-pile ones on the challenging suite and on
folders of scene files (hand-made arrangements, as VPG's challenging cases are)."""


@dataclass(frozen=True)
class Row:
    key: str
    label: str
    policy: str
    kwargs: dict = field(default_factory=dict)
    published: Published | None = None


ROWS: tuple[Row, ...] = (
    Row("random", "Random", "random"),
    Row("oracle", "Oracle", "oracle"),
    Row("oracle-free", "Antipodal free-side oracle", "oracle-free"),
    Row("vpg-grasp-only", "VPG grasp-only", "vpg-grasp-only",
        published=Published(VPG_PAPER, 0.909, 0.558, 0.558)),
    Row("vpg", "VPG", "vpg", published=Published(VPG_PAPER, 1.0, 0.677, 0.609)),
    Row("vpg-grasp-only-objects", "VPG grasp-only, trained with objects",
        "vpg-grasp-only-objects", published=Published(VPG_PAPER, 0.909, 0.558, 0.558)),
    Row("vpg-objects", "VPG, trained with objects", "vpg-objects",
        published=Published(VPG_PAPER, 1.0, 0.677, 0.609)),
    Row("grasp-paper", "Paper pretraining (grasp agent)", "grasp-paper",
        published=Published(PAPER, 0.932, 0.638)),
    Row("pretrained", "Pretrained only", "pretrained", published=Published(PAPER, None, 0.273)),
    Row("grasp", "Grasp agent only", "grasp", published=Published(PAPER, 0.932, 0.638)),
    Row("full-0.7", "Full System τ=0.7", "full", {"threshold": DEFAULT_THRESHOLD},
        published=Published(PAPER, 1.0, 0.815, 0.764)),
    Row("grasp-objects", "Grasp agent only, trained with objects", "grasp-objects",
        published=Published(PAPER, 0.932, 0.638)),
    Row("full-objects-0.7", "Full System τ=0.7, trained with objects", "full-objects",
        {"threshold": DEFAULT_THRESHOLD}, published=Published(PAPER, 1.0, 0.815, 0.764)),
    Row("full-0.8", "Full System τ=0.8", "full", {"threshold": 0.8},
        published=Published(PAPER, 1.0, 0.862, 0.739)),
    Row("full-0.7-first", "Full System τ=0.7, paper's gate (first proposal only)", "full",
        {"threshold": DEFAULT_THRESHOLD, "alternatives": 0, "trust_aligned": False},
        published=Published(PAPER, 1.0, 0.815, 0.764)),
)


def availability(row: Row) -> str | None:
    """None if the row's policy can be built here, else a one-line reason."""
    from pushgrasp.agents import make_policy

    try:
        make_policy(row.policy, **row.kwargs)
    except (ValueError, FileNotFoundError, ImportError, OSError) as err:
        return str(err).splitlines()[0] if str(err) else type(err).__name__
    return None


# --------------------------------------------------------------------------- suites
SUITES = ("pile", "dense", "packed", "tight", "challenging", "shapes", "vpg-cases",
          "novel-heldout")
"""The named suites of the table (any scene family of SimConfig is accepted too)."""
SUITE_ALIASES = {"random": "pile"}
BOX_ONLY_POLICIES: dict[str, str] = {}
"""Rows that run on box scenes only, with the reason they are skipped on other objects. None
today: the ground-truth ``oracle`` grasps across the narrowest width of any object, and the
free-side oracle's antipodal test works on any convex part (agents.pad_contact)."""


def suite_jobs(suite: str, episodes: int, objects: int | None = None) -> Jobs:
    """The episodes of one suite: a scene family, ``challenging`` or a folder of scene files."""
    from pushgrasp import scenes
    from pushgrasp.config import SCENE_FAMILIES

    suite = SUITE_ALIASES.get(suite, suite)
    env_kwargs = {"num_objects": objects} if objects else {}
    if suite in SCENE_FAMILIES:
        return evaluation_jobs(episodes, family=suite, env_kwargs=env_kwargs)
    if suite == "challenging":
        return evaluation_jobs(episodes, scenes=scenes.SCENES_DIR, env_kwargs=env_kwargs,
                               suite=suite)
    if suite == "vpg-cases":  # episode i: case i mod 11, so 33 episodes give 3 per case
        return evaluation_jobs(episodes, scenes=scenes.VPG_CASES_DIR, env_kwargs=env_kwargs,
                               suite=suite)
    if not os.path.isdir(suite):
        raise ValueError(f"suite must be {', '.join(SUITES)} or a folder of scene JSON files, "
                         f"got {suite!r}")
    return evaluation_jobs(episodes, scenes=suite, env_kwargs=env_kwargs)


def _is_box(d: dict) -> bool:
    """Whether a format-2 object dict is a plain block (one centred box part, no density)."""
    parts = d.get("parts", [])
    return (len(parts) == 1 and parts[0].get("type") == "box" and "density" not in d
            and not any(k in parts[0] for k in ("pos", "quat")))


def boxes_only(jobs: Jobs) -> bool:
    """Whether every scene of these episodes holds blocks only (what the box oracles need)."""
    from pushgrasp.config import BOX_FAMILIES, SimConfig

    if jobs.scenes:
        return all(_is_box(d) for s in jobs.scenes.values() for d in s.get("objects", []))
    sim = jobs.env_kwargs.get("sim") or SimConfig()
    if sim.scene_family == "mixture":
        return not any(sim.mixture_weights[len(BOX_FAMILIES):])
    return sim.scene_family in BOX_FAMILIES


def challenging_jobs(episodes: int) -> list[tuple[int, dict]]:
    """[(seed, arrangement)] of the challenging suite."""
    jobs = suite_jobs("challenging", episodes)
    return [(seed, jobs.scenes[seed]) for seed in jobs.seeds]


# --------------------------------------------------------------------------- the table
def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95% Wilson score interval of a proportion: unlike the normal approximation it stays
    inside [0, 1] and does not collapse to ± 0 at 0% or 100%."""
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def run_rows(episodes: int, suite: str = "pile", workers: int | None = None,
             objects: int | None = None, rows=None, progress: bool = True,
             jobs: Jobs | None = None, done: dict | None = None,
             on_row=None) -> list[dict]:
    """Evaluate every row (or the keys in `rows`) on the suite's episodes (or on `jobs`,
    already built); one result dict per row. Rows in `done` ({key: result}) are kept as they
    are; `on_row(results so far)` is called after each row that ran."""
    chosen = list(ROWS)
    if rows:
        keys = {r.key for r in ROWS}
        unknown = [k for k in rows if k not in keys]
        if unknown:
            raise ValueError(f"unknown table row(s) {', '.join(unknown)}; rows: "
                             f"{', '.join(r.key for r in ROWS)}")
        chosen = [r for r in ROWS if r.key in rows]
    jobs = jobs or suite_jobs(suite, episodes, objects)  # bad scene files fail before any row
    results = []
    for row in chosen:
        if done and row.key in done:
            results.append(done[row.key])
            continue
        published = row.published
        if jobs.scenes:  # arrangements: VPG's challenging cases are the published reference
            published = PUBLISHED_CHALLENGING.get(row.key)
        base = {"key": row.key, "label": row.label, "policy": row.policy,
                "policy_kwargs": row.kwargs,
                "published": published.__dict__ if published else None}
        reason = availability(row)
        if reason is None and row.policy in BOX_ONLY_POLICIES and not boxes_only(jobs):
            reason = f"skipped on non-box objects: {BOX_ONLY_POLICIES[row.policy]}"
        if reason is not None:
            results.append({**base, "available": False, "reason": reason})
            continue
        t = time.perf_counter()
        recs = jobs.run(row.policy, workers=workers, policy_kwargs=row.kwargs, progress=progress)
        s = jobs.summarize(recs, row.label)
        n = s["episodes"]
        c = s["completion"]
        s["completion_ci95"] = 1.96 * math.sqrt(c * (1 - c) / n) if n > 1 else 0.0  # binomial
        s["completion_wilson95"] = wilson_interval(round(c * n), n)
        results.append({**s, **base, "available": True, "wall_s": time.perf_counter() - t})
        if on_row is not None:
            on_row(results)
    return results


def _pct(m, h=None) -> str:
    if m is None or (isinstance(m, float) and math.isnan(m)):
        return "–"
    return f"{100 * m:.1f}" + (f" ± {100 * h:.1f}" if h is not None and not math.isnan(h) else "")


def _rate_text(r: dict, metric: str) -> str:
    """GS or AE: mean over episodes ± its 95% CI, or — where every episode scored the same, so
    that interval would read ± 0.0 — the Wilson interval of the pooled grasps (S of G, S of A)."""
    m, h = r[metric], r[f"{metric}_ci95"]
    if m is None or h is None or (isinstance(h, float) and math.isnan(h)) or h > 0:
        return _pct(m, h)
    den = "grasps" if metric == "grasp_success" else "actions"
    eps = [e for e in r.get("per_episode", []) if e.get("end_reason") != "failed"]
    n = sum(e[den] for e in eps)
    if not n:
        return _pct(m)
    lo, hi = wilson_interval(sum(e["successes"] for e in eps), n)
    return f"{100 * m:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]"


def _wilson_text(r: dict) -> str:
    lo, hi = r.get("completion_wilson95") or wilson_interval(
        round(r["completion"] * r["episodes"]), r["episodes"])
    return f"{100 * r['completion']:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]"


def _published_text(p: dict | None) -> str:
    if not p:
        return "–"
    parts = [f"{name} {_pct(p[k])}%" for name, k in
             (("C", "completion"), ("GS", "grasp_success"), ("AE", "action_efficiency"))
             if p.get(k) is not None]
    return f"{' / '.join(parts)} — {p['source']}"


def to_markdown(results: list[dict], suite: str, episodes: int, objects,
                arrangements: bool = False) -> str:
    from pushgrasp.config import SimConfig, family_num_objects

    n = ("per arrangement" if arrangements
         else family_num_objects(suite, objects) or SimConfig().num_objects)
    if suite == "packed" and not arrangements:
        n = f"10–{n} (packed clusters)"
    elif suite == "tight" and not arrangements:
        n = f"up to {n} (2–4 tight clusters and 0–2 loose blocks)"
    lines = [
        f"Table 1 — suite `{suite}`, {episodes} episodes per row, blocks: {n}. Ours: mean over "
        f"all episodes ± 95% CI (GS = S/G, AE = S/A; where every episode scored the same, the "
        f"Wilson interval of the pooled grasps in brackets); VPG-style: over completed episodes, "
        f"AE = N/A. Completion = every block taken by a grasp; *paper def.* = the table was "
        f"emptied before 10 failures in a row (blocks knocked off count as removed, as in the "
        f"paper). *Published* figures come from other simulators and object sets.",
        "",
        "| Method | Completion % [Wilson 95%] | Completion, paper def. % | Grasp success % "
        "| Action efficiency % | VPG-style GS / AE % "
        "| Actions / ep | Pushes / ep | Lost / ep | Decision ms | Published (labelled) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        pub = _published_text(r["published"])
        if not r["available"]:
            lines.append(f"| {r['label']} | not available: {r['reason']} | | | | | | | | | {pub} |")
            continue
        lines.append(
            f"| {r['label']} | {_wilson_text(r)} | "
            f"{_pct(r.get('completion_paper'))} | "
            f"{_rate_text(r, 'grasp_success')} | {_rate_text(r, 'action_efficiency')} | "
            f"{_pct(r['vpg_grasp_success'])} / {_pct(r['vpg_action_efficiency'])} | "
            f"{r['mean_actions']:.1f} | {r['mean_pushes']:.2f} | {r['mean_lost']:.2f} | "
            f"{r['decision_ms']:.1f} | {pub} |")
    lines += paired_lines(results)
    return "\n".join(lines)


PAIRED_REFERENCES = ("vpg-grasp-only", "vpg")
"""Rows every other learned row is compared with, episode by episode on the shared seeds."""


BOOTSTRAP_RESAMPLES = 10_000
"""Resamples of the paired bootstrap (seeded: the interval is the same on every run)."""


def paired_difference(row: dict, ref: dict, metric: str) -> tuple[float, float, float, int] | None:
    """(mean, 2.5th and 97.5th percentile of its paired bootstrap, n) of the per-episode
    difference row − ref in `metric` ("grasp_success" S/G or "action_efficiency" S/A) over the
    seeds both ran. Episodes are resampled in pairs, which removes the scene-to-scene variance
    both rows share, and the percentile interval needs no normal approximation (differences
    near 0 with a few large ones are far from normal)."""
    def value(e):
        den = e["grasps"] if metric == "grasp_success" else e["actions"]
        return e["successes"] / den if den else None

    ours = {e["seed"]: value(e) for e in row.get("per_episode", [])}
    theirs = {e["seed"]: value(e) for e in ref.get("per_episode", [])}
    d = np.array([ours[s] - theirs[s] for s in sorted(ours)
                  if s in theirs and ours[s] is not None and theirs[s] is not None])
    if len(d) < 2:
        return None
    rng = np.random.default_rng(0)
    means = d[rng.integers(0, len(d), size=(BOOTSTRAP_RESAMPLES, len(d)))].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(d.mean()), float(lo), float(hi), len(d)


def paired_lines(results: list[dict]) -> list[str]:
    """Markdown lines: each learned row's paired difference from the VPG rows (if present)."""
    by_key = {r["key"]: r for r in results if r.get("available")}
    refs = [by_key[k] for k in PAIRED_REFERENCES if k in by_key]
    rows = [r for r in results if r.get("available") and r["key"] not in PAIRED_REFERENCES
            and r["key"] not in ("random", "oracle", "oracle-free")]
    if not refs or not rows:
        return []
    lines = ["", "Paired differences on the same seeds (row − reference, percentage points, "
                 "mean [95% paired-bootstrap interval] of the per-episode difference):", "",
             "| Method | " + " | ".join(f"ΔGS vs {r['label']} | ΔAE vs {r['label']}" for r in refs)
             + " |", "|---|" + "---|---|" * len(refs)]
    for r in rows:
        cells = []
        for ref in refs:
            for metric in ("grasp_success", "action_efficiency"):
                p = paired_difference(r, ref, metric)
                cells.append("–" if p is None else
                             f"{100 * p[0]:+.1f} [{100 * p[1]:+.1f}, {100 * p[2]:+.1f}]")
        lines.append(f"| {r['label']} | " + " | ".join(cells) + " |")
    return lines


CSV_FIELDS = ("key", "label", "policy", "available", "reason", "episodes", "completion",
              "completion_ci95", "completion_paper",
              "grasp_success", "grasp_success_ci95", "action_efficiency",
              "action_efficiency_ci95", "vpg_grasp_success", "vpg_action_efficiency",
              "mean_actions", "mean_pushes", "mean_lost", "lost_by_grasp", "lost_by_push",
              "decision_ms", "sim_errors", "failed_episodes",
              "published_source", "published_completion", "published_grasp_success",
              "published_action_efficiency")


def write_csv(results: list[dict], path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_FIELDS, extrasaction="ignore")
        w.writeheader()
        for r in results:
            p = r.get("published") or {}
            w.writerow({**r, "published_source": p.get("source"),
                        "published_completion": p.get("completion"),
                        "published_grasp_success": p.get("grasp_success"),
                        "published_action_efficiency": p.get("action_efficiency")})


def plot_table(results: list[dict], path, title: str = "") -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = (("completion", "completion_ci95", "completion"),
               ("grasp_success", "grasp_success_ci95", "grasp success"),
               ("action_efficiency", "action_efficiency_ci95", "action efficiency"))
    fig, ax = plt.subplots(figsize=(max(8, 1.3 * len(results)), 4.2))
    x = np.arange(len(results))
    width = 0.26
    colours = ("#4c72b0", "#55a868", "#c44e52")
    for j, (k, ci, name) in enumerate(metrics):
        vals = [100 * r[k] if r["available"] and r[k] == r[k] else 0 for r in results]
        errs = [100 * r[ci] if ci and r["available"] and r[ci] == r[ci] else 0 for r in results]
        ax.bar(x + (j - 1) * width, vals, width, yerr=errs, capsize=2, color=colours[j], label=name)
        pub = [(i, 100 * r["published"][k]) for i, r in enumerate(results)
               if r["published"] and r["published"].get(k) is not None]
        if pub:
            ax.scatter([i + (j - 1) * width for i, _ in pub], [v for _, v in pub], marker="_",
                       s=250, color="black", zorder=3,
                       label="published (other simulator)" if j == 0 else None)
    for i, r in enumerate(results):
        if not r["available"]:
            ax.text(i, 3, "not available", rotation=90, ha="center", va="bottom", fontsize=8)
    ax.set_xticks(x, [r["label"] for r in results], rotation=20, ha="right")
    ax.set_ylabel("%")
    ax.set_ylim(0, 118)
    ax.set_yticks(range(0, 101, 20))
    ax.legend(fontsize=8, ncols=4, loc="upper center")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return str(path)


def make_table(episodes: int, suite: str = "pile", workers: int | None = None,
               out: str = "results/table", objects: int | None = None, rows=None,
               command: str = "", progress: bool = True, cards: bool = False,
               resume: bool = False) -> dict:
    """Run the rows and write table.md, table.csv, table.json and table.png into `out`; with
    cards, also record each learned row's metrics in its weights' model card.

    Every finished row is also saved at once as out/rows/<key>.json, so a stopped table loses
    at most the row it was running; with resume, the rows saved there for the same suite,
    episodes and objects are kept and only the others run (two tables with different --rows
    may share one out folder; a last --resume run then writes the whole table).

    `out` is checked before any row runs and created only when a row has finished; the four
    table files are written into a temporary folder beside it and renamed in together
    (pushgrasp.outputs.atomic_dir), so a run that fails leaves no half-written table."""
    from pushgrasp.eval.evaluate import write_json
    from pushgrasp.outputs import atomic_dir, check_dir

    t = time.perf_counter()
    check_dir(out, "--out")
    jobs = suite_jobs(suite, episodes, objects)
    suite = jobs.suite
    stamp = {"suite": suite, "episodes": episodes, "objects": objects}
    done = _finished_rows(os.path.join(out, "rows"), stamp) if resume else {}

    def save(partial):
        row = partial[-1]
        write_json({**stamp, "command": command, "row": row},
                   os.path.join(out, "rows", f"{row['key']}.json"))

    results = run_rows(episodes, suite, workers, objects, rows, progress, jobs=jobs, done=done,
                       on_row=save)
    md = to_markdown(results, suite, episodes, objects, arrangements=bool(jobs.scenes))
    names = [f"table.{ext}" for ext in ("md", "csv", "json", "png")]
    with atomic_dir(out) as tmp:
        staged = [os.path.join(tmp, n) for n in names]
        with open(staged[0], "w") as f:
            f.write(md + "\n")
        write_csv(results, staged[1])
        write_json({"command": command, "suite": suite, "scene_files": list(jobs.files),
                    "episodes": episodes, "objects": objects, "workers": workers,
                    "wall_s": time.perf_counter() - t, "rows": results}, staged[2])
        plot_table(results, staged[3], title=f"suite {suite}, {episodes} episodes per row")
    files = [os.path.join(out, n) for n in names]
    if cards:
        files += record_in_cards(results, suite, command)
    return {"markdown": md, "rows": results, "files": files, "suite": suite}


def _finished_rows(folder: str, stamp: dict) -> dict:
    """{key: row} of the rows saved in `folder` by earlier runs with the same stamp (suite,
    episodes, objects); unreadable or mismatched files are ignored (those rows run again)."""
    import glob
    import json

    done = {}
    for path in sorted(glob.glob(os.path.join(folder, "*.json"))):
        try:
            with open(path) as f:
                saved = json.load(f)
        except (OSError, ValueError):
            continue
        if all(saved.get(k) == v for k, v in stamp.items()) and saved["row"].get("available"):
            done[saved["row"]["key"]] = saved["row"]
    return done


def record_in_cards(results: list[dict], suite: str, command: str) -> list[str]:
    """Write each learned row's metrics (not its per-episode records) into the model card of
    the weights it ran, under metrics.test["table <suite>: <label>"]; return the cards written."""
    from pushgrasp.executors import EpisodeTask, weight_files
    from pushgrasp.weights import record_test_metrics

    written = []
    for r in results:
        if not r["available"]:
            continue
        weights = weight_files(EpisodeTask(r["policy"], r["policy_kwargs"])).get("weights")
        card = weights.with_suffix(".json") if weights is not None else None
        if card is None or not card.is_file():
            continue
        record_test_metrics(card, f"table {suite}: {r['label']}", r, command)
        written.append(str(card))
    return written


# --------------------------------------------------------------------------- latency
def latency_benchmark(decisions: int = 30, objects: int = 25, seed: int = TEST_SEED_START) -> dict:
    """Decision time per action on one CPU thread for VPG and the full system (τ = 0.7), timed
    in one run on the same heightmaps, interleaved so that machine load affects all alike.
    The full system is timed twice: as shipped (ONNX Runtime, models/runtime.py) and with its
    networks in PyTorch (``full_torch_ms``), and the two must decide alike (``same_decisions``).
    Medians in milliseconds. A policy whose weights are not shipped is timed with untrained
    networks of the same architecture (the result says so)."""
    import torch

    from pushgrasp.agents import make_policy
    from pushgrasp.env import ClutterEnv

    torch.set_num_threads(1)
    env = ClutterEnv(num_objects=objects)
    states = [env.reset(seed=seed + i) for i in range(decisions)]
    builds = (("vpg", "vpg", {}), ("full", "full", {"threshold": DEFAULT_THRESHOLD}),
              ("full_torch", "full", {"threshold": DEFAULT_THRESHOLD, "runtime": "torch"}))
    policies, missing = {}, {}
    for key, name, kw in builds:
        try:
            policies[key] = make_policy(name, **kw)
        except (ValueError, FileNotFoundError, OSError) as err:
            missing[name] = str(err).splitlines()[0]
            policies[key] = _untrained(name, **kw)
    samples = {key: [] for key in policies}
    same = 0
    for obs, info in states:
        for key, p in policies.items():
            p.reset(0)
            p.act(obs, info)  # warm
            t = time.perf_counter()
            p.act(obs, info)
            samples[key].append(1000 * (time.perf_counter() - t))
        same += _same_decision(policies["full"].decisions[-1], policies["full_torch"].decisions[-1])
    med = {n: float(np.median(v)) for n, v in samples.items()}
    return {"threads": 1, "decisions": decisions, "objects": objects,
            "vpg_ms": med["vpg"], "full_ms": med["full"], "full_torch_ms": med["full_torch"],
            "compared_with": "full",
            "ratio_vpg_over_ours": med["vpg"] / med["full"],
            "ratio_torch_over_onnx": med["full_torch"] / med["full"],
            "same_decisions": same,
            "cpu": cpu_name(),
            "untrained": {k: v for k, v in missing.items()},
            "note": ("full system τ = 0.7, shipped weights" if not missing else
                     "weights not shipped for " + ", ".join(missing) + ": timed with untrained "
                     "networks of the same architecture (decision time does not depend on the "
                     "weight values)"),
            "samples_ms": samples}


def _same_decision(a: dict, b: dict) -> bool:
    """The same primitive at the same pixel, θ within 1e-6 rad."""
    return (a["choice"] == b["choice"] and np.array_equal(a["pixel"], b["pixel"])
            and abs(a["theta"] - b["theta"]) < 1e-6)


def cpu_name() -> str:
    """The CPU's model name (/proc/cpuinfo, else platform.processor())."""
    import platform

    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _untrained(name: str, runtime: str = "onnx", **_):
    """A policy with the architecture of `name` and fresh weights, for timing only."""
    if name == "vpg":
        from pushgrasp.baselines.vpg.policy import VPGPolicy

        return VPGPolicy()
    from pushgrasp.agents.grasp import DualBranchGraspPolicy
    from pushgrasp.agents.system import FullSystemPolicy
    from pushgrasp.models.push import PushNets

    return FullSystemPolicy(DualBranchGraspPolicy(runtime=runtime), PushNets().eval(),
                            threshold=DEFAULT_THRESHOLD)
