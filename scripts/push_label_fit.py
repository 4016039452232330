"""How well does a push agent pick the teacher's directions? Scored on stored teacher labels.

    python scripts/push_label_fit.py WEIGHTS.safetensors RUN_DIR/SOURCE/labels.npz ...

For every labelled push of the label files (train/push_teacher.py's labels.npz, one per
source), the direction the actor picks is scored with the label of the teacher's direction
nearest to it, and so is the critic's best of the teacher's directions. Prints, per file, the
mean label of the best direction, of all directions (a random push), of the actor's and of the
critic's. Label files from training seeds the weights were not fitted on measure how the fit
generalises.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from pushgrasp.geometry import wrap_angle
from pushgrasp.models.push import PushNets
from pushgrasp.weights import load_weights


def scores(nets: PushNets, labels: dict) -> dict:
    """Mean label of the best, a random, the actor's and the critic's direction."""
    actor, critic = [], []
    for patch, phis, reward in zip(labels["patch"], labels["phi"], labels["reward"]):
        phi, _ = nets.direction(patch)
        actor.append(reward[int(np.argmin(np.abs(wrap_angle(phis - phi))))])
        critic.append(reward[int(np.argmax([nets.value(patch, p) for p in phis]))])
    r = labels["reward"]
    return {"pushes": len(r), "best": r.max(1).mean(), "random": r.mean(),
            "actor": float(np.mean(actor)), "critic": float(np.mean(critic))}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("weights")
    p.add_argument("labels", nargs="+")
    args = p.parse_args()
    torch.set_num_threads(1)
    nets = PushNets()
    load_weights(nets, args.weights)
    nets.eval()
    for path in args.labels:
        with np.load(path, allow_pickle=False) as z:
            s = scores(nets, {k: z[k] for k in z.files})
        print(f"{path}: {s['pushes']} pushes; best {s['best']:.3f}, random {s['random']:.3f}, "
              f"actor {s['actor']:.3f}, critic {s['critic']:.3f}")


if __name__ == "__main__":
    main()
