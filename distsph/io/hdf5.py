"""The run's HDF5 output: one logical ``run.h5`` (``docs/run_layout.md``).

``run.h5`` holds ``/meta`` (attributes), ``/snapshots`` (``times`` (k,) [s], ``steps``
(k,) and one group ``SSSSSSSS`` per snapshot with one dataset per point field),
``/surface`` (``x`` [m], ``time`` [s], ``height`` [m]) and ``/gauges`` (``x``,
``height`` [m]). Point fields and units are those of ``distsph.io.vtk`` (position m,
velocity m/s, density kg/m^3, pressure Pa, rank, gid).

Two modes:

- ``"per-rank"``: each rank writes its rows to ``h5/rank_NNNNN.h5``
  (``/snapshots/SSSSSSSS/<field>``); rank 0 joins them in ``run.h5`` with virtual
  datasets whose source paths are relative, so the run folder can be moved. Works with
  the serial h5py of PyPI. A rank with 0 rows writes nothing for that snapshot.
- ``"collective"``: one ``run.h5`` opened by every rank with the ``mpio`` driver (needs
  an h5py built with MPI); every rank creates every dataset, then writes its own slice
  with independent I/O (so a rank with 0 rows writes nothing and cannot hang).

Every call opens the files, writes and closes them, so the files on disk are complete
between calls (a crash loses at most the call in flight) and can be read during the
run. The writer opens files without HDF5 file locking, so a reader holding
``run.h5`` open cannot stop the run.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import h5py
import numpy as np

from ..provenance import with_history
from ._collective import agreed_spec, run_on_all, run_on_root

logger = logging.getLogger(__name__)

MODES = ("auto", "per-rank", "collective")


def snapshot_name(index: int) -> str:
    """Return the group name ``SSSSSSSS`` of snapshot ``index``."""
    return f"{int(index):08d}"


def rank_file_name(rank: int) -> str:
    """Return the per-rank file path relative to the run folder: ``h5/rank_NNNNN.h5``."""
    return f"h5/rank_{int(rank):05d}.h5"


def snapshot_group(f: h5py.File, step: int, run_dir: str | os.PathLike) -> h5py.Group:
    """``/snapshots/SSSSSSSS`` of an open ``run.h5`` in ``run_dir``, its per-rank pieces checked first.

    A per-rank run's snapshot is a virtual dataset over ``h5/rank_*.h5`` beside ``run.h5``; HDF5 reads a
    missing piece as its fill value without an error (0 in runs written before 2026-12-25, which drew every
    particle at the origin), so a ``run.h5`` copied without its ``h5/`` is refused here by name
    (a ConfigError: ``distsph render`` exits 2 where no VTK snapshot can stand in; a study point's metric
    says it as its message).
    """
    group = f[f"snapshots/{snapshot_name(step)}"]
    names = {source.file_name for d in group.values() if isinstance(d, h5py.Dataset) and d.is_virtual
             for source in d.virtual_sources()}
    missing = sorted(n for n in names if not (Path(run_dir) / n).is_file())
    if missing:
        from ..schema import ConfigError

        said = ", ".join(missing[:3]) + (f" and {len(missing) - 3} more" if len(missing) > 3 else "")
        raise ConfigError(f"{Path(run_dir) / 'run.h5'}: snapshot {snapshot_name(step)} is joined from "
                          f"{len(names)} per-rank file{'s' if len(names) > 1 else ''} in h5/, and {said} "
                          f"{'is' if len(missing) == 1 else 'are'} not beside it: copy the run folder whole "
                          "(run.h5 with its h5/ folder; docs/run_layout.md)")
    return group


def open_unlocked(path: str | os.PathLike, mode: str, **kwargs) -> h5py.File:
    """Open an HDF5 file without file locking where the HDF5 library allows it."""
    try:
        return h5py.File(path, mode, locking=False, **kwargs)
    except (TypeError, ValueError):  # h5py < 3.5 or HDF5 < 1.12.1: no locking option
        return h5py.File(path, mode, **kwargs)


def resolve_mode(mode: str) -> str:
    """Return ``"per-rank"`` or ``"collective"`` for a requested mode; raise ValueError."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    parallel = bool(h5py.get_config().mpi)
    if mode == "collective" and not parallel:
        raise ValueError("mode='collective' needs h5py built with MPI (h5py.get_config().mpi)")
    if mode == "auto":
        return "collective" if parallel else "per-rank"
    return mode


def describe_fields(fields: dict[str, np.ndarray]) -> tuple[int, dict[str, tuple[str, tuple]]]:
    """Return (n rows, {name: (dtype string, trailing shape)}); raise ValueError on a mismatch."""
    rows = {name: np.shape(values)[:1] for name, values in fields.items()}
    if len(set(rows.values())) > 1 or () in rows.values():
        raise ValueError(f"every field needs the same leading dimension n, got {rows}")
    n = next(iter(rows.values()))[0] if rows else 0
    spec = {name: (np.asarray(v).dtype.str, tuple(np.shape(v)[1:])) for name, v in fields.items()}
    return n, spec


def _appendable(group: h5py.Group, name: str, width: int | None, dtype) -> None:
    """Create an empty dataset of shape (0,) or (0, width) that grows along axis 0."""
    rows_per_chunk = max(1, 2**16 // (8 * (width or 1)))  # about 64 KiB per chunk
    if width is None:
        shape, maxshape, chunks = (0,), (None,), (rows_per_chunk,)
    else:
        shape, maxshape, chunks = (0, width), (None, width), (rows_per_chunk, width)
    fill = np.nan if np.dtype(dtype).kind == "f" else 0
    group.create_dataset(name, shape=shape, maxshape=maxshape, dtype=dtype, chunks=chunks,
                         fillvalue=fill)


def _append_row(dataset: h5py.Dataset, value, write: bool) -> None:
    """Grow ``dataset`` by one row (collective under mpio) and store ``value`` if ``write``."""
    n = dataset.shape[0]
    dataset.resize(n + 1, axis=0)
    if write and value is not None:
        dataset[n] = value


class HDF5RunWriter:
    """Write ``RUN_DIR/run.h5`` (and ``RUN_DIR/h5/`` in per-rank mode).

    metadata: ``/meta`` attributes (run_layout.md: config_toml, version, n_ranks,
    devices...); surface_attrs: ``/surface`` attributes (depth_nominal, depth_filled,
    dx, delta, length [m], sample_interval [s]); surface_x (nc,) [m] cell centres;
    gauge_x (ng,) [m] gauge positions. Rank 0's values are used. mode: ``"auto"``,
    ``"per-rank"`` or ``"collective"`` (module docstring). restart_time [s]: reopen
    the existing files and drop samples and snapshots with a later time.

    Collective: build it and call every method on every rank of ``comm``.
    """

    def __init__(self, run_dir: str | os.PathLike, comm, *, metadata: dict,
                 surface_attrs: dict | None = None, surface_x: np.ndarray | None = None,
                 gauge_x: np.ndarray | None = None, mode: str = "auto",
                 restart_time: float | None = None):
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / "run.h5"
        self.comm = comm
        self.mode = resolve_mode(mode)
        self._closed = False
        header = dict(metadata, io_mode=self.mode)
        header.setdefault("n_ranks", comm.size)
        start = (header, surface_attrs, surface_x, gauge_x)
        if restart_time is not None and not run_on_root(comm, self.path.exists):
            logger.warning("restart: %s does not exist, starting a new one", self.path)
            restart_time = None
        if restart_time is None:
            self._on_master(self._create_master, *start, file_mode="w")
        else:
            self._on_master(self._restart_master, float(restart_time), header)
        if self.mode == "per-rank":
            run_on_all(comm, self._start_rank_file, restart_time)
        if comm.rank == 0:
            logger.info("HDF5 output %s in %s mode", self.path, self.mode)

    # -- dispatch: who opens run.h5 -------------------------------------------------

    def _on_master(self, fn, *args, file_mode: str = "a"):
        """Run ``fn(file, *args, write=...)`` on run.h5: rank 0 alone (per-rank mode) or
        every rank with rank 0's arguments (collective mode); return rank 0's result."""
        if self.mode == "per-rank":
            return run_on_root(self.comm, self._with_master, fn, args, file_mode, True)
        args = self.comm.bcast(args, root=0)  # collective HDF5 calls need equal values
        rank_0_writes = self.comm.rank == 0
        return run_on_all(self.comm, self._with_master, fn, args, file_mode, rank_0_writes)[0]

    def _with_master(self, fn, args, file_mode: str, write: bool):
        self.run_dir.mkdir(parents=True, exist_ok=True)
        with self._open_master(file_mode) as f:
            return fn(f, *args, write=write)

    def _open_master(self, file_mode: str) -> h5py.File:
        if self.mode == "collective":
            return h5py.File(self.path, file_mode, driver="mpio", comm=self.comm)
        return open_unlocked(self.path, file_mode)

    # -- creation and restart ---------------------------------------------------------

    def _create_master(self, f, header, surface_attrs, surface_x, gauge_x, *, write):
        _set_attrs(f.require_group("meta"), header)
        snaps = f.create_group("snapshots")
        _appendable(snaps, "times", None, np.float64)
        _appendable(snaps, "steps", None, np.int64)
        if surface_attrs is None and surface_x is None and gauge_x is None:
            return
        surface = f.create_group("surface")
        _set_attrs(surface, surface_attrs or {})
        _appendable(surface, "time", None, np.float64)
        if surface_x is not None and len(surface_x):
            surface.create_dataset("x", data=np.asarray(surface_x, dtype=np.float64))
            _appendable(surface, "height", len(surface_x), np.float64)
        if gauge_x is not None and len(gauge_x):
            gauges = f.create_group("gauges")
            gauges.create_dataset("x", data=np.asarray(gauge_x, dtype=np.float64))
            _appendable(gauges, "height", len(gauge_x), np.float64)

    def _restart_master(self, f, restart_time: float, header: dict, *, write):
        meta = f.require_group("meta")
        _set_attrs(meta, _with_history(meta.attrs, header))
        dropped = _drop_snapshots_after(f, restart_time)
        keep = f["snapshots/times"][:] <= restart_time
        for name in ("times", "steps"):
            _keep_rows(f["snapshots"][name], keep, write)
        n_samples = 0
        if "surface/time" in f:
            n_samples = int(np.searchsorted(f["surface/time"][:], restart_time, side="right"))
            for name in ("surface/time", "surface/height", "gauges/height"):
                if name in f:
                    f[name].resize(n_samples, axis=0)
        if write:
            logger.info("run.h5 restarted at t = %g s: dropped %d snapshots, kept %d samples",
                        restart_time, len(dropped), n_samples)

    def _start_rank_file(self, restart_time: float | None) -> None:
        """Create (fresh run) or trim (restart) this rank's ``h5/rank_NNNNN.h5``."""
        path = self.run_dir / rank_file_name(self.comm.rank)
        path.parent.mkdir(parents=True, exist_ok=True)
        if restart_time is None:
            open_unlocked(path, "w").close()
            if self.comm.rank == 0:
                _remove_stale_rank_files(self.run_dir, self.comm.size)
            return
        with open_unlocked(path, "a") as f:
            _drop_snapshots_after(f, restart_time)
        if self.comm.rank == 0:  # files of ranks that no longer exist
            for stale in _rank_files_from(self.run_dir, self.comm.size):
                with open_unlocked(stale, "a") as f:
                    _drop_snapshots_after(f, restart_time)

    # -- public API -------------------------------------------------------------------

    def write_snapshot(self, index: int, time: float, fields: dict[str, np.ndarray]) -> None:
        """Write one snapshot ``/snapshots/SSSSSSSS`` (SSSSSSSS = ``index``).

        time: simulated time [s]; fields: this rank's particle arrays, all with the
        same leading dimension n (n may be 0). Collective.
        """
        self._check_open()
        if self.mode == "per-rank":
            descriptions = run_on_all(self.comm, self._write_rank_piece, index, time, fields)
            run_on_root(self.comm, self._with_master, self._link_snapshot,
                        (index, float(time), descriptions), "a", True)
        else:
            descriptions = run_on_all(self.comm, describe_fields, fields)
            run_on_all(self.comm, self._with_master, self._write_collective,
                       (index, float(time), descriptions, fields), "a", self.comm.rank == 0)

    def append_samples(self, time: float, surface_height: np.ndarray | None,
                       gauge_height: np.ndarray | None) -> None:
        """Append one row to ``/surface/time`` [s], ``/surface/height`` (nc,) [m] and
        ``/gauges/height`` (ng,) [m]. Collective; only rank 0's arrays are used.
        A ``None`` height leaves a row of NaN.
        """
        self._check_open()
        self._on_master(self._append_samples, float(time), surface_height, gauge_height)

    def update_metadata(self, **attrs) -> None:
        """Set ``/meta`` attributes (e.g. ``wall_time_s``). Collective; rank 0's values."""
        self._check_open()
        self._on_master(_set_meta, attrs)

    def close(self) -> None:
        """Finish: every file is already closed on disk; waits for all ranks."""
        if not self._closed:
            self.comm.Barrier()
            self._closed = True

    def __enter__(self) -> "HDF5RunWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"HDF5RunWriter for {self.path} is closed")

    # -- the work inside the files ----------------------------------------------------

    def _write_rank_piece(self, index: int, time: float, fields: dict[str, np.ndarray]):
        """Write this rank's rows into ``h5/rank_NNNNN.h5``; return (n, spec)."""
        n, spec = describe_fields(fields)
        name = f"snapshots/{snapshot_name(index)}"
        with open_unlocked(self.run_dir / rank_file_name(self.comm.rank), "a") as f:
            if name in f:
                del f[name]
            if n > 0:
                group = f.create_group(name)
                group.attrs["time"] = float(time)
                for field, values in fields.items():
                    group.create_dataset(field, data=np.ascontiguousarray(values))
        return n, spec

    def _link_snapshot(self, f, index: int, time: float, descriptions, *, write):
        """Rank 0: make the virtual datasets of one snapshot over the rank files."""
        spec = agreed_spec(descriptions)
        counts = np.array([n for n, _ in descriptions], dtype=np.int64)
        group = _new_snapshot_group(f, index, time, counts)
        for field, (dtype, shape) in spec.items():
            layout = _virtual_layout(index, field, dtype, shape, counts)
            group.create_virtual_dataset(field, layout, fillvalue=_missing_value(dtype))
        _append_snapshot_index(f, index, time, write)

    def _write_collective(self, f, index, time, descriptions, fields, *, write):
        """All ranks: create every dataset of one snapshot, then write this rank's slice."""
        spec = agreed_spec(descriptions)
        counts = np.array([n for n, _ in descriptions], dtype=np.int64)
        start = int(counts[: self.comm.rank].sum())
        stop = start + int(counts[self.comm.rank])
        group = _new_snapshot_group(f, index, time, counts)
        for field, (dtype, shape) in spec.items():
            dataset = group.create_dataset(field, shape=(int(counts.sum()),) + shape, dtype=dtype)
            if stop > start:
                dataset[start:stop] = np.ascontiguousarray(fields[field])
        _append_snapshot_index(f, index, time, write)

    def _append_samples(self, f, time, surface_height, gauge_height, *, write):
        if "surface/time" not in f:
            raise ValueError("append_samples: the writer was made without surface_x or gauge_x")
        for name, values in (("surface/height", surface_height), ("gauges/height", gauge_height)):
            if values is not None and name not in f:
                raise ValueError(f"append_samples: {name} given but the file has no {name}")
            if values is not None and np.shape(values) != f[name].shape[1:]:
                raise ValueError(f"{name} row must have shape {f[name].shape[1:]}, "
                                 f"got {np.shape(values)}")
        _append_row(f["surface/time"], time, write)
        for name, values in (("surface/height", surface_height), ("gauges/height", gauge_height)):
            if name in f:
                _append_row(f[name], values, write)


# -- helpers on open files ------------------------------------------------------------

def _set_attrs(obj: h5py.HDFObject, attrs: dict) -> None:
    for key, value in attrs.items():
        obj.attrs[key] = value


HISTORY_KEYS = ("cards", "commit", "devices")
"""/meta attributes that keep every value a restarted run has had (provenance.with_history): a 2-rank run
restarted on one rank has devices "cpu,cpu, then cpu", not the last session's "cpu" alone."""


def _with_history(old: h5py.AttributeManager, header: dict) -> dict:
    """``header`` with each HISTORY_KEYS value joined to the run's earlier one (a restart)."""
    out = dict(header)
    for key in HISTORY_KEYS:
        before = old.get(key)
        if key in out and before is not None:
            out[key] = with_history(before.decode() if isinstance(before, bytes) else str(before), out[key])
    return out


def _set_meta(f: h5py.File, attrs: dict, *, write) -> None:
    _set_attrs(f.require_group("meta"), attrs)


def _snapshot_groups(f: h5py.File) -> dict[str, h5py.Group]:
    snaps = f.get("snapshots", {})
    return {name: snaps[name] for name in snaps if isinstance(snaps[name], h5py.Group)}


def _drop_snapshots_after(f: h5py.File, restart_time: float) -> list[str]:
    """Delete the snapshot groups with attribute ``time`` > restart_time; return their names."""
    dropped = [name for name, group in _snapshot_groups(f).items()
               if group.attrs.get("time", -np.inf) > restart_time]
    for name in dropped:
        del f["snapshots"][name]
    return dropped


def _keep_rows(dataset: h5py.Dataset, keep: np.ndarray, write: bool) -> None:
    """Shrink a 1-D dataset to the rows where ``keep`` is True."""
    values = dataset[:][keep]
    dataset.resize(len(values), axis=0)
    if write and len(values):
        dataset[:] = values


def _new_snapshot_group(f: h5py.File, index: int, time: float, counts: np.ndarray) -> h5py.Group:
    """Create ``/snapshots/SSSSSSSS`` (replacing an older one) with its attributes."""
    name = snapshot_name(index)
    if name in f["snapshots"]:
        del f["snapshots"][name]
    group = f["snapshots"].create_group(name)
    group.attrs["time"] = time
    group.attrs["rank_counts"] = counts
    return group


def _append_snapshot_index(f: h5py.File, index: int, time: float, write: bool) -> None:
    """Append (time, index) to ``/snapshots/times`` and ``/steps``, replacing an older entry."""
    steps = f["snapshots/steps"]
    keep = steps[:] != index
    if not keep.all():
        _keep_rows(f["snapshots/times"], keep, write)
        _keep_rows(steps, keep, write)
    _append_row(f["snapshots/times"], time, write)
    _append_row(steps, int(index), write)


def _missing_value(dtype: str):
    """What a virtual dataset reads where its piece is missing: NaN, or -1 for integer fields (rank, gid)."""
    kind = np.dtype(dtype).kind
    return np.nan if kind == "f" else (-1 if kind == "i" else None)


def _virtual_layout(index: int, field: str, dtype: str, shape: tuple,
                    counts: np.ndarray) -> h5py.VirtualLayout:
    """Join the ranks' rows of one field; a rank with 0 rows contributes nothing."""
    total = int(counts.sum())
    layout = h5py.VirtualLayout(shape=(total,) + shape, dtype=dtype)
    start = 0
    source_name = f"snapshots/{snapshot_name(index)}/{field}"
    for rank, n in enumerate(int(c) for c in counts):
        if n > 0:
            source = h5py.VirtualSource(rank_file_name(rank), source_name, shape=(n,) + shape,
                                        dtype=dtype)
            layout[start:start + n] = source
        start += n
    return layout


def _rank_files_from(run_dir: Path, first_rank: int) -> list[Path]:
    """Return the existing ``h5/rank_NNNNN.h5`` with NNNNN >= first_rank."""
    files = sorted((run_dir / "h5").glob("rank_*.h5"))
    return [p for p in files if p.stem[5:].isdigit() and int(p.stem[5:]) >= first_rank]


def _remove_stale_rank_files(run_dir: Path, n_ranks: int) -> None:
    for stale in _rank_files_from(run_dir, n_ranks):
        stale.unlink()
        logger.info("removed %s left by an earlier run with more ranks", stale)
