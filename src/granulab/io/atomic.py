"""Atomic file writes: a reader sees either the old file or the complete new one.

The data go to a temporary file in the *same directory* as the target (so the final
``os.replace`` is a rename within one file system, which POSIX and Windows make
atomic), are flushed and ``fsync``-ed, and only then renamed over the target. The
directory is ``fsync``-ed afterwards (POSIX) so the rename itself survives a power cut.
If the writer raises -- including ``KeyboardInterrupt`` (Ctrl-C) -- the temporary file
is removed and the target is left untouched.
"""
from __future__ import annotations

import contextlib
import logging
import os
import secrets
from pathlib import Path
from typing import IO, Iterator

logger = logging.getLogger(__name__)

__all__ = ["atomic_write", "atomic_write_bytes", "atomic_write_text", "fsync_directory",
           "remove_stale_temp_files",
           "TEMP_SUFFIX"]

#: Suffix of the temporary files; a crash can leave such a file behind, never a
#: half-written target. ``remove_stale_temp_files`` cleans them up.
TEMP_SUFFIX = ".tmp"

_WRITE_MODES = ("w", "wt", "wb")


def fsync_directory(directory: str | os.PathLike) -> None:
    """Make a rename/creation in ``directory`` durable (POSIX; no-op where unsupported)."""
    if os.name != "posix":
        return
    try:
        fd = os.open(os.fspath(directory), os.O_RDONLY)
    except OSError:  # pragma: no cover - exotic file systems
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover - some file systems refuse fsync on dirs
        pass
    finally:
        os.close(fd)


def _temp_name(target: Path) -> Path:
    return target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}{TEMP_SUFFIX}")


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "wb", *, encoding: str | None = "utf-8",
                 newline: str | None = None, fsync: bool = True) -> Iterator[IO]:
    """Context manager yielding a file object whose contents replace ``path`` atomically.

    Parameters
    ----------
    path : target file; its directory must exist.
    mode : ``"wb"`` (bytes) or ``"w"``/``"wt"`` (text).
    encoding, newline : text mode only (default UTF-8, platform newlines untouched).
    fsync : flush data to disk before the rename (default True; turn off only for
        scratch files where durability does not matter).

    On normal exit the complete file is renamed over ``path``. On any exception the
    temporary file is deleted, ``path`` keeps its previous contents (or stays absent),
    and the exception propagates.
    """
    if mode not in _WRITE_MODES:
        raise ValueError(f"atomic_write: mode={mode!r} is not allowed; use one of {_WRITE_MODES}")
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    if not directory.is_dir():
        raise FileNotFoundError(f"atomic_write: directory {str(directory)!r} of path {str(target)!r} "
                                "does not exist")
    tmp = _temp_name(target)
    # os.open with 0o666 honours the umask, like a plain open(); mkstemp would force 0o600.
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    try:
        if "b" in mode:
            fobj = os.fdopen(fd, "wb")
        else:
            fobj = os.fdopen(fd, "w", encoding=encoding, newline=newline)
    except BaseException:
        os.close(fd)
        _remove_quietly(tmp)
        raise
    try:
        with fobj:
            yield fobj
            fobj.flush()
            if fsync:
                os.fsync(fobj.fileno())
        os.replace(tmp, target)
    except BaseException:
        _remove_quietly(tmp)
        raise
    if fsync:
        fsync_directory(directory)


def _remove_quietly(path: Path) -> None:
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass
    except OSError as exc:  # pragma: no cover - permissions etc.
        logger.warning("could not remove temporary file %s: %s", path, exc)


def atomic_write_bytes(path: str | os.PathLike, data: bytes | bytearray | memoryview, *,
                       fsync: bool = True) -> Path:
    """Atomically replace ``path`` with ``data``; returns the path."""
    with atomic_write(path, "wb", fsync=fsync) as f:
        f.write(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str, *, encoding: str = "utf-8",
                      fsync: bool = True) -> Path:
    """Atomically replace ``path`` with ``text`` (UTF-8 by default, newlines as given)."""
    with atomic_write(path, "w", encoding=encoding, newline="", fsync=fsync) as f:
        f.write(text)
    return Path(path)


def remove_stale_temp_files(directory: str | os.PathLike, target_prefix: str = "") -> list[Path]:
    """Delete temporary files left in ``directory`` by writers killed mid-write.

    Only names of the form ``.<target_prefix>*.tmp`` made by :func:`atomic_write` are
    touched. Call it only where no other process is writing into ``directory``.
    Returns the removed paths.
    """
    removed = []
    for p in Path(directory).glob(f".{target_prefix}*{TEMP_SUFFIX}"):
        if p.is_file():
            _remove_quietly(p)
            removed.append(p)
    return removed
