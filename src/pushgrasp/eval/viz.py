"""Pictures people would rather look at than read: scenes, decisions and episode animations."""

from __future__ import annotations

import json
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from pushgrasp.config import SimConfig
from pushgrasp.geometry import direction_in_pixels, gripper_rectangle


def draw_action(ax, action: dict, cfg: SimConfig, color="white", q=None, tau=None) -> None:
    """Draw a grasp as the open gripper's rectangle, a push as an arrow, on (row, col) axes."""
    pixel = np.asarray(action["pixel"], dtype=float)
    angle = float(np.asarray(action["angle"]).reshape(-1)[0])
    if int(action["primitive"]) == 0:
        rect = gripper_rectangle(pixel, angle, cfg)
        closed = np.vstack([rect, rect[:1]])
        ax.plot(closed[:, 1], closed[:, 0], color=color, lw=1.5)
        label = "grasp"
    else:
        d = direction_in_pixels(angle) * cfg.gripper.push_length / cfg.pixel_size
        ax.annotate("", xy=(pixel[1] + d[1], pixel[0] + d[0]), xytext=(pixel[1], pixel[0]),
                    arrowprops=dict(arrowstyle="->", color=color, lw=2))
        label = "push"
    ax.plot(pixel[1], pixel[0], "o", color=color, ms=4)
    if q is not None:
        label += f"  Q={q:.2f}" + (f" τ={tau:.2f}" if tau is not None else "")
    ax.set_title(label, fontsize=9)


def frame(color_image: np.ndarray, heightmap: np.ndarray, action: dict | None, cfg: SimConfig,
          caption: str = "", scale: int = 4) -> np.ndarray:
    """One animation frame: colour view and heightmap side by side with the action drawn."""
    fig, axes = plt.subplots(1, 2, figsize=(6.4, 3.4), dpi=100)
    axes[0].imshow(color_image)
    axes[1].imshow(heightmap, cmap="viridis", vmin=0, vmax=max(0.08, float(heightmap.max())))
    for ax in axes:
        ax.set_xticks([]), ax.set_yticks([])
        if action is not None:
            draw_action(ax, action, cfg)
    axes[0].set_xlabel("colour view"), axes[1].set_xlabel("heightmap")
    fig.suptitle(caption, fontsize=10)
    fig.tight_layout()
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return image


ANIMATION_FPS = 2.0
"""Frames per second of the demo's GIFs (one frame per action; the env's ``render_fps``)."""


def gif_frame_ms(fps: float) -> int:
    """Frame delay in milliseconds for `fps`, as a GIF can hold it (whole centiseconds, ≥ 10 ms).

    GIF stores delays in hundredths of a second, and Pillow's ``duration`` is milliseconds:
    imageio's v2 ``mimsave(duration=1 / fps)`` (seconds, its old unit) wrote a 0 ms delay,
    which viewers play at their own arbitrary speed.
    """
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps!r}")
    return max(10, 10 * round(100.0 / fps))


def save_animation(frames: list[np.ndarray], path: str, fps: float = ANIMATION_FPS) -> str:
    """Write frames (H, W, 3) uint8 as an animated GIF at `fps`, looping forever."""
    from PIL import Image

    if not frames:
        raise ValueError("save_animation needs at least one frame")
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=gif_frame_ms(fps),
                   loop=0)
    return path


def retime_gif(path: str, fps: float = ANIMATION_FPS) -> str:
    """Rewrite an existing GIF with the frame delay of `fps`, frames unchanged (for GIFs
    written before the delay was fixed, e.g. docs/demo/episode.gif)."""
    from PIL import Image, ImageSequence

    with Image.open(path) as gif:
        frames = [f.convert("RGB") for f in ImageSequence.Iterator(gif)]
    tmp = path + ".tmp.gif"
    frames[0].save(tmp, save_all=True, append_images=frames[1:], duration=gif_frame_ms(fps),
                   loop=0)
    os.replace(tmp, path)
    return path


def save_figure(fig, path) -> str:
    """Write fig to path (its folder made if missing), close it, and return the path."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return str(path)


def save_summary(first: np.ndarray, last: np.ndarray, text: str, path: str) -> str:
    """Before/after picture of an episode with its metrics."""
    fig, axes = plt.subplots(1, 2, figsize=(7, 3.9), dpi=100)
    for ax, img, title in ((axes[0], first, "start"), (axes[1], last, "end")):
        ax.imshow(img), ax.set_title(title), ax.set_xticks([]), ax.set_yticks([])
    fig.suptitle(text, fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path)


def family_strip(family: str, seeds: list[int], path: str) -> str:
    """Colour top views of the scenes of `family` at `seeds`, side by side, in one PNG."""
    from PIL import Image

    from pushgrasp.env import make_family_env

    env = make_family_env(family)
    views = []
    for s in seeds:
        env.reset(seed=int(s))
        views.append(np.pad(env.color_view(), ((2, 2), (2, 2), (0, 0)), constant_values=255))
    image = Image.fromarray(np.concatenate(views, axis=1))
    image = image.resize((image.width * 3, image.height * 3), Image.NEAREST)
    image.save(path)
    return str(path)


def decision_picture(heightmap: np.ndarray, decision, cfg: SimConfig, path: str) -> str:
    """The heightmap with a robot Decision drawn on it (pushgrasp act --picture)."""
    fig, ax = plt.subplots(figsize=(4.2, 4.4), dpi=110)
    ax.imshow(heightmap, cmap="viridis")
    angle = decision.extra.get("theta" if decision.primitive == "grasp" else "phi")
    if angle is None:  # policies without those details: recover the angle from the pose
        angle = (decision.grasp["yaw"] if decision.grasp else
                 float(np.arctan2(decision.push["end"][1] - decision.push["start"][1],
                                  decision.push["end"][0] - decision.push["start"][0])))
    draw_action(ax, {"primitive": 0 if decision.primitive == "grasp" else 1,
                     "pixel": decision.pixel, "angle": [angle]}, cfg, q=decision.q,
                tau=decision.threshold)
    ax.set_xticks([]), ax.set_yticks([])
    fig.tight_layout()
    return save_figure(fig, path)


def plot_push_curve(history: list[dict], path: str, window: int = 20) -> str:
    """Fig. 3c analogue: grasp success per episode (and its rolling mean) while the push
    agent trains, with pushes per episode on a second axis. Episodes without a grasp have no
    grasp success (None) and are left out of the first curve."""
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
    graded = [h for h in history if h["grasp_success"] is not None]
    if graded:
        ep = np.array([h["episode"] for h in graded])
        gs = np.array([h["grasp_success"] for h in graded])
        ax.plot(ep, gs, ".", alpha=0.3, label="grasp success (episode)")
        k = min(window, len(gs))
        roll = np.convolve(gs, np.ones(k) / k, mode="valid")
        ax.plot(ep[k - 1:], roll, lw=2, label=f"rolling mean ({k} episodes)")
    if history:
        ax2 = ax.twinx()
        ax2.plot([h["episode"] for h in history], [h["pushes"] for h in history],
                 color="tab:red", alpha=0.4, lw=1)
        ax2.set_ylabel("pushes per episode", color="tab:red")
    ax.set_xlabel("training episode"), ax.set_ylabel("grasp success"), ax.set_ylim(0, 1.05)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("grasp success while the push agent trains")
    fig.tight_layout()
    return save_figure(fig, path)


def decision_figure(rows: list[dict], cfg: SimConfig, path: str, title: str = "") -> str:
    """Fig. 4 analogue. Each row: the scene's colour view, the position branch's heatmap
    (sigmoid of the per-pixel scores) and the heightmap, with the executed action drawn on
    all three (gripper rectangle at θ for a grasp, arrow along φ for a push), Q and τ."""
    fig, axes = plt.subplots(len(rows), 3, figsize=(8.4, 2.9 * len(rows)), dpi=100,
                             squeeze=False)
    for ax_row, row in zip(axes, rows):
        images = [(row["color"], None, "colour view"),
                  (row["position_map"], "magma", "position branch"),
                  (row["heightmap"], "viridis", "heightmap")]
        for ax, (img, cmap, name) in zip(ax_row, images):
            ax.imshow(img, cmap=cmap)
            ax.set_xticks([]), ax.set_yticks([])
            draw_action(ax, row["action"], cfg, color="white" if cmap else "black",
                        q=row.get("q"), tau=row.get("tau"))
            ax.set_xlabel(name, fontsize=8)
        ax_row[0].set_ylabel(f"step {row['step']}: {row['outcome']}", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_sweep(rows: list[dict], path: str) -> str:
    """τ sweep: grasp success, action efficiency (left axis) and pushes per episode (right)."""
    tau = [r["threshold"] for r in rows]
    fig, ax = plt.subplots(figsize=(6, 3.8), dpi=100)
    for key, label in (("grasp_success", "grasp success"),
                       ("action_efficiency", "action efficiency"), ("completion", "completion")):
        ax.errorbar(tau, [100 * r[key] for r in rows],
                    yerr=[100 * r.get(key + "_ci95", 0) for r in rows], marker="o", capsize=3,
                    label=label)
    ax.set_xlabel("threshold τ"), ax.set_ylabel("%")
    ax2 = ax.twinx()
    ax2.plot(tau, [r["mean_pushes"] for r in rows], "s--", color="tab:gray", label="pushes/episode")
    ax2.set_ylabel("pushes per episode")
    lines = ax.get_legend_handles_labels()
    lines2 = ax2.get_legend_handles_labels()
    ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], fontsize=8, loc="lower left")
    ax.set_title("push threshold trade-off")
    fig.tight_layout()
    return save_figure(fig, path)


def read_scalars(run_dir: str, tag: str) -> tuple[np.ndarray, np.ndarray]:
    """(steps, values) of one TensorBoard scalar tag in a run directory, or in a JSON export of
    one (`export_scalars`: what results/training/ ships, so a fresh clone can draw the curves)."""
    if str(run_dir).endswith(".json"):
        with open(run_dir) as f:
            scalars = json.load(f).get("scalars", {})
        if tag not in scalars:
            raise ValueError(f"scalar export {str(run_dir)!r} has no scalar {tag!r}")
        pairs = np.asarray(scalars[tag], dtype=np.float64).reshape(-1, 2)
        return pairs[:, 0].astype(np.int64), pairs[:, 1]
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(run_dir, size_guidance={"scalars": 0})
    acc.Reload()
    if tag not in acc.Tags().get("scalars", []):
        raise ValueError(f"run {run_dir!r} has no scalar {tag!r}")
    events = acc.Scalars(tag)
    return np.array([e.step for e in events]), np.array([e.value for e in events])


def export_scalars(run_dir: str, tags, path: str) -> str:
    """Write the given TensorBoard scalar tags of run_dir as JSON ({"run", "scalars": {tag:
    [[step, value], ...]}}), readable by `read_scalars` without TensorBoard's event files."""
    from pushgrasp.outputs import write_json

    scalars = {}
    for tag in tags:
        steps, values = read_scalars(run_dir, tag)
        scalars[tag] = [[int(a), float(b)] for a, b in zip(steps, values)]
    write_json(path, {"run": str(run_dir), "scalars": scalars})
    return path


def plot_learning_curves(evaluations: dict[str, dict], rl_run: str | None, path: str) -> str:
    """Fig. 3a/3b analogue: (a) grasp success per test episode for evaluated policies (e.g.
    pretrained and grasp agent), (b) rolling grasp success (100 grasps) during grasp RL."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), dpi=100)
    for name, summary in evaluations.items():
        per = [r for r in summary["per_episode"] if r["grasps"]]
        gs = [r["successes"] / r["grasps"] for r in per]
        axes[0].plot(range(1, len(gs) + 1), gs, marker=".", lw=0.8,
                     label=f"{name} (mean {100 * np.mean(gs):.1f}%)")
    axes[0].set_xlabel("test episode"), axes[0].set_ylabel("grasp success")
    axes[0].set_ylim(0, 1.05), axes[0].legend(fontsize=8), axes[0].set_title("(a) per episode")
    if rl_run:
        steps, values = read_scalars(rl_run, "charts/grasp_success_100")
        axes[1].plot(steps, values, lw=1.5)
    axes[1].set_xlabel("grasp attempts during RL"), axes[1].set_ylabel("rolling grasp success")
    axes[1].set_ylim(0, 1.05), axes[1].set_title("(b) grasp RL (100-grasp window, exploring)")
    fig.tight_layout()
    return save_figure(fig, path)
