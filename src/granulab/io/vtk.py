"""VTK XML writers and readers (PolyData ``.vtp``, RectilinearGrid ``.vtr``, ``.pvd``).

Written directly, without the ``vtk`` package, following the VTK XML file format
("VTK File Formats", VTK User's Guide; Kitware wiki "VTK XML Formats"):

* ``byte_order="LittleEndian"``; every array is converted to little-endian.
* Binary blocks are ``<header><data>`` where the header is one unsigned integer
  (``header_type`` ``UInt64`` by default, or ``UInt32``) holding the byte count of the
  data that follow. No compression.
* ``encoding="raw"`` (default): blocks go into one ``<AppendedData encoding="raw">``
  section after a literal ``_``; each ``DataArray`` carries ``format="appended"`` and
  ``offset`` = byte position of its header counted from the byte after ``_``.
  Compact and fast, but the file is not well-formed XML.
* ``encoding="base64"``: inline ``format="binary"`` arrays; the header and the data are
  base64-encoded *separately* and concatenated, which is what VTK's reader expects for
  uncompressed inline data. The file is valid XML.

Data types: int8..int64, uint8..uint64, float32, float64 map to VTK ``Int8`` ...
``Float64``; bool is written as ``UInt8`` and float16 as ``Float32`` (both exact).

Particles (``write_vtp``) are points with one vertex cell each, so ParaView shows them
directly. Convention: give the particle radius as point array ``radius`` [m]; the
writer then also adds ``diameter`` = 2 * radius [m] and marks it as the active scalar,
so a ``Glyph`` filter with a unit-diameter sphere (ParaView's default sphere has radius
0.5) and "Scale Array = diameter", or the "Point Gaussian" representation with
"Scale Array = radius", draws the particles at their true size.

The readers (``read_vtp``, ``read_vtr``, ``read_pvd``) read what these writers write
(and inline ASCII/binary arrays from other writers); they serve the tests and
``granulab analyze``.
"""
from __future__ import annotations

import base64
import logging
import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, NamedTuple
from xml.sax.saxutils import quoteattr

import numpy as np

from ._host import check_name, to_host
from .atomic import atomic_write

logger = logging.getLogger(__name__)

__all__ = [
    "PvdEntry", "PvdSeries", "VtpData", "VtrData", "read_pvd", "read_vtp", "read_vtr",
    "write_vtp", "write_vtr", "ENCODINGS", "HEADER_TYPES", "VtkFormatError",
]

ENCODINGS = ("raw", "base64")
HEADER_TYPES = {"UInt32": np.dtype("<u4"), "UInt64": np.dtype("<u8")}

_VTK_NAME_OF_DTYPE = {
    np.dtype("int8"): "Int8", np.dtype("uint8"): "UInt8",
    np.dtype("int16"): "Int16", np.dtype("uint16"): "UInt16",
    np.dtype("int32"): "Int32", np.dtype("uint32"): "UInt32",
    np.dtype("int64"): "Int64", np.dtype("uint64"): "UInt64",
    np.dtype("float32"): "Float32", np.dtype("float64"): "Float64",
}
_DTYPE_OF_VTK_NAME = {name: dt.newbyteorder("<") for dt, name in _VTK_NAME_OF_DTYPE.items()}
# older VTK spellings
_DTYPE_OF_VTK_NAME.update({"Int": np.dtype("<i4"), "Float": np.dtype("<f4"),
                           "Double": np.dtype("<f8"), "Char": np.dtype("<i1")})


class VtkFormatError(ValueError):
    """A VTK XML file that this reader cannot decode."""


# ----------------------------------------------------------------------------- encoding
def _vtk_array(a: Any, what: str) -> np.ndarray:
    """Contiguous little-endian array of a VTK-supported dtype."""
    a = to_host(a)
    a = np.asarray(a)
    if a.dtype == np.bool_:
        a = a.astype(np.uint8)
    elif a.dtype == np.float16:
        a = a.astype(np.float32)
    native = a.dtype.newbyteorder("=")
    if native not in _VTK_NAME_OF_DTYPE:
        raise TypeError(f"{what}: dtype {a.dtype} is not supported by VTK; use one of "
                        f"{sorted(str(d) for d in _VTK_NAME_OF_DTYPE)} (or bool/float16)")
    return np.ascontiguousarray(a, dtype=native.newbyteorder("<"))


class _Blocks:
    """Collects the binary blocks of one file and renders ``DataArray`` elements."""

    def __init__(self, encoding: str, header_type: str):
        if encoding not in ENCODINGS:
            raise ValueError(f"encoding={encoding!r} is not allowed; use one of {ENCODINGS}")
        if header_type not in HEADER_TYPES:
            raise ValueError(f"header_type={header_type!r} is not allowed; use one of "
                             f"{tuple(HEADER_TYPES)}")
        self.encoding = encoding
        self.header_type = header_type
        self.header_dtype = HEADER_TYPES[header_type]
        self.appended: list[bytes | np.ndarray] = []
        self.offset = 0

    def _header(self, nbytes: int) -> bytes:
        if nbytes > np.iinfo(self.header_dtype).max:
            raise ValueError(f"array of {nbytes} bytes does not fit header_type="
                             f"{self.header_type!r}; use 'UInt64'")
        return np.array(nbytes, dtype=self.header_dtype).tobytes()

    def data_array(self, name: str, values: np.ndarray, n_components: int, indent: str,
                   extra: str = "") -> str:
        vtk_type = _VTK_NAME_OF_DTYPE[values.dtype.newbyteorder("=")]
        data = values.reshape(-1).view(np.uint8)
        head = (f'{indent}<DataArray type="{vtk_type}" Name={quoteattr(name)} '
                f'NumberOfComponents="{n_components}"{extra}')
        header = self._header(len(data))
        if self.encoding == "raw":
            line = f'{head} format="appended" offset="{self.offset}"/>\n'
            self.appended.append(header)
            self.appended.append(data)
            self.offset += len(header) + len(data)
            return line
        text = (base64.b64encode(header) + base64.b64encode(data.tobytes())).decode("ascii")
        return f'{head} format="binary">{text}</DataArray>\n'

    def file_start(self, vtk_type: str, version: str = "1.0") -> str:
        return ('<?xml version="1.0"?>\n'
                f'<VTKFile type="{vtk_type}" version="{version}" byte_order="LittleEndian" '
                f'header_type="{self.header_type}">\n')

    def write_file(self, path: str | os.PathLike, xml_body: str) -> None:
        with atomic_write(path, "wb") as f:
            f.write(xml_body.encode("utf-8"))
            if self.encoding == "raw":
                f.write(b'  <AppendedData encoding="raw">\n   _')
                for block in self.appended:
                    f.write(block)
                f.write(b"\n  </AppendedData>\n")
            f.write(b"</VTKFile>\n")


def _as_tuples(name: str, a: np.ndarray, n_tuples: int, what: str) -> tuple[np.ndarray, int]:
    """(n,) or (n, k) array -> (flat array, k)."""
    if a.ndim == 1 and a.shape[0] == n_tuples:
        return a, 1
    if a.ndim == 2 and a.shape[0] == n_tuples and a.shape[1] >= 1:
        return a.reshape(-1), a.shape[1]
    raise ValueError(f"{what} {name!r} has shape {a.shape}; expected ({n_tuples},) or "
                     f"({n_tuples}, k)")


def _attribute_hints(arrays: Mapping[str, tuple[np.ndarray, int]], preferred_scalar: str,
                     preferred_vector: str) -> str:
    scalars = [n for n, (_, k) in arrays.items() if k == 1]
    vectors = [n for n, (_, k) in arrays.items() if k == 3]
    hints = ""
    if scalars:
        hints += f" Scalars={quoteattr(preferred_scalar if preferred_scalar in scalars else scalars[0])}"
    if vectors:
        hints += f" Vectors={quoteattr(preferred_vector if preferred_vector in vectors else vectors[0])}"
    return hints


def _field_data_xml(blocks: _Blocks, time: float | None, indent: str) -> str:
    if time is None:
        return ""
    t = _vtk_array(np.array([float(time)], dtype=np.float64), "time")
    return (f"{indent}<FieldData>\n"
            + blocks.data_array("TimeValue", t, 1, indent + "  ", ' NumberOfTuples="1"')
            + f"{indent}</FieldData>\n")


def _data_section(blocks: _Blocks, tag: str, arrays: Mapping[str, tuple[np.ndarray, int]],
                  indent: str, preferred_scalar: str = "", preferred_vector: str = "") -> str:
    if not arrays:
        return ""
    out = f"{indent}<{tag}{_attribute_hints(arrays, preferred_scalar, preferred_vector)}>\n"
    for name, (values, k) in arrays.items():
        out += blocks.data_array(name, values, k, indent + "  ")
    return out + f"{indent}</{tag}>\n"


# ----------------------------------------------------------------------------- writers
def write_vtp(path: str | os.PathLike, points: Any,
              point_data: Mapping[str, Any] | None = None, *, time: float | None = None,
              encoding: str = "raw", header_type: str = "UInt64",
              add_diameter: bool = True) -> Path:
    """Write particles as a VTK PolyData file (points + one vertex per point), atomically.

    Parameters
    ----------
    path : target ``.vtp`` file.
    points : (n, 3) positions [m]; float32 or float64 (kept as given).
    point_data : name -> (n,) or (n, k) array (any int/float/bool dtype); e.g.
        ``radius`` [m], ``velocity`` (n, 3) [m/s], ``id``.
    time : simulation time [s], stored as field data ``TimeValue`` (optional).
    encoding : ``"raw"`` (appended binary, default) or ``"base64"`` (inline binary).
    header_type : ``"UInt64"`` (default) or ``"UInt32"`` block-size header.
    add_diameter : if ``radius`` is given and ``diameter`` is not, also write
        ``diameter = 2 * radius`` (see the module docstring for the convention).
    """
    blocks = _Blocks(encoding, header_type)
    pts = _vtk_array(points, "points")
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points has shape {pts.shape}; expected (n, 3)")
    if pts.dtype.kind != "f":
        pts = pts.astype("<f8")
    n = pts.shape[0]
    arrays: dict[str, tuple[np.ndarray, int]] = {}
    for name, values in (point_data or {}).items():
        check_name("point_data", name)
        arrays[name] = _as_tuples(name, _vtk_array(values, f"point_data {name!r}"), n, "point_data")
    if add_diameter and "radius" in arrays and "diameter" not in arrays and arrays["radius"][1] == 1:
        radius = arrays["radius"][0]
        arrays["diameter"] = (_vtk_array(2 * radius.astype(np.result_type(radius.dtype, np.float32)),
                                         "diameter"), 1)
    xml = blocks.file_start("PolyData")
    xml += "  <PolyData>\n"
    xml += _field_data_xml(blocks, time, "    ")
    xml += (f'    <Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="0" '
            'NumberOfStrips="0" NumberOfPolys="0">\n')
    xml += _data_section(blocks, "PointData", arrays, "      ", "diameter", "velocity")
    xml += "      <Points>\n"
    xml += blocks.data_array("Points", pts.reshape(-1), 3, "        ")
    xml += "      </Points>\n"
    xml += "      <Verts>\n"
    xml += blocks.data_array("connectivity", np.arange(n, dtype="<i8"), 1, "        ")
    xml += blocks.data_array("offsets", np.arange(1, n + 1, dtype="<i8"), 1, "        ")
    xml += "      </Verts>\n"
    xml += "    </Piece>\n  </PolyData>\n"
    blocks.write_file(path, xml)
    return Path(path)


def _check_coordinates(name: str, c: Any) -> np.ndarray:
    c = _vtk_array(c, name)
    if c.ndim != 1 or c.shape[0] < 1:
        raise ValueError(f"{name} has shape {c.shape}; expected a 1-D array of node coordinates")
    if c.dtype.kind != "f":
        c = c.astype("<f8")
    if not np.all(np.isfinite(c)) or np.any(np.diff(c) <= 0):
        raise ValueError(f"{name} must be finite and strictly increasing; got {c!r}")
    return c


def _grid_to_tuples(name: str, a: np.ndarray, dims: tuple[int, int, int], what: str
                    ) -> tuple[np.ndarray, int]:
    """(nx, ny, nz[, k]) grid array or flat (N[, k]) in VTK order -> (flat, k).

    VTK orders tuples with x fastest: index = i + nx * (j + ny * k).
    """
    n_tuples = dims[0] * dims[1] * dims[2]
    if a.ndim in (3, 4) and a.shape[:3] == dims:
        k = 1 if a.ndim == 3 else a.shape[3]
        axes = (2, 1, 0) if a.ndim == 3 else (2, 1, 0, 3)
        return np.ascontiguousarray(a.transpose(axes)).reshape(-1), k
    if a.ndim in (1, 2):
        return _as_tuples(name, a, n_tuples, what)
    raise ValueError(f"{what} {name!r} has shape {a.shape}; expected {dims} or {dims + ('k',)} "
                     f"(grid) or ({n_tuples},) / ({n_tuples}, k) (flat, x fastest)")


def write_vtr(path: str | os.PathLike, x_coords: Any, y_coords: Any, z_coords: Any,
              cell_data: Mapping[str, Any] | None = None,
              point_data: Mapping[str, Any] | None = None, *, time: float | None = None,
              encoding: str = "raw", header_type: str = "UInt64") -> Path:
    """Write a rectilinear grid (CFD fields) as a VTK ``.vtr`` file, atomically.

    Parameters
    ----------
    x_coords, y_coords, z_coords : node coordinates [m], lengths nx+1, ny+1, nz+1,
        strictly increasing. A single node in a direction gives a flat grid (one cell
        layer in that direction for cell arrays).
    cell_data : name -> (nx, ny, nz) or (nx, ny, nz, k) array indexed [i, j, k]
        (e.g. ``eps_g``, ``p`` [Pa], ``u`` (nx, ny, nz, 3) [m/s] at cell centres), or flat
        (nx*ny*nz,) / (nx*ny*nz, k) already in VTK order (x fastest).
    point_data : the same on the nodes, shapes (nx+1, ny+1, nz+1[, k]).
    time : simulation time [s] stored as field data ``TimeValue`` (optional).
    encoding, header_type : as in :func:`write_vtp`.
    """
    blocks = _Blocks(encoding, header_type)
    coords = [_check_coordinates(n, c) for n, c in
              (("x_coords", x_coords), ("y_coords", y_coords), ("z_coords", z_coords))]
    node_dims = tuple(int(c.shape[0]) for c in coords)
    cell_dims = tuple(max(d - 1, 1) for d in node_dims)
    cells = {}
    for name, values in (cell_data or {}).items():
        check_name("cell_data", name)
        cells[name] = _grid_to_tuples(name, _vtk_array(values, f"cell_data {name!r}"),
                                      cell_dims, "cell_data")
    nodes = {}
    for name, values in (point_data or {}).items():
        check_name("point_data", name)
        nodes[name] = _grid_to_tuples(name, _vtk_array(values, f"point_data {name!r}"),
                                      node_dims, "point_data")
    extent = " ".join(f"0 {d - 1}" for d in node_dims)
    xml = blocks.file_start("RectilinearGrid")
    xml += f'  <RectilinearGrid WholeExtent="{extent}">\n'
    xml += _field_data_xml(blocks, time, "    ")
    xml += f'    <Piece Extent="{extent}">\n'
    xml += _data_section(blocks, "PointData", nodes, "      ")
    xml += _data_section(blocks, "CellData", cells, "      ")
    xml += "      <Coordinates>\n"
    for name, c in zip(("x", "y", "z"), coords):
        xml += blocks.data_array(name, c, 1, "        ")
    xml += "      </Coordinates>\n"
    xml += "    </Piece>\n  </RectilinearGrid>\n"
    blocks.write_file(path, xml)
    return Path(path)


# ----------------------------------------------------------------------------- readers
@dataclass
class VtpData:
    """Contents of a ``.vtp`` file: ``points`` (n, 3) and name -> (n,) / (n, k) arrays."""
    points: np.ndarray
    point_data: dict[str, np.ndarray] = field(default_factory=dict)
    field_data: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def time(self) -> float | None:
        t = self.field_data.get("TimeValue")
        return None if t is None else float(t.reshape(-1)[0])


@dataclass
class VtrData:
    """Contents of a ``.vtr`` file; grid arrays are shaped (nx, ny, nz[, k]) [i, j, k]."""
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    cell_data: dict[str, np.ndarray] = field(default_factory=dict)
    point_data: dict[str, np.ndarray] = field(default_factory=dict)
    field_data: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def time(self) -> float | None:
        t = self.field_data.get("TimeValue")
        return None if t is None else float(t.reshape(-1)[0])


class _ParsedFile(NamedTuple):
    root: ET.Element
    appended: bytes | None
    header_dtype: np.dtype


def _parse_file(path: str | os.PathLike, expected_type: str) -> _ParsedFile:
    raw = Path(path).read_bytes()
    appended = None
    start = raw.find(b"<AppendedData")
    if start >= 0:
        tag_end = raw.find(b">", start)
        underscore = raw.find(b"_", tag_end)
        if tag_end < 0 or underscore < 0:
            raise VtkFormatError(f"{path}: malformed <AppendedData> section")
        tag = ET.fromstring(raw[start:tag_end].rstrip(b"/") + b"/>")
        if tag.get("encoding", "raw") != "raw":
            raise VtkFormatError(f"{path}: AppendedData encoding={tag.get('encoding')!r} is not "
                                 "supported by this reader (only 'raw')")
        appended = raw[underscore + 1:]
        raw = raw[:start] + b"</VTKFile>"
    try:
        root = ET.fromstring(raw)
    except ET.ParseError as exc:
        raise VtkFormatError(f"{path}: not a readable VTK XML file ({exc})") from exc
    if root.tag != "VTKFile" or root.get("type") != expected_type:
        raise VtkFormatError(f"{path}: expected a VTKFile of type {expected_type!r}, found "
                             f"{root.tag} type={root.get('type')!r}")
    if root.get("compressor"):
        raise VtkFormatError(f"{path}: compressed VTK files are not supported")
    byte_order = root.get("byte_order", "LittleEndian")
    if byte_order != "LittleEndian":
        raise VtkFormatError(f"{path}: byte_order={byte_order!r} is not supported")
    header_type = root.get("header_type", "UInt32")
    if header_type not in HEADER_TYPES:
        raise VtkFormatError(f"{path}: header_type={header_type!r} is not supported")
    return _ParsedFile(root, appended, HEADER_TYPES[header_type])


def _decode_inline_binary(text: str, header_dtype: np.dtype) -> bytes:
    text = "".join(text.split())
    hsize = header_dtype.itemsize
    hchars = 4 * math.ceil(hsize / 3)
    if hsize % 3 and text[hchars - 1:hchars] == "=":  # header encoded on its own
        nbytes = int(np.frombuffer(base64.b64decode(text[:hchars])[:hsize], header_dtype)[0])
        return base64.b64decode(text[hchars:])[:nbytes]
    blob = base64.b64decode(text)  # header and data encoded together
    nbytes = int(np.frombuffer(blob[:hsize], header_dtype)[0])
    return blob[hsize:hsize + nbytes]


def _read_data_array(elem: ET.Element, parsed: _ParsedFile) -> tuple[str, np.ndarray]:
    name = elem.get("Name", "")
    vtk_type = elem.get("type")
    if vtk_type not in _DTYPE_OF_VTK_NAME:
        raise VtkFormatError(f"DataArray {name!r}: type={vtk_type!r} is not supported")
    dtype = _DTYPE_OF_VTK_NAME[vtk_type]
    k = int(elem.get("NumberOfComponents", "1"))
    fmt = elem.get("format", "ascii")
    if fmt == "appended":
        if parsed.appended is None:
            raise VtkFormatError(f"DataArray {name!r} is appended but the file has no AppendedData")
        off = int(elem.get("offset", "0"))
        hsize = parsed.header_dtype.itemsize
        nbytes = int(np.frombuffer(parsed.appended[off:off + hsize], parsed.header_dtype)[0])
        data = parsed.appended[off + hsize:off + hsize + nbytes]
        if len(data) != nbytes:
            raise VtkFormatError(f"DataArray {name!r}: appended data truncated")
        values = np.frombuffer(data, dtype=dtype)
    elif fmt == "binary":
        values = np.frombuffer(_decode_inline_binary(elem.text or "", parsed.header_dtype), dtype)
    elif fmt == "ascii":
        values = np.array((elem.text or "").split(), dtype=dtype)
    else:
        raise VtkFormatError(f"DataArray {name!r}: format={fmt!r} is not supported")
    values = values.astype(dtype.newbyteorder("="))  # native order, own memory
    if k > 1:
        values = values.reshape(-1, k)
    return name, values


def _read_section(parent: ET.Element | None, tag: str, parsed: _ParsedFile) -> dict[str, np.ndarray]:
    if parent is None:
        return {}
    section = parent.find(tag)
    if section is None:
        return {}
    return dict(_read_data_array(e, parsed) for e in section.findall("DataArray"))


def read_vtp(path: str | os.PathLike) -> VtpData:
    """Read a single-piece ``.vtp`` file written by :func:`write_vtp` (or similar)."""
    parsed = _parse_file(path, "PolyData")
    poly = parsed.root.find("PolyData")
    piece = poly.find("Piece") if poly is not None else None
    if piece is None:
        raise VtkFormatError(f"{path}: no <Piece> in <PolyData>")
    points_elem = piece.find("Points/DataArray")
    if points_elem is None:
        raise VtkFormatError(f"{path}: no <Points> array")
    _, points = _read_data_array(points_elem, parsed)
    return VtpData(points=points.reshape(-1, 3),
                   point_data=_read_section(piece, "PointData", parsed),
                   field_data=_read_section(poly, "FieldData", parsed))


def _from_vtk_order(a: np.ndarray, dims: tuple[int, int, int]) -> np.ndarray:
    nx, ny, nz = dims
    if a.ndim == 1:
        return np.ascontiguousarray(a.reshape(nz, ny, nx).transpose(2, 1, 0))
    return np.ascontiguousarray(a.reshape(nz, ny, nx, a.shape[1]).transpose(2, 1, 0, 3))


def read_vtr(path: str | os.PathLike) -> VtrData:
    """Read a single-piece ``.vtr`` file; grid arrays come back as (nx, ny, nz[, k])."""
    parsed = _parse_file(path, "RectilinearGrid")
    grid = parsed.root.find("RectilinearGrid")
    piece = grid.find("Piece") if grid is not None else None
    if piece is None:
        raise VtkFormatError(f"{path}: no <Piece> in <RectilinearGrid>")
    coords = [_read_data_array(e, parsed)[1] for e in piece.findall("Coordinates/DataArray")]
    if len(coords) != 3:
        raise VtkFormatError(f"{path}: expected 3 coordinate arrays, found {len(coords)}")
    node_dims = tuple(int(c.shape[0]) for c in coords)
    cell_dims = tuple(max(d - 1, 1) for d in node_dims)
    cells = {n: _from_vtk_order(a, cell_dims) for n, a in _read_section(piece, "CellData", parsed).items()}
    nodes = {n: _from_vtk_order(a, node_dims) for n, a in _read_section(piece, "PointData", parsed).items()}
    return VtrData(x=coords[0], y=coords[1], z=coords[2], cell_data=cells, point_data=nodes,
                   field_data=_read_section(grid, "FieldData", parsed))


# ----------------------------------------------------------------------------- PVD series
class PvdEntry(NamedTuple):
    """One data set of a ``.pvd`` collection: time [s], file (relative to the .pvd), part."""
    time: float
    file: str
    part: int = 0


def read_pvd(path: str | os.PathLike) -> list[PvdEntry]:
    """Entries of a ``.pvd`` collection in file order."""
    try:
        root = ET.parse(os.fspath(path)).getroot()
    except ET.ParseError as exc:
        raise VtkFormatError(f"{path}: not a readable .pvd file ({exc})") from exc
    if root.tag != "VTKFile" or root.get("type") != "Collection":
        raise VtkFormatError(f"{path}: not a VTK Collection (.pvd) file")
    return [PvdEntry(float(e.get("timestep", "0")), e.get("file", ""), int(e.get("part", "0")))
            for e in root.iter("DataSet")]


class PvdSeries:
    """A ParaView ``.pvd`` time series, rewritten atomically on every :meth:`add`.

    Parameters
    ----------
    path : the ``.pvd`` file; data files are stored relative to its directory.
    mode : ``"w"`` starts an empty series (an existing file is replaced at once);
        ``"a"`` continues the entries of an existing file (empty if it does not exist).
    restart_time : with ``mode="a"``, drop entries later than this time [s] (same rule as
        ``ResultsStore.truncate_after``), i.e. those written after the checkpoint that a
        run is resumed from.

    Times are kept strictly increasing per ``part``: adding an entry at time t first
    removes entries of the same part with time >= t. A resumed run that writes its
    first output again at the checkpoint time therefore replaces that entry instead of
    duplicating it.
    """

    def __init__(self, path: str | os.PathLike, mode: str = "w", *,
                 restart_time: float | None = None):
        if mode not in ("w", "a"):
            raise ValueError(f"PvdSeries: mode={mode!r} is not allowed; use 'w' or 'a'")
        if restart_time is not None and mode != "a":
            raise ValueError("PvdSeries: restart_time needs mode='a'")
        self.path = Path(path)
        self.entries: list[PvdEntry] = []
        if mode == "a" and self.path.exists():
            self.entries = read_pvd(self.path)
        if restart_time is not None:
            self.truncate_after(restart_time)
        else:
            self.write()

    def _relative(self, file: str | os.PathLike) -> str:
        p = Path(file)
        if p.is_absolute():
            p = Path(os.path.relpath(p, self.path.parent.resolve()))
        return p.as_posix()

    def add(self, time: float, file: str | os.PathLike, part: int = 0) -> None:
        """Append ``file`` (absolute, or relative to the .pvd directory) at ``time`` [s]."""
        time = float(time)
        if not math.isfinite(time):
            raise ValueError(f"PvdSeries.add: time={time!r} must be finite")
        self.entries = [e for e in self.entries if not (e.part == part and e.time >= time)]
        self.entries.append(PvdEntry(time, self._relative(file), int(part)))
        self.write()

    def truncate_after(self, time: float) -> None:
        """Drop entries with time > ``time`` [s] and rewrite the file."""
        kept = [e for e in self.entries if e.time <= time]
        if len(kept) != len(self.entries):
            logger.info("%s: dropped %d entries after t=%r", self.path,
                        len(self.entries) - len(kept), time)
        self.entries = kept
        self.write()

    @property
    def times(self) -> list[float]:
        return [e.time for e in self.entries]

    def write(self) -> None:
        lines = ['<?xml version="1.0"?>',
                 '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
                 "  <Collection>"]
        lines += [f'    <DataSet timestep="{e.time!r}" group="" part="{e.part}" '
                  f"file={quoteattr(e.file)}/>" for e in self.entries]
        lines += ["  </Collection>", "</VTKFile>", ""]
        with atomic_write(self.path, "w", newline="\n") as f:
            f.write("\n".join(lines))
