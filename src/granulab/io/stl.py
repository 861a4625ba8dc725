"""STL reader and writer (binary and ASCII), written with NumPy only.

Binary STL: an 80-byte header, a little-endian uint32 triangle count T, then T records
of 50 bytes (normal 3 x float32, vertices 9 x float32, uint16 attribute).  ASCII STL:
``solid name / facet normal nx ny nz / outer loop / vertex x y z (x3) / endloop /
endfacet ... endsolid``.  A binary file may also begin with the bytes ``solid``, so the
format is decided by content: a file whose size is exactly 84 + 50 T is binary;
otherwise it must parse as ASCII.  Stored normals are ignored (recomputed from the
vertex order where needed).  Coordinates are returned as stored (apply
:meth:`granulab.geometry.TriangleMesh.scaled` for mm -> m).
"""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

_HEADER_BYTES = 80
_RECORD_DTYPE = np.dtype([("normal", "<f4", (3,)), ("vertices", "<f4", (9,)), ("attr", "<u2")])
assert _RECORD_DTYPE.itemsize == 50


class STLFormatError(ValueError):
    """A malformed STL file (the message names the file and what is wrong)."""


def _read_binary(data: bytes, path: Path) -> np.ndarray:
    count = int(np.frombuffer(data, dtype="<u4", count=1, offset=_HEADER_BYTES)[0])
    records = np.frombuffer(data, dtype=_RECORD_DTYPE, count=count, offset=_HEADER_BYTES + 4)
    return records["vertices"].astype(np.float64).reshape(count, 3, 3)


def _read_ascii(data: bytes, path: Path) -> np.ndarray:
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError as exc:
        raise STLFormatError(
            f"{path}: neither binary STL (size {len(data)} bytes is not 84 + 50 x count) "
            f"nor ASCII STL (non-ASCII byte at offset {exc.start})") from None
    tokens = np.array(text.split())
    if tokens.size == 0 or tokens[0].lower() != "solid":
        raise STLFormatError(f"{path}: ASCII STL must start with 'solid' "
                             f"(and a binary STL of {len(data)} bytes has the wrong size)")
    lower = np.char.lower(tokens)
    facet_at = np.flatnonzero(lower == "facet")
    vertex_at = np.flatnonzero(lower == "vertex")
    n_end = int(np.count_nonzero(lower == "endfacet"))
    n_loop = int(np.count_nonzero(lower == "outer"))
    n_endloop = int(np.count_nonzero(lower == "endloop"))
    n = facet_at.size
    if not (n_end == n and n_loop == n and n_endloop == n):
        raise STLFormatError(f"{path}: ASCII STL has {n} 'facet', {n_loop} 'outer loop', "
                             f"{n_endloop} 'endloop' and {n_end} 'endfacet' keywords; "
                             "each facet needs one of each")
    # exactly three vertices between consecutive 'facet' keywords
    per_facet = np.diff(np.searchsorted(vertex_at, np.append(facet_at, tokens.size)))
    bad = np.flatnonzero(per_facet != 3)
    if bad.size:
        raise STLFormatError(f"{path}: ASCII STL facet {int(bad[0])} has {int(per_facet[bad[0]])} "
                             "vertices; a facet needs exactly 3")
    if n and vertex_at[-1] + 3 >= tokens.size:
        raise STLFormatError(f"{path}: ASCII STL ends inside a vertex line")
    coord_tokens = tokens[vertex_at[:, None] + np.arange(1, 4)[None, :]]
    try:
        coords = coord_tokens.astype(np.float64)
    except ValueError:
        for k, row in enumerate(coord_tokens):
            try:
                row.astype(np.float64)
            except ValueError:
                raise STLFormatError(f"{path}: ASCII STL vertex {k} (facet {k // 3}) has "
                                     f"non-numeric coordinates {' '.join(row)!r}") from None
        raise  # pragma: no cover
    return coords.reshape(n, 3, 3)


def read_stl(path) -> np.ndarray:
    """Triangles of an STL file (binary or ASCII) as ``(T, 3, 3)`` float64 [file units].

    Raises :class:`STLFormatError` naming the file when it is neither valid binary nor
    valid ASCII STL, or when a coordinate is not finite.
    """
    path = Path(path)
    data = path.read_bytes()
    is_binary = False
    if len(data) >= _HEADER_BYTES + 4:
        count = int(np.frombuffer(data, dtype="<u4", count=1, offset=_HEADER_BYTES)[0])
        is_binary = len(data) == _HEADER_BYTES + 4 + 50 * count
    if is_binary:
        tris = _read_binary(data, path)
    elif data.lstrip()[:5].lower() == b"solid":
        tris = _read_ascii(data, path)
    else:
        raise STLFormatError(
            f"{path}: not an STL file: {len(data)} bytes is not the binary size 84 + 50 x count "
            "(truncated or padded?) and the text does not start with 'solid'")
    if not np.all(np.isfinite(tris)):
        k = int(np.flatnonzero(~np.isfinite(tris).all(axis=(1, 2)))[0])
        raise STLFormatError(f"{path}: triangle {k} has a non-finite coordinate")
    log.debug("read %d triangles from %s (%s)", tris.shape[0], path, "binary" if is_binary else "ascii")
    return tris


def _facet_normals(tris: np.ndarray) -> np.ndarray:
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)


def write_stl(path, triangles, *, ascii: bool = False, name: str = "granulab") -> Path:
    """Write ``triangles (T, 3, 3)`` [m or any unit] as binary (default) or ASCII STL."""
    tris = np.asarray(triangles, dtype=np.float64)
    if tris.ndim != 3 or tris.shape[1:] != (3, 3):
        raise ValueError(f"write_stl: triangles must have shape (T, 3, 3), got {tris.shape}")
    path = Path(path)
    normals = _facet_normals(tris)
    if ascii:
        lines = [f"solid {name}"]
        for n, t in zip(normals, tris):
            lines.append(f"  facet normal {n[0]:.9e} {n[1]:.9e} {n[2]:.9e}")
            lines.append("    outer loop")
            for v in t:
                lines.append(f"      vertex {v[0]:.17e} {v[1]:.17e} {v[2]:.17e}")
            lines.append("    endloop")
            lines.append("  endfacet")
        lines.append(f"endsolid {name}\n")
        path.write_text("\n".join(lines), encoding="ascii")
    else:
        rec = np.zeros(tris.shape[0], dtype=_RECORD_DTYPE)
        rec["normal"] = normals
        rec["vertices"] = tris.reshape(-1, 9)
        header = f"binary STL written by granulab: {name}".encode()[:_HEADER_BYTES]
        with open(path, "wb") as fh:
            fh.write(header.ljust(_HEADER_BYTES, b" "))
            fh.write(np.uint32(tris.shape[0]).astype("<u4").tobytes())
            fh.write(rec.tobytes())
    return path
