"""VTK XML writers: files parse back (xml.etree + base64/struct) to the exact arrays."""
from __future__ import annotations

import base64
import struct
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from granulab.io import PvdSeries, read_pvd, read_vtp, read_vtr, write_vtp, write_vtr

ALL_DTYPES = ["int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64",
              "float32", "float64"]
ENCODINGS = [("raw", "UInt64"), ("raw", "UInt32"), ("base64", "UInt64"), ("base64", "UInt32")]


def _particles(n=7, seed=3):
    rng = np.random.default_rng(seed)
    points = rng.uniform(-1, 1, (n, 3))
    data = {dt: (rng.integers(0, 100, n) if dt[0] in "iu" else rng.normal(size=n)).astype(dt)
            for dt in ALL_DTYPES}
    data["velocity"] = rng.normal(size=(n, 3))
    data["radius"] = rng.uniform(1e-4, 2e-4, n)
    data["big"] = np.array([np.iinfo(np.uint64).max, 0, 1, 2, 3, 4, 5][:n], dtype=np.uint64)
    data["flag"] = np.arange(n) % 2 == 0
    return points, data


@pytest.mark.parametrize("encoding,header_type", ENCODINGS)
def test_vtp_round_trip_bit_identical(tmp_path, encoding, header_type):
    points, data = _particles()
    path = write_vtp(tmp_path / "p.vtp", points, data, time=0.125, encoding=encoding,
                     header_type=header_type)
    back = read_vtp(path)
    assert back.points.dtype == np.float64
    assert np.array_equal(back.points.view(np.uint64), points.view(np.uint64))
    for name, a in data.items():
        got = back.point_data[name]
        expected = a.astype(np.uint8) if a.dtype == bool else a
        assert got.dtype == expected.dtype, name
        assert got.shape == expected.shape, name
        assert got.tobytes() == expected.tobytes(), name
    # convention: diameter = 2 radius is added (exact in binary floating point)
    assert np.array_equal(back.point_data["diameter"], 2 * data["radius"])
    assert back.time == 0.125


def test_vtp_empty_and_big_endian_input(tmp_path):
    path = write_vtp(tmp_path / "e.vtp", np.zeros((0, 3)), {"radius": np.zeros(0)})
    back = read_vtp(path)
    assert back.points.shape == (0, 3) and back.point_data["radius"].shape == (0,)
    big = np.arange(4, dtype=">f8")
    write_vtp(tmp_path / "b.vtp", np.zeros((4, 3), dtype=">f4"), {"x": big}, encoding="base64")
    back = read_vtp(tmp_path / "b.vtp")
    assert back.points.dtype == np.float32
    assert back.point_data["x"].tolist() == [0.0, 1.0, 2.0, 3.0]


def test_vtp_raw_layout_by_hand(tmp_path):
    """Decode the appended block with struct alone: <UInt64 nbytes><float64 ...>."""
    r = np.array([1.5, -2.25, 3.0e-300])
    path = write_vtp(tmp_path / "h.vtp", np.zeros((3, 3)), {"r": r}, add_diameter=False)
    raw = path.read_bytes()
    head, _, blob = raw.partition(b'<AppendedData encoding="raw">')
    root = ET.fromstring(head + b"</VTKFile>")
    assert root.get("header_type") == "UInt64" and root.get("byte_order") == "LittleEndian"
    piece = root.find("PolyData/Piece")
    assert piece.get("NumberOfPoints") == "3" and piece.get("NumberOfVerts") == "3"
    elem = piece.find("PointData/DataArray")
    assert (elem.get("Name"), elem.get("type"), elem.get("format")) == ("r", "Float64", "appended")
    data = blob[blob.index(b"_") + 1:]
    off = int(elem.get("offset"))
    (nbytes,) = struct.unpack("<Q", data[off:off + 8])
    assert nbytes == 24
    assert struct.unpack("<3d", data[off + 8:off + 32]) == (1.5, -2.25, 3.0e-300)
    # vertex cells: connectivity 0..n-1, offsets 1..n
    verts = {e.get("Name"): e for e in piece.findall("Verts/DataArray")}
    for name, expected in (("connectivity", (0, 1, 2)), ("offsets", (1, 2, 3))):
        o = int(verts[name].get("offset"))
        assert struct.unpack("<Q3q", data[o:o + 32]) == (24, *expected)


def test_vtp_base64_layout_by_hand(tmp_path):
    """Inline binary: base64(header) + base64(data), header = UInt32 byte count."""
    path = write_vtp(tmp_path / "b.vtp", np.zeros((2, 3)), {"n": np.array([7, -9], np.int32)},
                     encoding="base64", header_type="UInt32")
    root = ET.parse(path).getroot()  # valid XML
    elem = root.find("PolyData/Piece/PointData/DataArray")
    text = elem.text.strip()
    assert struct.unpack("<I", base64.b64decode(text[:8])) == (8,)
    assert struct.unpack("<2i", base64.b64decode(text[8:])) == (7, -9)


def test_vtr_round_trip_grid_order(tmp_path):
    nx, ny, nz = 4, 3, 2
    x = np.linspace(0, 0.4, nx + 1)
    y = np.array([0.0, 0.1, 0.25, 0.3])
    z = np.linspace(-0.1, 0.1, nz + 1)
    eps = np.arange(nx * ny * nz, dtype=np.float64).reshape(nx, ny, nz) / 7
    u = np.random.default_rng(0).normal(size=(nx, ny, nz, 3))
    ids = np.arange(nx * ny * nz, dtype=np.int32).reshape(nx, ny, nz)
    phi = np.random.default_rng(1).normal(size=(nx + 1, ny + 1, nz + 1)).astype(np.float32)
    for encoding in ("raw", "base64"):
        path = write_vtr(tmp_path / f"f_{encoding}.vtr", x, y, z,
                         cell_data={"eps_g": eps, "u": u, "id": ids}, point_data={"phi": phi},
                         time=2.5, encoding=encoding)
        back = read_vtr(path)
        assert back.x.tobytes() == x.tobytes() and back.y.tobytes() == y.tobytes()
        assert back.z.tobytes() == z.tobytes()
        assert back.cell_data["eps_g"].tobytes() == eps.tobytes()
        assert back.cell_data["u"].tobytes() == u.tobytes()
        assert back.cell_data["id"].dtype == np.int32
        assert np.array_equal(back.cell_data["id"], ids)
        assert back.point_data["phi"].tobytes() == phi.tobytes()
        assert back.time == 2.5
    # VTK order is x fastest: flat index of cell (i, j, k) is i + nx (j + ny k)
    raw = path.read_bytes()
    root = ET.fromstring(raw)
    assert root.find("RectilinearGrid").get("WholeExtent") == "0 4 0 3 0 2"
    elem = [e for e in root.iter("DataArray") if e.get("Name") == "id"][0]
    flat = np.frombuffer(base64.b64decode(elem.text.strip()[12:]), dtype="<i4")
    i, j, k = 3, 1, 1
    assert flat[i + nx * (j + ny * k)] == ids[i, j, k]


def test_vtr_flat_input_and_errors(tmp_path):
    x, y, z = np.arange(3.0), np.arange(2.0), np.arange(2.0)
    flat = np.arange(2.0)  # 2 x 1 x 1 cells, VTK order
    back = read_vtr(write_vtr(tmp_path / "g.vtr", x, y, z, cell_data={"a": flat}))
    assert back.cell_data["a"].shape == (2, 1, 1)
    assert back.cell_data["a"][:, 0, 0].tolist() == [0.0, 1.0]
    with pytest.raises(ValueError, match="strictly increasing"):
        write_vtr(tmp_path / "bad.vtr", [0.0, 0.0], y, z)
    with pytest.raises(ValueError, match=r"shape \(3, 1, 1\)"):
        write_vtr(tmp_path / "bad.vtr", x, y, z, cell_data={"a": np.zeros((3, 1, 1))})
    with pytest.raises(TypeError, match="complex128"):
        write_vtp(tmp_path / "bad.vtp", np.zeros((1, 3)), {"c": np.zeros(1, complex)})
    with pytest.raises(ValueError, match="encoding='zlib'"):
        write_vtp(tmp_path / "bad.vtp", np.zeros((1, 3)), encoding="zlib")
    with pytest.raises(ValueError, match=r"expected \(n, 3\)"):
        write_vtp(tmp_path / "bad.vtp", np.zeros((2, 2)))
    assert not (tmp_path / "bad.vtp").exists() and not (tmp_path / "bad.vtr").exists()


def test_pvd_lists_files_with_times(tmp_path):
    series = PvdSeries(tmp_path / "particles.pvd")
    (tmp_path / "particles").mkdir()
    for i, t in enumerate([0.0, 0.1, 0.2]):
        series.add(t, tmp_path / "particles" / f"p_{i:06d}.vtp")  # absolute -> relative
    root = ET.parse(tmp_path / "particles.pvd").getroot()
    sets = root.findall("Collection/DataSet")
    assert [(float(e.get("timestep")), e.get("file")) for e in sets] == [
        (0.0, "particles/p_000000.vtp"), (0.1, "particles/p_000001.vtp"),
        (0.2, "particles/p_000002.vtp")]


def test_pvd_restart_drops_later_entries(tmp_path):
    path = tmp_path / "fluid.pvd"
    series = PvdSeries(path)
    for i in range(5):
        series.add(0.1 * i, f"fluid/f_{i}.vtr")
    # resume from a checkpoint at t = 0.2: the entries at 0.3 and 0.4 go
    resumed = PvdSeries(path, "a", restart_time=0.1 * 2)
    assert resumed.times == [0.0, 0.1, 0.2]
    assert [e.file for e in read_pvd(path)] == ["fluid/f_0.vtr", "fluid/f_1.vtr", "fluid/f_2.vtr"]
    # the resumed run writes t = 0.2 again and goes on: no duplicate time
    resumed.add(0.2, "fluid/f_2b.vtr")
    resumed.add(0.3, "fluid/f_3b.vtr")
    entries = read_pvd(path)
    assert [(e.time, e.file) for e in entries] == [
        (0.0, "fluid/f_0.vtr"), (0.1, "fluid/f_1.vtr"), (0.2, "fluid/f_2b.vtr"),
        (0.3, "fluid/f_3b.vtr")]
    # a fresh series ("w") forgets the old entries
    assert PvdSeries(path, "w").times == [] and read_pvd(path) == []
