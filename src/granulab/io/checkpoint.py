"""Checkpoints for exact restart: ``<results>/checkpoints/ckpt_<step:012d>.npz``.

A checkpoint is an uncompressed ``.npz`` (zip of ``.npy`` members, readable with
``np.load``) holding the state arrays bit for bit plus a ``__meta__`` member: UTF-8
JSON with the format tag, step, time (JSON floats round-trip exactly), the array
names and the caller's ``meta`` (e.g. the RNG state from :func:`rng_state`).

Write order, so that no crash loses the previous checkpoint:

1. the ``.npz`` is written to a temporary file, fsync-ed and renamed (atomic);
2. the ``latest`` pointer (one line: the file name) is replaced the same way;
3. only then are older checkpoints beyond the newest ``keep`` deleted.

:func:`load_latest_checkpoint` tries the file named by ``latest`` first, then the
others from the newest step down, and skips any file that fails to load: a truncated
zip, a CRC mismatch (zip stores a CRC-32 per member, checked on every read), bad JSON,
or a step that does not match the file name.
"""
from __future__ import annotations

import json
import logging
import math
import os
import re
import zipfile
from pathlib import Path
from typing import Any, Mapping, NamedTuple

import numpy as np

from ._host import check_name, to_host
from .atomic import atomic_write, atomic_write_text, remove_stale_temp_files

logger = logging.getLogger(__name__)

__all__ = [
    "CHECKPOINT_DIR_NAME", "Checkpoint", "CheckpointNotFoundError", "checkpoint_dir",
    "list_checkpoints", "load_checkpoint", "load_latest_checkpoint", "restore_rng",
    "rng_state", "save_checkpoint", "set_rng_state",
]

CHECKPOINT_DIR_NAME = "checkpoints"
LATEST_POINTER_NAME = "latest"
FORMAT_TAG = "granulab-checkpoint"
FORMAT_VERSION = 1
_META_MEMBER = "__meta__"
_FILE_PATTERN = re.compile(r"^ckpt_(\d{12,})\.npz$")


class Checkpoint(NamedTuple):
    """A loaded checkpoint: step, time [s], state arrays, caller's metadata."""
    step: int
    time: float
    arrays: dict[str, np.ndarray]
    meta: dict[str, Any]


class CheckpointNotFoundError(FileNotFoundError):
    """No readable checkpoint in the directory (the message lists what was tried)."""


def checkpoint_dir(results_dir: str | os.PathLike) -> Path:
    """``<results_dir>/checkpoints``."""
    return Path(results_dir) / CHECKPOINT_DIR_NAME


def checkpoint_file_name(step: int) -> str:
    return f"ckpt_{step:012d}.npz"


def list_checkpoints(results_dir: str | os.PathLike) -> list[tuple[int, Path]]:
    """(step, path) of every checkpoint file in ``<results_dir>/checkpoints``, by step."""
    directory = checkpoint_dir(results_dir)
    if not directory.is_dir():
        return []
    found = []
    for p in directory.iterdir():
        match = _FILE_PATTERN.match(p.name)
        if match and p.is_file():
            found.append((int(match.group(1)), p))
    return sorted(found)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    raise TypeError(f"checkpoint meta: value of type {type(obj).__name__} is not JSON-serialisable")


def save_checkpoint(results_dir: str | os.PathLike, step: int, time: float,
                    arrays: Mapping[str, Any], meta: Mapping[str, Any] | None = None, *,
                    keep: int = 3) -> Path:
    """Write checkpoint ``step`` atomically and return its path.

    Parameters
    ----------
    results_dir : the run's results directory (``checkpoints/`` is created in it).
    step : step counter (integer >= 0), part of the file name.
    time : simulation time [s].
    arrays : name -> array (any numeric/bool dtype; NumPy, CuPy or numba device array).
        Stored bit for bit. Names must not contain '/' or start with '__'.
    meta : JSON-serialisable dict (NumPy scalars/arrays are converted to numbers/lists),
        e.g. ``{"rng": rng_state(rng), "dt": dt}``.
    keep : how many checkpoints to keep (>= 1); older ones are deleted after the
        new one and the ``latest`` pointer are safely on disk. Checkpoints with a
        *later* step than ``step`` (left by an abandoned run that was restarted from an
        earlier point) are deleted too.
    """
    if isinstance(step, bool) or not isinstance(step, (int, np.integer)) or step < 0:
        raise ValueError(f"save_checkpoint: step={step!r} must be an integer >= 0")
    step = int(step)
    time = float(time)
    if not math.isfinite(time):
        raise ValueError(f"save_checkpoint: time={time!r} must be finite")
    if isinstance(keep, bool) or not isinstance(keep, int) or keep < 1:
        raise ValueError(f"save_checkpoint: keep={keep!r} must be an integer >= 1")
    host = {}
    for name, a in arrays.items():
        check_name("checkpoint array", name)
        if name.startswith("__"):
            raise ValueError(f"checkpoint array name {name!r} is reserved (starts with '__')")
        a = np.asarray(to_host(a))
        if a.dtype.hasobject:
            raise TypeError(f"checkpoint array {name!r} has dtype {a.dtype}; object arrays "
                            "cannot be stored exactly")
        host[name] = a
    record = {"format": FORMAT_TAG, "version": FORMAT_VERSION, "step": step, "time": time,
              "arrays": list(host), "meta": dict(meta or {})}
    meta_bytes = json.dumps(record, default=_json_default).encode("utf-8")

    directory = checkpoint_dir(results_dir)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / checkpoint_file_name(step)
    with atomic_write(path, "wb") as f:
        with zipfile.ZipFile(f, mode="w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
            for name, a in [(_META_MEMBER, np.frombuffer(meta_bytes, dtype=np.uint8)), *host.items()]:
                with zf.open(name + ".npy", mode="w", force_zip64=True) as member:
                    np.lib.format.write_array(member, a, allow_pickle=False)
    atomic_write_text(directory / LATEST_POINTER_NAME, path.name + "\n")
    _prune(directory, results_dir, step, keep)
    logger.info("checkpoint step %d t=%r written to %s", step, time, path)
    return path


def _prune(directory: Path, results_dir: str | os.PathLike, step: int, keep: int) -> None:
    existing = list_checkpoints(results_dir)
    stale_future = [p for s, p in existing if s > step]
    older = [p for s, p in existing if s <= step]
    for p in stale_future + older[:-keep]:
        try:
            p.unlink()
        except FileNotFoundError:
            pass
    remove_stale_temp_files(directory, "ckpt_")
    remove_stale_temp_files(directory, LATEST_POINTER_NAME)


def load_checkpoint(path: str | os.PathLike) -> Checkpoint:
    """Load and verify one checkpoint file; raises ValueError (or OSError) if damaged."""
    path = Path(path)
    match = _FILE_PATTERN.match(path.name)
    try:
        with np.load(path, allow_pickle=False) as npz:
            members = set(npz.files)
            if _META_MEMBER not in members:
                raise ValueError("no __meta__ member")
            record = json.loads(npz[_META_MEMBER].tobytes().decode("utf-8"))
            if record.get("format") != FORMAT_TAG or record.get("version") != FORMAT_VERSION:
                raise ValueError(f"unknown format {record.get('format')!r} "
                                 f"version {record.get('version')!r}")
            names = list(record["arrays"])
            if set(names) != members - {_META_MEMBER}:
                raise ValueError(f"arrays {sorted(members - {_META_MEMBER})} do not match the "
                                 f"recorded names {sorted(names)}")
            arrays = {name: npz[name] for name in names}  # full read: zip CRC is checked
    except (zipfile.BadZipFile, EOFError, KeyError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"checkpoint {path} is damaged: {type(exc).__name__}: {exc}") from exc
    step = int(record["step"])
    if match and int(match.group(1)) != step:
        raise ValueError(f"checkpoint {path}: recorded step {step} does not match the file name")
    return Checkpoint(step, float(record["time"]), arrays, record.get("meta", {}))


def _pointer_target(directory: Path) -> Path | None:
    try:
        name = (directory / LATEST_POINTER_NAME).read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError):
        return None
    if not _FILE_PATTERN.match(name):
        return None
    return directory / name


def load_latest_checkpoint(results_dir: str | os.PathLike) -> Checkpoint:
    """Newest readable checkpoint of ``<results_dir>/checkpoints``.

    Tries the ``latest`` pointer's file, then the remaining files from the highest step
    down; damaged files are skipped with a warning. Raises
    :class:`CheckpointNotFoundError` if none can be read.
    """
    directory = checkpoint_dir(results_dir)
    candidates = [p for _, p in reversed(list_checkpoints(results_dir))]
    pointed = _pointer_target(directory)
    if pointed is not None and pointed in candidates:
        candidates.remove(pointed)
        candidates.insert(0, pointed)
    failures = []
    for p in candidates:
        try:
            ckpt = load_checkpoint(p)
        except (ValueError, OSError) as exc:
            logger.warning("skipping unreadable checkpoint %s: %s", p, exc)
            failures.append(f"{p.name}: {exc}")
            continue
        if failures:
            logger.warning("restarting from older checkpoint %s", p)
        return ckpt
    detail = "; ".join(failures) if failures else "no ckpt_*.npz files"
    raise CheckpointNotFoundError(f"no readable checkpoint in {directory} ({detail})")


# ----------------------------------------------------------------------------- RNG state
def _bit_generator(rng: Any) -> np.random.BitGenerator:
    if isinstance(rng, np.random.Generator):
        return rng.bit_generator
    if isinstance(rng, np.random.BitGenerator):
        return rng
    raise TypeError(f"expected numpy.random.Generator or BitGenerator, got {type(rng).__name__}")


def _to_json(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _to_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_to_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _from_json(value: Any, template: Any) -> Any:
    """Restore ndarray leaves (and their dtypes) following a fresh state's structure."""
    if isinstance(template, dict):
        return {k: _from_json(v, template.get(k)) for k, v in value.items()}
    if isinstance(template, np.ndarray):
        return np.asarray(value, dtype=template.dtype)
    return value


def rng_state(rng: Any) -> dict[str, Any]:
    """JSON-ready copy of ``rng.bit_generator.state`` (arrays -> lists of ints)."""
    return _to_json(_bit_generator(rng).state)


def set_rng_state(rng: Any, state: Mapping[str, Any]) -> None:
    """Set a Generator/BitGenerator to a state from :func:`rng_state` (exact)."""
    bg = _bit_generator(rng)
    if state.get("bit_generator") != type(bg).__name__:
        raise ValueError(f"RNG state is for {state.get('bit_generator')!r}, the generator is "
                         f"{type(bg).__name__!r}")
    bg.state = _from_json(dict(state), bg.state)


def restore_rng(state: Mapping[str, Any]) -> np.random.Generator:
    """New ``np.random.Generator`` in exactly the state saved by :func:`rng_state`."""
    name = state.get("bit_generator")
    allowed = ("MT19937", "PCG64", "PCG64DXSM", "Philox", "SFC64")
    if name not in allowed:
        raise ValueError(f"RNG state bit_generator={name!r} is not supported; use one of {allowed}")
    bg = getattr(np.random, name)()
    set_rng_state(bg, state)
    return np.random.Generator(bg)
