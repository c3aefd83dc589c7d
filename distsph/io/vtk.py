"""ParaView output: one ``.vtu`` piece per rank and output time, a ``.pvtu`` per time,
and the ``run.pvd`` collection of every output time (``docs/run_layout.md``).

Layout under ``RUN_DIR/vtk/``::

    run.pvd                          rank 0, rewritten atomically after every output
    step_SSSSSSSS.pvtu               rank 0, lists every rank's piece and the arrays
    step_SSSSSSSS/piece_NNNNN.vtu    rank NNNNN, binary zlib-compressed (meshio)

Each piece is a point cloud: the points are the particle positions and every particle
is one ``VTK_VERTEX`` cell. The ``.pvtu`` and each piece carry the simulated time [s] as
``TimeValue`` field data, so a file opened alone reads at the run's time. The point data
are all the fields given except ``position``; the solver passes:

============  ========  ===================  ===========================================
name          shape     dtype                unit / meaning
============  ========  ===================  ===========================================
``position``  (n, 3)    float64              m, becomes the VTK points
``velocity``  (n, 3)    float32 or float64   m/s
``density``   (n,)      float64              kg/m^3, full density (not the perturbation)
``pressure``  (n,)      float32 or float64   Pa
``rank``      (n,)      int32                owning MPI rank
``gid``       (n,)      int64                global particle id, stable over the run
============  ========  ===================  ===========================================

Any other field with a leading dimension n and a numeric dtype is written too. A rank
with n = 0 writes an empty piece, which VTK reads as zero points.
"""

from __future__ import annotations

import logging
import os
import shutil
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ._collective import agreed_spec, run_on_all, run_on_root

logger = logging.getLogger(__name__)

_VTK_TYPES = {
    "f4": "Float32", "f8": "Float64",
    "i1": "Int8", "i2": "Int16", "i4": "Int32", "i8": "Int64",
    "u1": "UInt8", "u2": "UInt16", "u4": "UInt32", "u8": "UInt64",
}
_BYTE_ORDER = "LittleEndian" if sys.byteorder == "little" else "BigEndian"


def step_name(step: int) -> str:
    """Return ``step_SSSSSSSS`` for an output step number."""
    return f"step_{int(step):08d}"


def vtk_type(array: np.ndarray) -> str:
    """Return the VTK XML type name (``Float64``, ``Int32``...) of an array's dtype."""
    key = f"{array.dtype.kind}{array.dtype.itemsize}"
    if key not in _VTK_TYPES:
        raise TypeError(f"dtype {array.dtype} has no VTK XML type")
    return _VTK_TYPES[key]


def _components(array: np.ndarray) -> int:
    return int(np.prod(array.shape[1:], dtype=np.int64)) if array.ndim > 1 else 1


def _check_fields(fields: dict[str, np.ndarray]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Return (positions (n, 3), point data) after checking shapes; raise ValueError."""
    if "position" not in fields:
        raise ValueError("fields must contain 'position' of shape (n, 3) [m]")
    points = np.ascontiguousarray(fields["position"])
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"position must have shape (n, 3), got {points.shape}")
    data = {}
    for name, values in fields.items():
        if name == "position":
            continue
        values = np.ascontiguousarray(values)
        if values.shape[:1] != points.shape[:1]:
            raise ValueError(f"field {name!r} has {values.shape[:1]} rows, "
                             f"position has {len(points)}")
        vtk_type(values)
        data[name] = values.reshape(len(points), -1) if values.ndim > 2 else values
    return points, data


def _atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and ``os.replace``."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def pvtu_text(pieces: list[str], points_type: str, arrays: dict[str, tuple[str, int]],
              time: float | None = None) -> str:
    """Return the XML of a ``.pvtu`` master.

    pieces: piece paths relative to the ``.pvtu``; points_type: VTK type of the points;
    arrays: point-data name -> (VTK type, number of components); time: simulated time [s],
    written as the ``TimeValue`` field data VTK's XML readers take as the file's time, so
    that ``step_*.pvtu`` opened as a group without ``run.pvd`` has the run's times (not
    0, 1, 2...).
    """
    lines = [
        '<?xml version="1.0"?>',
        f'<VTKFile type="PUnstructuredGrid" version="0.1" byte_order="{_BYTE_ORDER}">',
        '  <PUnstructuredGrid GhostLevel="0">',
    ]
    if time is not None:
        lines.append(f"    {time_value_xml(time)}")
    lines.append("    <PPointData>")
    for name, (kind, ncomp) in arrays.items():
        lines.append(f'      <PDataArray type="{kind}" Name="{name}" '
                     f'NumberOfComponents="{ncomp}"/>')
    lines += [
        "    </PPointData>",
        "    <PPoints>",
        f'      <PDataArray type="{points_type}" Name="Points" NumberOfComponents="3"/>',
        "    </PPoints>",
    ]
    lines += [f'    <Piece Source="{piece}"/>' for piece in pieces]
    lines += ["  </PUnstructuredGrid>", "</VTKFile>", ""]
    return "\n".join(lines)


_GRID = b"<UnstructuredGrid>"


def time_value_xml(time: float) -> str:
    """The ``TimeValue`` field data [s] that VTK's XML readers take as a file's time."""
    return ('<FieldData><DataArray type="Float64" Name="TimeValue" NumberOfTuples="1" format="ascii">'
            f"{float(time)!r}</DataArray></FieldData>")


def with_time_value(vtu: bytes, time: float) -> bytes:
    """A meshio ``.vtu`` (which writes no field data) with ``time`` [s] as its TimeValue, so that a piece
    opened alone reads at the run's time as its ``.pvtu`` does."""
    if vtu.count(_GRID) != 1:  # another meshio's layout: the piece stands without its time, said once
        if not _UNTIMED:
            logger.warning("VTK pieces: this meshio's .vtu has no single <UnstructuredGrid> to put the time in; "
                           "the pieces are written without it (each .pvtu and run.pvd carry the times)")
            _UNTIMED.append(True)
        return vtu
    return vtu.replace(_GRID, _GRID + time_value_xml(time).encode(), 1)


_UNTIMED: list = []
"""Whether the warning of a piece written without its time has been given (once a process)."""


def pvd_text(entries: list[tuple[float, str]]) -> str:
    """Return the XML of a ``.pvd`` collection of (time [s], file relative to the pvd)."""
    lines = [
        '<?xml version="1.0"?>',
        f'<VTKFile type="Collection" version="0.1" byte_order="{_BYTE_ORDER}">',
        "  <Collection>",
    ]
    lines += [
        f'    <DataSet timestep="{float(time)!r}" group="" part="0" file="{name}"/>'
        for time, name in sorted(entries)
    ]
    lines += ["  </Collection>", "</VTKFile>", ""]
    return "\n".join(lines)


def read_pvd(path: str | os.PathLike) -> list[tuple[float, str]]:
    """Return the (time [s], file) entries of a ``.pvd`` collection, sorted by time."""
    root = ET.parse(path).getroot()
    entries = [(float(ds.get("timestep")), ds.get("file")) for ds in root.iter("DataSet")]
    return sorted(entries)


def missing_pieces(pvtu: str | os.PathLike) -> list[str]:
    """The ``<Piece Source>`` files of a ``.pvtu`` master that are not beside it (VTK reads such a master as
    an empty mesh, with a warning of its own: its other pieces are dropped too)."""
    pvtu = Path(pvtu)
    sources = [p.get("Source") for p in ET.parse(pvtu).getroot().iter("Piece")]
    return [s for s in sources if not (pvtu.parent / s).is_file()]


def trim_series(run_dir: str | os.PathLike, comm, restart_time: float) -> None:
    """A restart that writes no VTK (``output.vtk = false``): the earlier sessions' ``run.pvd`` keeps its
    entries with time <= restart_time and the later files go, as with VTK on; left, ParaView and ``render``
    showed a trajectory the restart had dropped. Collective; nothing where the run has no series."""
    if run_on_root(comm, (Path(run_dir) / "vtk" / "run.pvd").exists):  # one rank decides for all
        VTKSeriesWriter(run_dir, comm, restart_time=restart_time)


class VTKSeriesWriter:
    """Write the ParaView time series of a run under ``RUN_DIR/vtk/``.

    Collective: build and call ``write`` on every rank of ``comm``. With
    ``restart_time`` [s] the existing ``run.pvd`` keeps its entries with
    time <= restart_time; later entries and their files are removed.
    compression: ``"zlib"`` (default; for the six solver fields about 63 bytes per
    particle and 3 s per million particles on one core) or ``None`` (base64 of the raw
    bytes: about 112 bytes per particle and 0.6 s per million particles).
    """

    def __init__(self, run_dir: str | os.PathLike, comm, *, restart_time: float | None = None,
                 compression: str | None = "zlib"):
        self.vtk_dir = Path(run_dir) / "vtk"
        self.compression = compression
        self.pvd_path = self.vtk_dir / "run.pvd"
        self.comm = comm
        self._entries: dict[str, float] = {}  # rank 0 only: pvtu file name -> time [s]
        run_on_root(comm, self._start, restart_time)

    def _start(self, restart_time: float | None) -> None:
        self.vtk_dir.mkdir(parents=True, exist_ok=True)
        if restart_time is not None and self.pvd_path.exists():
            for time, name in read_pvd(self.pvd_path):
                if time <= restart_time:
                    self._entries[name] = time
                else:
                    self._remove_output(name)
            logger.info("VTK series restarted at t = %g s: kept %d output times",
                        restart_time, len(self._entries))
        self._write_pvd()

    def _remove_output(self, name: str) -> None:
        """Delete one dropped output time (its ``.pvtu`` and piece folder)."""
        pvtu = self.vtk_dir / name
        pvtu.unlink(missing_ok=True)
        shutil.rmtree(pvtu.with_suffix(""), ignore_errors=True)
        logger.info("VTK restart: removed %s (after the restart time)", name)

    def _write_pvd(self) -> None:
        entries = [(time, name) for name, time in self._entries.items()]
        _atomic_write_text(self.pvd_path, pvd_text(entries))

    def write(self, step: int, time: float, fields: dict[str, np.ndarray]) -> None:
        """Write one output time: this rank's piece, then (rank 0) the pvtu and pvd.

        step: step number (names the files); time: simulated time [s];
        fields: this rank's particle arrays (module docstring), n may be 0.
        Collective; raises on every rank if any rank failed.
        """
        descriptions = run_on_all(self.comm, self._write_piece, step, float(time), fields)
        run_on_root(self.comm, self._write_master, step, float(time), descriptions)

    def _write_piece(self, step: int, time: float, fields: dict[str, np.ndarray]):
        """Write this rank's ``.vtu`` at ``time`` [s]; return (n, {name: (VTK type, components)})."""
        import meshio

        points, data = _check_fields(fields)
        folder = self.vtk_dir / step_name(step)
        folder.mkdir(parents=True, exist_ok=True)
        cells = [("vertex", np.arange(len(points), dtype=np.int64).reshape(-1, 1))]
        mesh = meshio.Mesh(points, cells, point_data=data)
        piece = folder / f"piece_{self.comm.rank:05d}.vtu"
        part = piece.with_suffix(".vtu.part")  # meshio's writer takes no buffer: its file, then the piece
        meshio.write(part, mesh, file_format="vtu", binary=True, compression=self.compression)
        part.write_bytes(with_time_value(part.read_bytes(), time))
        os.replace(part, piece)
        spec = {name: (vtk_type(values), _components(values)) for name, values in data.items()}
        spec["position"] = (vtk_type(points), 3)
        return len(points), spec

    def _write_master(self, step: int, time: float, descriptions) -> None:
        arrays = dict(agreed_spec(descriptions))
        points_type, _ = arrays.pop("position")
        pieces = [f"{step_name(step)}/piece_{rank:05d}.vtu" for rank in range(len(descriptions))]
        name = f"{step_name(step)}.pvtu"
        _atomic_write_text(self.vtk_dir / name, pvtu_text(pieces, points_type, arrays, time))
        self._entries[name] = time
        self._write_pvd()
        logger.debug("VTK output %s at t = %g s: %d particles", name, time,
                     sum(n for n, _ in descriptions))

