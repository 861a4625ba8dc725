"""Atomic writes: the target is either the old file or the complete new one."""
from __future__ import annotations

import os

import pytest

from granulab.io import atomic_write, atomic_write_bytes, atomic_write_text, remove_stale_temp_files


def _leftovers(directory):
    return sorted(p.name for p in directory.iterdir() if p.name.endswith(".tmp"))


def test_atomic_write_replaces_content(tmp_path):
    target = tmp_path / "a.bin"
    atomic_write_bytes(target, b"old")
    atomic_write_bytes(target, b"\x00new\xff")
    assert target.read_bytes() == b"\x00new\xff"
    assert _leftovers(tmp_path) == []


def test_atomic_write_text_keeps_newlines_exactly(tmp_path):
    target = tmp_path / "t.toml"
    text = "a = 1\r\nb = 'é'\n"
    atomic_write_text(target, text)
    assert target.read_bytes() == text.encode("utf-8")


@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_writer_raising_mid_way_leaves_old_file(tmp_path, error):
    target = tmp_path / "state.bin"
    atomic_write_bytes(target, b"good data")
    with pytest.raises(error):
        with atomic_write(target, "wb") as f:
            f.write(b"partial new d")
            f.flush()
            raise error("writer died")
    assert target.read_bytes() == b"good data"
    assert _leftovers(tmp_path) == []


def test_writer_raising_leaves_no_target_when_absent(tmp_path):
    target = tmp_path / "new.txt"
    with pytest.raises(ValueError):
        with atomic_write(target, "w") as f:
            f.write("x")
            raise ValueError("boom")
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []


def test_new_file_respects_umask(tmp_path):
    old = os.umask(0o022)
    try:
        target = atomic_write_bytes(tmp_path / "perm.bin", b"1")
    finally:
        os.umask(old)
    if os.name == "posix":
        assert (target.stat().st_mode & 0o777) == 0o644


def test_bad_mode_and_missing_directory(tmp_path):
    with pytest.raises(ValueError, match="mode='ab'"):
        with atomic_write(tmp_path / "x", "ab"):
            pass
    with pytest.raises(FileNotFoundError, match="does not exist"):
        atomic_write_bytes(tmp_path / "no" / "x", b"")


def test_remove_stale_temp_files(tmp_path):
    (tmp_path / ".ckpt_1.npz.123.abcd.tmp").write_bytes(b"junk")
    (tmp_path / "keep.tmp").write_bytes(b"not ours")
    removed = remove_stale_temp_files(tmp_path, "ckpt_")
    assert [p.name for p in removed] == [".ckpt_1.npz.123.abcd.tmp"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.tmp"]
