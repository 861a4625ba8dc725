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
import re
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


_NUM = rb"(\S+)"
_WS = rb"\s+"
_FACET_RE = re.compile(
    rb"facet\s+normal\s+\S+\s+\S+\s+\S+\s+outer\s+loop"
    + (_WS + rb"vertex" + (_WS + _NUM) * 3) * 3
    + rb"\s+endloop\s+endfacet(?=\s|$)",
    re.IGNORECASE,
)
_FACET_START_RE = re.compile(rb"(?<![a-z])facet\s+normal\s", re.IGNORECASE)


_KEYWORDS = {0: b"facet", 1: b"normal", 5: b"outer", 6: b"loop", 7: b"vertex", 11: b"vertex",
             15: b"vertex", 19: b"endloop", 20: b"endfacet"}
_COORD_COLUMNS = [8, 9, 10, 12, 13, 14, 16, 17, 18]
_CHUNK_BYTES = 1 << 23


def _without_solid_lines(lower: bytes) -> bytes | None:
    """``lower`` without its 'solid name' / 'endsolid name' lines (None if 'solid' occurs
    elsewhere)."""
    pieces = []
    pos = 0
    while True:
        k = lower.find(b"solid", pos)
        if k < 0:
            break
        line_start = lower.rfind(b"\n", 0, k) + 1
        line_end = lower.find(b"\n", k)
        line_end = len(lower) if line_end < 0 else line_end
        if lower[line_start:k].strip() not in (b"", b"end") or line_start < pos:
            return None
        pieces.append(lower[pos:line_start])
        pos = line_end
    pieces.append(lower[pos:])
    return b" ".join(pieces)


def _read_ascii_fast(data: bytes) -> np.ndarray | None:
    """Vectorised parse of a well-formed ASCII STL (21 tokens per facet), in chunks of
    ~8 MB; None when anything does not fit (the checking parser then names the problem)."""
    lower = _without_solid_lines(data.lower())
    if lower is None:
        return None
    parts = []
    pos = 0
    while pos < len(lower):
        end = lower.find(b"endfacet", pos + _CHUNK_BYTES)
        end = len(lower) if end < 0 else end + len(b"endfacet")
        toks = np.array(lower[pos:end].split())
        pos = end
        if toks.size == 0:
            continue
        if toks.size % 21:
            return None
        t = toks.reshape(-1, 21)
        if not all(np.all(t[:, c] == kw) for c, kw in _KEYWORDS.items()):
            return None
        try:
            parts.append(t[:, _COORD_COLUMNS].astype(np.float64))
        except ValueError:
            return None
    if not parts:
        return np.zeros((0, 3, 3))
    return np.concatenate(parts).reshape(-1, 3, 3)


def _read_ascii(data: bytes, path: Path) -> np.ndarray:
    """Parse ASCII STL: the vectorised reader, else facet by facet with precise errors."""
    if data.isascii() and b"endsolid" in data[-4096:].lower():
        fast = _read_ascii_fast(data)
        if fast is not None:
            return fast
    if not data.isascii():
        bad = next(k for k, b in enumerate(data) if b > 127)
        raise STLFormatError(
            f"{path}: neither binary STL (size {len(data)} bytes is not 84 + 50 x count) "
            f"nor ASCII STL (non-ASCII byte at offset {bad})")
    starts = [m.start() for m in _FACET_START_RE.finditer(data)]
    n = len(starts)
    out = np.empty((n, 9), dtype=np.float64)
    k = 0
    for m in _FACET_RE.finditer(data):
        if k >= n or m.start() != starts[k]:
            break
        try:
            out[k] = [float(g) for g in m.groups()]
        except ValueError:
            line = data.count(b"\n", 0, m.start()) + 1
            raise STLFormatError(f"{path}: ASCII STL facet {k} (line {line}) has a non-numeric "
                                 f"vertex coordinate in {m.group(0).split()[6:]!r}") from None
        k += 1
    if k != n:
        line = data.count(b"\n", 0, starts[k]) + 1
        raise STLFormatError(f"{path}: ASCII STL facet {k} (line {line}) is malformed; expected "
                             "'facet normal nx ny nz / outer loop / 3 x vertex x y z / endloop / "
                             "endfacet'")
    lower = data.lower()
    n_end = lower.count(b"endfacet")
    if n_end != n:
        raise STLFormatError(f"{path}: ASCII STL has {n} 'facet normal' but {n_end} 'endfacet' keywords")
    if b"endsolid" not in lower[-4096:]:
        raise STLFormatError(f"{path}: ASCII STL does not end with 'endsolid' (truncated?)")
    return out.reshape(n, 3, 3)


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
