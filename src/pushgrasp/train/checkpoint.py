"""Run checkpoints for every trainer (pretrain, grasp RL, push RL, VPG): weights, optimizer
state, RNG state, counters and replay committed as one unit, read without unpickling.

On disk, inside the run folder::

    checkpoint-000000040/          one complete checkpoint (the number is the trainer's step)
        weights.safetensors        the modules' tensors (online and target networks)
        state.safetensors          every tensor of the trainer state (optimizer moments, torch RNG)
        state.json                 the rest of that state: counters, statistics, history, the
                                   structure and scalars of each optimizer, numpy and python RNG
        replay.safetensors         the replay buffer's arrays (trainers with a buffer)
        MANIFEST.json              written last: format, step, serial, sha256 + size of each file
    checkpoint-000000034/          the previous one (the newest ``keep`` = 2 are kept)
    latest                         name of the newest checkpoint (for people and tools)

A commit writes every file into a fresh ``checkpoint.tmp-XXXX`` folder (each fsynced), then the
manifest, fsyncs the folder, renames it to ``checkpoint-<step>`` (atomic), updates ``latest``
(write + ``os.replace``) and removes older checkpoints and stray temporaries. A checkpoint is
*complete* when its manifest is present and every file has the size and sha256 it lists; a kill
at any instant leaves the previous complete checkpoint, or the new one, or both. ``--resume``
takes the complete checkpoint with the highest serial (commit count), removes the rest of what
an interrupted commit left, and reports in one line (ValueError) when there is none, when a
file does not match, or when the state lacks a key a trainer needs.

The first commit of a fresh (not resumed) run removes the checkpoints an earlier run left in
the folder, so a later ``--resume`` never mixes two runs.

Nothing here unpickles: tensors are safetensors, everything else is strict JSON. State trees
may hold dicts (any scalar keys), lists, tuples, str/int/float/bool/None, torch tensors and
numpy arrays; a tensor or array leaf goes to ``state.safetensors`` under its path in the tree.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import random
import shutil
import tempfile
from pathlib import Path

import numpy as np
import torch
from torch import nn

FORMAT = "pushgrasp-checkpoint/1"
MANIFEST = "MANIFEST.json"
LATEST = "latest"
PREFIX = "checkpoint-"
TMP_PREFIX = "checkpoint.tmp-"
FILES = ("weights.safetensors", "state.safetensors", "state.json", "replay.safetensors")
OLD_FORMAT = ("checkpoint.pt", "checkpoint.safetensors", "replay.npz")


def _fault(label: str) -> None:
    """Called before every write, fsync, rename and removal of a commit (label names the
    step); tests replace it to kill a commit at each of its steps."""


# --------------------------------------------------------------------------- state trees
def encode_state(tree) -> tuple[object, dict[str, torch.Tensor]]:
    """(JSON-able skeleton, tensors by name). Markers: {"$tensor": name}, {"$array": name},
    {"$tuple": [...]}, {"$items": [[key, value], ...]} (dicts with non-str or "$" keys),
    {"$float": "nan" | "inf" | "-inf"}."""
    tensors: dict[str, torch.Tensor] = {}

    def enc(x, path: str):
        if isinstance(x, torch.Tensor):
            tensors[path] = x.detach().cpu().contiguous().clone()
            return {"$tensor": path}
        if isinstance(x, np.ndarray):
            tensors[path] = torch.from_numpy(np.ascontiguousarray(x).copy())
            return {"$array": path}
        if isinstance(x, (bool, np.bool_)):
            return bool(x)
        if isinstance(x, (int, np.integer)):
            return int(x)
        if isinstance(x, (float, np.floating)):
            x = float(x)
            return x if math.isfinite(x) else {"$float": repr(x)}
        if x is None or isinstance(x, str):
            return x
        if isinstance(x, tuple):
            return {"$tuple": [enc(v, f"{path}/{i}") for i, v in enumerate(x)]}
        if isinstance(x, list):
            return [enc(v, f"{path}/{i}") for i, v in enumerate(x)]
        if isinstance(x, dict):
            if all(isinstance(k, str) and not k.startswith("$") for k in x):
                return {k: enc(v, f"{path}/{k}") for k, v in x.items()}
            return {"$items": [[enc(k, f"{path}/key"), enc(v, f"{path}/{k}")]
                               for k, v in x.items()]}
        raise TypeError(f"checkpoint state {path or '/'}: cannot store a {type(x).__name__}")

    return enc(tree, ""), tensors


def decode_state(skeleton, tensors: dict[str, torch.Tensor]):
    """Inverse of :func:`encode_state`; ValueError when a named tensor is absent."""

    def dec(x):
        if isinstance(x, list):
            return [dec(v) for v in x]
        if not isinstance(x, dict):
            return x
        if len(x) == 1:
            (k, v), = x.items()
            if k in ("$tensor", "$array"):
                if v not in tensors:
                    raise ValueError(f"state.safetensors lacks tensor {v!r}")
                return tensors[v] if k == "$tensor" else tensors[v].numpy()
            if k == "$tuple":
                return tuple(dec(i) for i in v)
            if k == "$items":
                return {dec(a): dec(b) for a, b in v}
            if k == "$float":
                return float(v)
        return {k: dec(v) for k, v in x.items()}

    return dec(skeleton)


# --------------------------------------------------------------------------- RNG state
def rng_state(rng: np.random.Generator | None = None) -> dict:
    """The python, numpy (the trainer's Generator) and torch (global CPU) RNG states."""
    return {"python": random.getstate(),
            "numpy": rng.bit_generator.state if rng is not None else None,
            "torch": torch.get_rng_state()}


def restore_rng(rng: np.random.Generator | None, state: dict) -> None:
    try:
        random.setstate(state["python"])
        if rng is not None:
            rng.bit_generator.state = state["numpy"]
        torch.set_rng_state(state["torch"])
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise ValueError(f"RNG state unusable: {type(err).__name__}: "
                         f"{str(err).splitlines()[0] if str(err) else ''}") from None


def resume_run(ck, buffer, rng: np.random.Generator | None) -> tuple[float, int]:
    """What every trainer restores alike from checkpoint ck: its replay into buffer and the RNG
    state; returns (wall seconds of the run so far, resumes including this one)."""
    try:
        buffer.load(ck.replay, ck["replay"])
    except ValueError as err:
        raise ValueError(f"--resume: checkpoint {ck.path.name}: {err}") from None
    restore_rng(rng, ck["rng"])
    return float(ck["wall_s"]), int(ck["resumes"]) + 1


def load_optimizer(opt, state, name: str) -> None:
    """opt.load_state_dict with a one-line ValueError when the saved state does not fit."""
    try:
        opt.load_state_dict(state)
    except (ValueError, KeyError, TypeError, IndexError, RuntimeError) as err:  # torch's checks
        msg = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ValueError(f"optimizer state {name!r} does not fit this run: {msg}") from None


# --------------------------------------------------------------------------- files
def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _write(path: Path, data: bytes) -> dict:
    _fault(f"write {path.name}")
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        _fault(f"fsync {path.name}")
        os.fsync(f.fileno())
    return {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)}


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _step_of(name: str) -> int:
    return int(name[len(PREFIX):]) if name[len(PREFIX):].isdigit() else -1


def read_manifest(folder: Path) -> dict | None:
    """The folder's manifest if it is present and well formed, else None."""
    try:
        m = json.loads((folder / MANIFEST).read_text())
    except (OSError, ValueError):
        return None
    if (not isinstance(m, dict) or m.get("format") != FORMAT or not isinstance(m.get("files"), dict)
            or not isinstance(m.get("serial"), int) or not isinstance(m.get("step"), int)):
        return None
    return m


def verify(folder: Path) -> str | None:
    """None when folder holds a complete checkpoint, else why not (a few words)."""
    m = read_manifest(folder)
    if m is None:
        return "no manifest" if not (folder / MANIFEST).exists() else "unreadable manifest"
    for name, entry in m["files"].items():
        p = folder / name
        if name not in FILES or not isinstance(entry, dict):
            return f"manifest lists an unknown file {name!r}"
        if not p.is_file():
            return f"{name} is missing"
        if p.stat().st_size != entry.get("bytes"):
            return f"{name} has {p.stat().st_size} bytes, the manifest says {entry.get('bytes')}"
        if _sha256(p) != entry.get("sha256"):
            return f"{name} does not match its sha256"
    for name in ("weights.safetensors", "state.json"):
        if name not in m["files"]:
            return f"manifest lacks {name}"
    return None


class Checkpoint:
    """A loaded checkpoint: ``ck[key]`` (dotted keys reach into dicts, e.g. "stats.successes")
    raises a one-line ValueError naming the key when it is absent."""

    def __init__(self, path: Path, manifest: dict, state: dict, replay: dict | None):
        self.path, self.manifest, self.state, self.replay = path, manifest, state, replay

    @property
    def step(self) -> int:
        return int(self.manifest["step"])

    def __getitem__(self, key: str):
        x = self.state
        for part in key.split("."):
            if not isinstance(x, dict) or part not in x:
                raise ValueError(f"--resume: checkpoint {str(self.path)!r} lacks {key!r} "
                                 f"(written by another trainer or version?)")
            x = x[part]
        return x

    def get(self, key: str, default=None):
        try:
            return self[key]
        except ValueError:
            return default


class CheckpointDir:
    """The checkpoints of one run folder: :meth:`commit` and :meth:`load`.

    resume=False (a fresh run): the first commit removes the checkpoints already there.
    """

    def __init__(self, run_dir, resume: bool = False, keep: int = 2):
        if keep < 1:
            raise ValueError(f"keep must be ≥ 1, got {keep}")
        self.run_dir = Path(run_dir)
        self.keep = keep
        self.serial = 0
        self._inherited = resume  # earlier checkpoints belong to this run
        self.last_step: int | None = None
        """Step of the newest checkpoint this run wrote or resumed from."""

    # ------------------------------------------------------------------ listing
    def _candidates(self) -> list[Path]:
        if not self.run_dir.is_dir():
            return []
        return [p for p in self.run_dir.iterdir() if p.is_dir()
                and (p.name.startswith(PREFIX) or p.name.startswith(TMP_PREFIX))]

    def newest_complete(self) -> tuple[dict, Path] | None:
        """(manifest, folder) of the complete checkpoint with the highest serial, or None.
        Folders are verified newest first; the search stops at the first complete one."""
        listed = []
        for p in self._candidates():
            m = read_manifest(p)
            if m is not None:
                listed.append((m["serial"], p.name.startswith(PREFIX), m, p))
        for _, _, m, p in sorted(listed, key=lambda t: t[:2], reverse=True):
            if verify(p) is None:
                return m, p
        return None

    def _remove(self, p: Path) -> None:
        """Manifest first: a removal cut short leaves a folder that is plainly incomplete."""
        _fault(f"remove {p.name}")
        try:
            (p / MANIFEST).unlink()
        except OSError:
            pass
        shutil.rmtree(p, ignore_errors=True)

    # ------------------------------------------------------------------ commit
    def commit(self, step: int, modules: nn.Module, state: dict,
               replay: dict[str, np.ndarray] | None = None) -> Path:
        """Write one checkpoint as a unit (see the module docstring); returns its folder."""
        from safetensors.numpy import save as save_arrays
        from safetensors.torch import save as save_tensors

        self.run_dir.mkdir(parents=True, exist_ok=True)
        skeleton, tensors = encode_state(state)
        weights = {k: v.detach().cpu().contiguous() for k, v in modules.state_dict().items()}
        blobs = {"weights.safetensors": save_tensors(
                     weights, metadata={"architecture": type(modules).__name__}),
                 "state.safetensors": save_tensors(tensors),
                 "state.json": json.dumps(skeleton, allow_nan=False).encode()}
        if replay is not None:
            blobs["replay.safetensors"] = save_arrays(
                {k: np.ascontiguousarray(v) for k, v in replay.items()})
        _fault("mkdtemp")
        tmp = Path(tempfile.mkdtemp(prefix=TMP_PREFIX, dir=self.run_dir))
        os.chmod(tmp, 0o755)  # mkdtemp makes 0700 folders
        files = {name: _write(tmp / name, data) for name, data in blobs.items()}
        self.serial += 1
        manifest = {"format": FORMAT, "step": int(step), "serial": self.serial, "files": files}
        _write(tmp / MANIFEST, json.dumps(manifest, indent=1).encode())
        _fault("fsync folder")
        _fsync_dir(tmp)
        if not self._inherited:  # a fresh run: what an earlier run left goes first
            for p in self._candidates():
                if p != tmp:
                    self._remove(p)
            for name in OLD_FORMAT:  # files of the format before this one
                if (self.run_dir / name).is_file():
                    _fault(f"remove {name}")
                    (self.run_dir / name).unlink()
            self._inherited = True
        final = self.run_dir / f"{PREFIX}{int(step):09d}"
        old = None
        if final.exists():  # the same step again (e.g. a finished run resumed): swap it out
            old = Path(tempfile.mkdtemp(prefix=TMP_PREFIX, dir=self.run_dir))
            old.rmdir()
            _fault("rename aside")
            os.rename(final, old)
        _fault("rename")
        os.rename(tmp, final)
        _fault("fsync run folder")
        _fsync_dir(self.run_dir)
        self._write_latest(final.name)
        self.last_step = int(step)
        self._prune(keep_also=final)
        return final

    def _write_latest(self, name: str) -> None:
        tmp = self.run_dir / f"{LATEST}.tmp"
        _write(tmp, (name + "\n").encode())
        _fault("replace latest")
        os.replace(tmp, self.run_dir / LATEST)
        _fsync_dir(self.run_dir)

    def _prune(self, keep_also: Path) -> None:
        """Keep the newest `keep` complete checkpoints; remove the rest and every temporary."""
        kept = 0
        ordered = sorted(self._candidates(), key=lambda p: (p != keep_also, -(
            (read_manifest(p) or {}).get("serial", -1))))
        for p in ordered:
            if p == keep_also or (p.name.startswith(PREFIX) and kept < self.keep
                                  and read_manifest(p) is not None):
                kept += 1
                continue
            self._remove(p)
        for p in (self.run_dir / f"{LATEST}.tmp",):
            if p.exists():
                p.unlink()

    # ------------------------------------------------------------------ load
    def load(self, modules: nn.Module, replay: bool = False) -> Checkpoint:
        """Load the newest complete checkpoint's weights into modules and return it (state,
        replay arrays). Removes what interrupted commits left. One-line ValueError when there
        is no complete checkpoint or it does not fit `modules`."""
        from pushgrasp.weights import load_weights

        found = self.newest_complete()
        if found is None:
            raise self._missing()
        manifest, path = found
        path = self._settle(manifest, path)
        try:
            load_weights(modules, path / "weights.safetensors")
        except ValueError as err:
            raise ValueError(f"--resume: checkpoint {path.name}: {err}") from None
        state = _read_state(path)
        arrays = _read_replay(path) if replay else None
        self.serial = int(manifest["serial"])
        self._inherited = True
        self.last_step = int(manifest["step"])
        return Checkpoint(path, manifest, state, arrays)

    def _missing(self) -> ValueError:
        """The one-line error of a run folder without a complete checkpoint."""
        where = str(self.run_dir)
        seen = self._candidates()
        if seen:
            newest = max(seen, key=lambda p: (_step_of(p.name), p.name))
            return ValueError(f"--resume: no complete checkpoint in {where!r} "
                              f"(newest, {newest.name}: {verify(newest)})")
        old = [n for n in OLD_FORMAT if (self.run_dir / n).exists()]
        if old:
            return ValueError(f"--resume: {where!r} holds a checkpoint in the old format "
                              f"({', '.join(old)}; its optimizer state is a pickle, not read "
                              f"any more): start a fresh run")
        return ValueError(f"--resume: no checkpoint in {where!r}")

    def _settle(self, manifest: dict, path: Path) -> Path:
        """Remove what interrupted commits left (temporaries and anything newer than the
        chosen checkpoint), finish its rename and point LATEST at it; its final path."""
        for p in self._candidates():
            m = read_manifest(p)
            if p != path and (not p.name.startswith(PREFIX) or m is None
                              or m["serial"] > manifest["serial"]):
                self._remove(p)
        final = self.run_dir / f"{PREFIX}{manifest['step']:09d}"
        if path != final:  # complete, but killed before (or while) it was renamed
            if final.exists():
                self._remove(final)
            _fault("rename")
            os.rename(path, final)
            path = final
        latest = self.run_dir / LATEST
        if not latest.is_file() or latest.read_text().strip() != path.name:
            self._write_latest(path.name)
        return path


def _read_state(path: Path) -> dict:
    """The trainer state of checkpoint folder path (one-line ValueError if unreadable)."""
    from safetensors import SafetensorError
    from safetensors.torch import load as load_tensors

    try:
        skeleton = json.loads((path / "state.json").read_text())
        tensors = {}
        if (path / "state.safetensors").is_file():
            try:
                tensors = load_tensors((path / "state.safetensors").read_bytes())
            except SafetensorError as err:  # a pickle, a truncated file, ...
                raise ValueError(f"state.safetensors is not a valid safetensors file "
                                 f"({type(err).__name__})") from None
        state = decode_state(skeleton, tensors)
    except ValueError as err:
        raise ValueError(f"--resume: checkpoint {path.name}: state unreadable: "
                         f"{str(err).splitlines()[0]}") from None
    if not isinstance(state, dict):
        raise ValueError(  # noqa: TRY004 (a bad file, reported like the others)
            f"--resume: checkpoint {path.name}: state is not a mapping")
    return state


def _read_replay(path: Path) -> dict:
    """The replay arrays of checkpoint folder path (one-line ValueError if absent/unreadable)."""
    from safetensors import SafetensorError
    from safetensors.numpy import load_file as load_arrays

    if not (path / "replay.safetensors").is_file():
        raise ValueError(f"--resume: checkpoint {path.name} holds no replay buffer")
    try:
        return load_arrays(str(path / "replay.safetensors"))
    except (SafetensorError, OSError) as err:
        raise ValueError(f"--resume: checkpoint {path.name}: replay unreadable: "
                         f"{str(err).splitlines()[0]}") from None
