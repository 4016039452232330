"""Result files that are never half-written and always valid JSON.

* `check_file` / `check_dir`: refuse an output path before any work is done — a folder where
  a file is expected (or the reverse), a path under a file, or a folder that cannot be written
  — with a `ConfigError` naming the option (the CLI prints it as one line and exits 2).
* `write_json(path, obj)`: strict JSON (``allow_nan=False``). A NaN or ±inf is written as
  ``null``, and a dict that held one gets a ``"<key>_reason"`` entry beside it saying so (a
  mean over no episodes is NaN: JSON has no NaN, and Python's ``NaN`` token is not JSON).
  Written to a temporary file in the same folder and renamed into place (``os.replace``), so a
  reader sees the old file or the new one, never a part.
* `write_text(path, text)`: the same for text files (markdown, CSV).
* `atomic_dir(path)`: a context manager for multi-file outputs; it yields a temporary sibling
  folder to write into. On success its files appear in `path` (a rename of the whole folder
  when `path` does not exist yet; otherwise each file is renamed in); on failure the temporary
  folder, and any parent folders it created, are removed — nothing is left behind.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

from pushgrasp.config import ConfigError


# --------------------------------------------------------------------------- up-front checks
def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _check_parent(path: Path, flag: str, shown: str) -> None:
    """The nearest existing ancestor of `path` must be a folder this process can write."""
    parent = _nearest_existing(path.parent)
    if not parent.is_dir():
        raise ConfigError(f"{flag} {shown!r}: {str(parent)!r} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"{flag} {shown!r}: folder {str(parent)!r} is not writable")


def check_file(path, flag: str = "--out") -> str:
    """Return `path` after checking that a file can be written there; ConfigError if not."""
    shown = os.fspath(path)
    p = Path(os.path.abspath(shown))
    if not shown or shown.endswith(os.sep):
        raise ConfigError(f"{flag} {shown!r} must name a file")
    if p.is_dir():
        raise ConfigError(f"{flag} {shown!r} is a folder; give a file name")
    if p.exists() and not os.access(p, os.W_OK):
        raise ConfigError(f"{flag} {shown!r} exists and is not writable")
    _check_parent(p, flag, shown)
    return shown


def check_dir(path, flag: str = "--out") -> str:
    """Return `path` after checking that a folder can be made or written there."""
    shown = os.fspath(path)
    if not shown:
        raise ConfigError(f"{flag} must name a folder")
    p = Path(os.path.abspath(shown))
    if p.exists() and not p.is_dir():
        raise ConfigError(f"{flag} {shown!r} is a file; give a folder")
    if p.is_dir():
        if not os.access(p, os.W_OK | os.X_OK):
            raise ConfigError(f"{flag} {shown!r}: folder is not writable")
        return shown
    _check_parent(p, flag, shown)
    return shown


# --------------------------------------------------------------------------- strict JSON
def strict(obj):
    """A copy of `obj` that ``json.dump(..., allow_nan=False)`` accepts: numpy scalars and
    arrays become numbers and lists, tuples lists, NaN / ±inf ``None``; a dict value that held
    a non-finite number (or a list with some) gains ``"<key>_reason"`` next to it."""
    out, _ = _strict(obj)
    return out


def _reason(x: float) -> str:
    return "not a number (NaN: undefined here, e.g. a mean over no values)" if math.isnan(x) \
        else f"{'+' if x > 0 else '-'}infinity, which JSON cannot hold"


def _strict(obj):
    """(clean copy, reason or None if everything was finite)."""
    try:
        import numpy as np
    except ImportError:  # pragma: no cover
        np = None
    if np is not None:
        if isinstance(obj, np.ndarray):
            obj = obj.tolist()
        elif isinstance(obj, np.generic):
            obj = obj.item()
    if isinstance(obj, bool) or obj is None or isinstance(obj, (int, str)):
        return obj, None
    if isinstance(obj, float):
        return (obj, None) if math.isfinite(obj) else (None, _reason(obj))
    if isinstance(obj, dict):
        clean = {}
        for k, v in obj.items():
            key = k if isinstance(k, str) else str(k)
            cv, why = _strict(v)
            clean[key] = cv
            if why is not None and f"{key}_reason" not in obj:
                clean[f"{key}_reason"] = why
        return clean, None
    if isinstance(obj, (list, tuple)):
        items = [_strict(v) for v in obj]
        bad = [i for i, (_, why) in enumerate(items) if why is not None]
        why = None
        if bad:
            why = (f"{len(bad)} value(s) not finite (NaN or infinity), written as null")
        return [v for v, _ in items], why
    if isinstance(obj, os.PathLike):
        return os.fspath(obj), None
    raise TypeError(f"cannot write a {type(obj).__name__} as JSON")


def _make_parents(folder: Path) -> list[Path]:
    """mkdir -p; return the folders created, outermost first."""
    created = []
    p = folder
    while not p.exists():
        created.append(p)
        p = p.parent
    created.reverse()
    folder.mkdir(parents=True, exist_ok=True)
    return created


def _remove_empty(created: list[Path]) -> None:
    for p in reversed(created):
        try:
            p.rmdir()
        except OSError:
            break


def write_json(path, obj, indent: int = 1) -> str:
    """Write `obj` as strict JSON to `path` atomically (see the module docstring)."""
    clean = strict(obj)
    return _atomic_write(path, lambda f: json.dump(clean, f, indent=indent, allow_nan=False))


def write_text(path, text: str) -> str:
    """Write `text` to `path` atomically."""
    return _atomic_write(path, lambda f: f.write(text))


def _atomic_write(path, write) -> str:
    path = Path(os.path.abspath(os.fspath(path)))
    created = _make_parents(path.parent)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", newline="") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(tmp)
        _remove_empty(created)
        raise
    return str(path)


# --------------------------------------------------------------------------- folders
@contextlib.contextmanager
def atomic_dir(path, flag: str = "--out"):
    """Yield a temporary folder beside `path`; commit its files to `path` on success, remove
    it (and the parent folders made for it) on failure. `path` may already be a folder: files
    of the same name are replaced, others are left alone."""
    shown = check_dir(path, flag)
    target = Path(os.path.abspath(shown))
    created = _make_parents(target.parent)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent))
    except BaseException:
        _remove_empty(created)
        raise
    try:
        yield tmp
        os.chmod(tmp, 0o755)
        if not target.exists():
            os.replace(tmp, target)
        else:
            for entry in sorted(tmp.iterdir()):
                dst = target / entry.name
                if dst.is_dir() and not dst.is_symlink():
                    shutil.rmtree(dst)
                os.replace(entry, dst)
            tmp.rmdir()
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        _remove_empty(created)
        raise
