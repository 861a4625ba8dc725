"""Checkpoints: bit-identical round trip, keep-K, corrupt-newest fallback, RNG state."""
from __future__ import annotations

import json

import numpy as np
import pytest

from granulab.io import (
    CheckpointNotFoundError,
    list_checkpoints,
    load_latest_checkpoint,
    restore_rng,
    rng_state,
    save_checkpoint,
    set_rng_state,
)


def _state(seed=0, n=9):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 3))
    x[0, 0] = -0.0
    x[1, 1] = np.nextafter(0.0, 1.0)  # subnormal
    x[2, 2] = np.frombuffer(np.uint64(0x7FF8_0000_DEAD_BEEF).tobytes(), np.float64)[0]  # NaN payload
    return {"x": x, "omega": rng.normal(size=(n, 3)).astype(np.float32),
            "id": np.arange(n, dtype=np.int64) * (2 ** 40), "cell": rng.integers(0, 9, n).astype(np.int32),
            "wet": rng.random(n) > 0.5, "contacts": np.zeros((0, 2), np.int64)}


def test_round_trip_bit_identical(tmp_path):
    arrays = _state()
    rng = np.random.default_rng(123)
    rng.normal(size=10)
    t = 0.1 + 0.2  # 0.30000000000000004, must survive exactly
    meta = {"rng": rng_state(rng), "dt": np.float64(1e-6), "n_sub": np.int64(40), "note": "é"}
    path = save_checkpoint(tmp_path, 1200, t, arrays, meta)
    assert path == tmp_path / "checkpoints" / "ckpt_000000001200.npz"
    assert (tmp_path / "checkpoints" / "latest").read_text() == "ckpt_000000001200.npz\n"
    step, time, back, meta_back = load_latest_checkpoint(tmp_path)
    assert (step, time) == (1200, 0.30000000000000004)
    assert sorted(back) == sorted(arrays)
    for name, a in arrays.items():
        assert back[name].dtype == a.dtype and back[name].shape == a.shape, name
        assert back[name].tobytes() == a.tobytes(), name
    assert meta_back["dt"] == 1e-6 and meta_back["n_sub"] == 40 and meta_back["note"] == "é"
    # the restored generator continues the same stream
    restored = restore_rng(meta_back["rng"])
    assert restored.normal(size=5).tobytes() == rng.normal(size=5).tobytes()
    # the file is a plain npz
    with np.load(path) as npz:
        assert json.loads(npz["__meta__"].tobytes())["step"] == 1200


@pytest.mark.parametrize("name", ["MT19937", "PCG64", "PCG64DXSM", "Philox", "SFC64"])
def test_rng_state_exact_for_all_bit_generators(name):
    rng = np.random.Generator(getattr(np.random, name)(2024))
    rng.random(7)
    rng.integers(0, 10, 3, dtype=np.uint32)  # leaves a buffered 32-bit half in some
    state = json.loads(json.dumps(rng_state(rng)))  # through JSON, as in a checkpoint
    expected = rng.random(6)
    other = np.random.Generator(getattr(np.random, name)(1))
    set_rng_state(other, state)
    assert other.random(6).tobytes() == expected.tobytes()
    assert restore_rng(state).random(6).tobytes() == expected.tobytes()


def test_keeps_last_three_and_drops_abandoned_future(tmp_path):
    a = {"x": np.arange(3.0)}
    for step in (10, 20, 30, 40, 50):
        save_checkpoint(tmp_path, step, step * 1e-3, a)
    assert [s for s, _ in list_checkpoints(tmp_path)] == [30, 40, 50]
    # a run restarted from step 40 writes 45: the abandoned 50 goes
    save_checkpoint(tmp_path, 45, 0.045, a, keep=2)
    assert [s for s, _ in list_checkpoints(tmp_path)] == [40, 45]
    assert load_latest_checkpoint(tmp_path).step == 45
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == [
        "ckpt_000000000040.npz", "ckpt_000000000045.npz", "latest"]


@pytest.mark.parametrize("damage", ["truncate", "flip_byte", "empty"])
def test_corrupt_newest_falls_back_to_previous(tmp_path, damage):
    old, new = _state(1), _state(2)
    save_checkpoint(tmp_path, 100, 1.0, old, {"k": 1})
    newest = save_checkpoint(tmp_path, 200, 2.0, new, {"k": 2})
    raw = newest.read_bytes()
    if damage == "truncate":
        newest.write_bytes(raw[: len(raw) // 2])
    elif damage == "flip_byte":
        # flip one byte inside the stored "x" data (zip CRC-32 must catch it)
        start = raw.index(new["x"].tobytes()[:16])
        newest.write_bytes(raw[:start + 5] + bytes([raw[start + 5] ^ 0x40]) + raw[start + 6:])
    else:
        newest.write_bytes(b"")
    step, time, arrays, meta = load_latest_checkpoint(tmp_path)
    assert (step, time, meta) == (100, 1.0, {"k": 1})
    assert arrays["x"].tobytes() == old["x"].tobytes()


def test_pointer_missing_or_garbage_and_no_checkpoint(tmp_path):
    with pytest.raises(CheckpointNotFoundError, match="no ckpt_"):
        load_latest_checkpoint(tmp_path)
    save_checkpoint(tmp_path, 1, 0.5, {"x": np.ones(2)})
    save_checkpoint(tmp_path, 2, 1.5, {"x": np.ones(2)})
    (tmp_path / "checkpoints" / "latest").write_text("../../etc/passwd\n")
    assert load_latest_checkpoint(tmp_path).step == 2
    (tmp_path / "checkpoints" / "latest").unlink()
    assert load_latest_checkpoint(tmp_path).step == 2
    for _, p in list_checkpoints(tmp_path):
        p.write_bytes(b"PK\x03\x04junk")
    with pytest.raises(CheckpointNotFoundError, match="ckpt_000000000002.npz"):
        load_latest_checkpoint(tmp_path)


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="step=-1"):
        save_checkpoint(tmp_path, -1, 0.0, {})
    with pytest.raises(ValueError, match="keep=0"):
        save_checkpoint(tmp_path, 1, 0.0, {}, keep=0)
    with pytest.raises(ValueError, match="reserved"):
        save_checkpoint(tmp_path, 1, 0.0, {"__meta__": np.zeros(1)})
    with pytest.raises(TypeError, match="object"):
        save_checkpoint(tmp_path, 1, 0.0, {"o": np.array([None])})
    with pytest.raises(TypeError, match="set"):
        save_checkpoint(tmp_path, 1, 0.0, {}, {"bad": {1, 2}})
    assert list_checkpoints(tmp_path) == []
    assert not (tmp_path / "checkpoints").exists()
