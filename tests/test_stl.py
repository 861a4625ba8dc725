"""STL reader/writer: binary and ASCII round trips, numpy-stl interop, malformed files."""
import numpy as np
import pytest
from stl import Mode
from stl import mesh as npstl

from granulab.geometry import TriangleMesh, box_mesh
from granulab.io.stl import STLFormatError, _read_ascii_fast, read_stl, write_stl


def _tris(n=7, seed=1):
    # float32-representable values so a binary round trip is exact
    return np.random.default_rng(seed).uniform(-1, 1, (n, 3, 3)).astype(np.float32).astype(np.float64)


def test_binary_round_trip_exact(tmp_path):
    t = _tris()
    path = write_stl(tmp_path / "a.stl", t)
    assert path.stat().st_size == 84 + 50 * len(t)
    back = read_stl(path)
    assert back.dtype == np.float64 and back.shape == (7, 3, 3)
    np.testing.assert_array_equal(back, t)


def test_ascii_round_trip_exact(tmp_path):
    t = np.random.default_rng(2).uniform(-1e3, 1e3, (5, 3, 3))  # full float64: 17 digits written
    path = write_stl(tmp_path / "a.stl", t, ascii=True)
    assert path.read_text().startswith("solid")
    np.testing.assert_array_equal(read_stl(path), t)


@pytest.mark.parametrize("mode", [Mode.BINARY, Mode.ASCII])
def test_reads_files_written_by_numpy_stl(tmp_path, mode):
    t = _tris(11, seed=3)
    m = npstl.Mesh(np.zeros(len(t), dtype=npstl.Mesh.dtype))
    m.vectors[:] = t
    path = tmp_path / "np.stl"
    m.save(str(path), mode=mode)
    back = read_stl(path)
    # numpy-stl ASCII prints ~6-7 significant digits (%e): 1e-6 relative on O(1) values
    tol = 0 if mode == Mode.BINARY else 1e-6
    np.testing.assert_allclose(back, t, rtol=0, atol=tol)


def test_binary_with_solid_header_is_detected_by_size(tmp_path):
    t = _tris(3)
    path = write_stl(tmp_path / "b.stl", t)
    data = bytearray(path.read_bytes())
    data[:12] = b"solid trick "
    path.write_bytes(bytes(data))
    np.testing.assert_array_equal(read_stl(path), t)


def test_ascii_variants_case_whitespace_multiple_solids_empty(tmp_path):
    text = """SOLID part1
facet normal 0 0 1
 outer loop
  vertex 0 0 0
  vertex 1 0 0
  vertex 0 1 0
 endloop
endfacet
ENDSOLID part1
solid part2
  facet normal 0 0 0
    outer loop
      vertex 1e-3 2E-3 -3.5
      vertex 4 5 6
      vertex 7 8 +9
    endloop
  endfacet
endsolid part2
"""
    p = tmp_path / "v.stl"
    p.write_text(text.replace("\n", "\r\n"))
    assert _read_ascii_fast(p.read_bytes()) is not None  # the vectorised path handles it
    back = read_stl(p)
    np.testing.assert_array_equal(back, [[[0, 0, 0], [1, 0, 0], [0, 1, 0]],
                                         [[1e-3, 2e-3, -3.5], [4, 5, 6], [7, 8, 9]]])
    e = tmp_path / "empty.stl"
    e.write_text("solid nothing\nendsolid nothing\n")
    assert read_stl(e).shape == (0, 3, 3)


GOOD_FACET = "facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n"


@pytest.mark.parametrize("content, match", [
    ("solid x\n" + GOOD_FACET + GOOD_FACET.replace("vertex 0 1 0\n", "") + "endsolid x\n",
     r"facet 1 \(line 9\) is malformed"),
    ("solid x\n" + GOOD_FACET.replace("vertex 1 0 0", "vertex 1 0.0.0 0") + "endsolid x\n",
     "non-numeric"),
    ("solid x\n" + GOOD_FACET.replace("endloop\n", "") + "endsolid x\n", "facet 0 .* malformed"),
    ("solid x\n" + GOOD_FACET + "endfacet\nendsolid x\n", "1 'endfacet'|2 'endfacet'"),
    ("solid x\n" + GOOD_FACET.replace("vertex 0 0 0", "vertex 0 nan 0") + "endsolid x\n",
     "non-finite"),
    ("solid x\n" + GOOD_FACET, "does not end with 'endsolid'"),
    ("this is not an stl file at all, not even close to one. " * 3, "not an STL file"),
])
def test_malformed_ascii_names_file(tmp_path, content, match):
    p = tmp_path / "bad_file.stl"
    p.write_text(content)
    with pytest.raises(STLFormatError, match=match) as info:
        read_stl(p)
    assert "bad_file.stl" in str(info.value)
    assert isinstance(info.value, ValueError)


def test_truncated_binary_names_file(tmp_path):
    path = write_stl(tmp_path / "trunc.stl", _tris(4))
    path.write_bytes(path.read_bytes()[:-10])
    with pytest.raises(STLFormatError, match="trunc.stl.*84 \\+ 50 x count"):
        read_stl(path)


def test_mesh_from_stl_with_unit_scale(tmp_path):
    path = write_stl(tmp_path / "box_mm.stl", box_mesh([0, 0, 0], [100, 50, 20]).vertices)
    m = TriangleMesh.from_stl(path, scale=1e-3)
    assert len(m) == 12
    assert m.volume() == pytest.approx(0.1 * 0.05 * 0.02, rel=1e-6)  # float32 storage


def test_truncated_binary_with_solid_header_names_file(tmp_path):
    path = write_stl(tmp_path / "trunc2.stl", _tris(4))
    data = bytearray(path.read_bytes()[:-7])
    data[:6] = b"solid "
    path.write_bytes(bytes(data))
    with pytest.raises(STLFormatError, match="trunc2.stl: neither binary STL"):
        read_stl(path)
