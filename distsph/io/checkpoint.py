"""Restart data in plain HDF5 (never pickle): ``RUN_DIR/checkpoints/ckpt_SSSSSSSS/``.

One checkpoint folder holds::

    rank_NNNNN_piece_PPPP.h5   rank NNNNN's rows PPPP-th slice: one dataset per field,
                               attributes rank, piece, start (first row), rows, step
    manifest.h5                rank 0: attributes format, n_ranks, step, time [s],
                               n_rows; datasets config_toml (str), rank_rows (n_ranks,),
                               pieces/rank, pieces/file, pieces/rows (one entry per piece,
                               in rank then row order); group scalars (one dataset each)

Each piece holds at most ``max_piece_bytes`` (16 MiB by default, HDF5 overhead
included). The folder is written as ``checkpoints/.tmp_SSSSSSSS/``; rank 0 writes the
manifest after every rank's pieces are closed and then renames the folder into place,
so a crash mid-write leaves ``.tmp_*`` behind and the previous checkpoint intact. A
``ckpt_*`` folder is therefore whole when written; one that is not (a piece missing,
truncated, or of another step: an incomplete copy, a file put back from elsewhere) is
named by :func:`checkpoint_problem`, and a restart refuses to skip it silently.
Fields are the solver's particle arrays (position m, velocity m/s, density kg/m^3,
pressure Pa, rank, gid, and whatever else the integrator needs), all with the same
leading dimension n (n may be 0).
"""

from __future__ import annotations

import logging
import os
import shutil
from pathlib import Path
from typing import Callable

import h5py
import numpy as np

from ._collective import run_each, run_on_all, run_on_root
from .hdf5 import describe_fields, open_unlocked

logger = logging.getLogger(__name__)

FORMAT = "distsph-checkpoint-1"
MANIFEST = "manifest.h5"


def checkpoint_name(step: int) -> str:
    """Return ``ckpt_SSSSSSSS`` for a step number."""
    return f"ckpt_{int(step):08d}"


def _step_of(folder: Path) -> int | None:
    tail = folder.name[len("ckpt_"):]
    return int(tail) if folder.name.startswith("ckpt_") and tail.isdigit() else None


def _fsync(path: Path) -> None:
    """Flush a file or folder to stable storage (best effort: some file systems refuse)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


# -- writing ----------------------------------------------------------------------------

def write_checkpoint(run_dir: str | os.PathLike, comm, *, step: int, time: float,
                     fields: dict[str, np.ndarray], scalars: dict, config_toml: str,
                     max_piece_bytes: int = 16 * 2**20, keep: int = 2) -> Path:
    """Write ``RUN_DIR/checkpoints/ckpt_SSSSSSSS/`` and return its path (on every rank).

    step: step number; time: simulated time [s]; fields: this rank's particle arrays
    (n may be 0); scalars: name -> int, float, str or array (dt, counters...);
    config_toml: the resolved case. Keeps the newest ``keep`` checkpoints and removes
    any with a later step (they belong to a timeline abandoned by a restart).
    Collective; raises ``CollectiveIOError`` on every rank if any rank failed.
    """
    root = Path(run_dir) / "checkpoints"
    tmp = root / f".tmp_{int(step):08d}"
    final = root / checkpoint_name(step)
    run_on_root(comm, _fresh_folder, tmp)
    pieces = run_on_all(comm, _write_pieces, tmp, comm.rank, fields, max_piece_bytes, int(step))
    run_on_root(comm, _finish, tmp, final, pieces,
                dict(step=int(step), time=float(time), scalars=scalars, config_toml=config_toml))
    run_on_root(comm, _prune, root, int(step), keep)
    return final


def _fresh_folder(folder: Path) -> None:
    shutil.rmtree(folder, ignore_errors=True)  # left by an interrupted attempt
    folder.mkdir(parents=True)


def _rows_per_piece(spec: dict, max_piece_bytes: int) -> int:
    """Rows that fit in one piece of at most ``max_piece_bytes`` bytes."""
    row_bytes = sum(np.dtype(dt).itemsize * int(np.prod(shape)) for dt, shape in spec.values())
    budget = max_piece_bytes - (4096 + 1024 * len(spec))  # HDF5 headers, measured < this
    if budget < max(row_bytes, 1):
        raise ValueError(f"max_piece_bytes = {max_piece_bytes} cannot hold one row "
                         f"({row_bytes} bytes + HDF5 overhead)")
    return max(1, budget // max(row_bytes, 1))


def _write_pieces(folder: Path, rank: int, fields: dict[str, np.ndarray],
                  max_piece_bytes: int, step: int) -> list[tuple[int, str, int]]:
    """Write this rank's rows as pieces; return [(rank, file name, rows)] (at least one)."""
    n, spec = describe_fields(fields)
    per_piece = _rows_per_piece(spec, max_piece_bytes)
    folder.mkdir(parents=True, exist_ok=True)  # rank 0 made it; a stale client cache may lag
    pieces = []
    for piece, start in enumerate(range(0, max(n, 1), per_piece)):
        rows = min(per_piece, n - start) if n else 0
        name = f"rank_{rank:05d}_piece_{piece:04d}.h5"
        with h5py.File(folder / name, "w") as f:
            f.attrs.update(rank=rank, piece=piece, start=start, rows=rows, step=step)
            for field, values in fields.items():
                f.create_dataset(field, data=np.ascontiguousarray(values[start:start + rows]))
        _fsync(folder / name)
        pieces.append((rank, name, rows))
    return pieces


def _finish(tmp: Path, final: Path, rank_pieces: list, info: dict) -> None:
    """Rank 0: write the manifest, then move the folder into place."""
    pieces = [piece for per_rank in rank_pieces for piece in per_rank]
    _write_manifest(tmp / MANIFEST, len(rank_pieces), pieces, info)
    _fsync(tmp)
    old = final.with_name(f".old_{final.name}")
    if final.exists():  # the same step written again: swap, then delete the old one
        shutil.rmtree(old, ignore_errors=True)
        os.rename(final, old)
    os.rename(tmp, final)
    _fsync(final.parent)
    shutil.rmtree(old, ignore_errors=True)
    logger.info("checkpoint %s: step %d, t = %g s, %d rows in %d pieces", final,
                info["step"], info["time"], sum(p[2] for p in pieces), len(pieces))


def _write_manifest(path: Path, n_ranks: int, pieces: list, info: dict) -> None:
    rank_rows = np.zeros(n_ranks, dtype=np.int64)
    for rank, _, rows in pieces:
        rank_rows[rank] += rows
    with h5py.File(path, "w") as f:
        f.attrs.update(format=FORMAT, n_ranks=n_ranks, step=info["step"], time=info["time"],
                       n_rows=int(rank_rows.sum()))
        f.create_dataset("config_toml", data=info["config_toml"], dtype=h5py.string_dtype())
        f.create_dataset("rank_rows", data=rank_rows)
        f.create_dataset("pieces/rank", data=np.array([p[0] for p in pieces], dtype=np.int32))
        f.create_dataset("pieces/file", data=[p[1] for p in pieces], dtype=h5py.string_dtype())
        f.create_dataset("pieces/rows", data=np.array([p[2] for p in pieces], dtype=np.int64))
        scalars = f.create_group("scalars")
        for name, value in info["scalars"].items():
            scalars.create_dataset(name, data=value)
    _fsync(path)


def _prune(root: Path, step: int, keep: int) -> None:
    """Rank 0: keep the newest ``keep`` complete checkpoints up to ``step``; drop later ones, incomplete ones
    older than the newest (a restart skipped them: kept, they pushed a complete one out of the ``keep``)
    and debris."""
    folders = sorted((p for p in root.iterdir() if p.is_dir() and _step_of(p) is not None),
                     key=_step_of, reverse=True)
    later = [p for p in folders if _step_of(p) > step]
    upto = [p for p in folders if _step_of(p) <= step]
    broken = [p for p in upto[1:] if checkpoint_problem(p, deep=False) is not None]  # upto[0]: just written
    older = [p for p in upto if p not in broken][max(keep, 1):] + broken
    debris = [p for p in root.glob(".tmp_*") if p.name != f".tmp_{step:08d}"]
    for folder in later + older + debris + list(root.glob(".old_*")):
        shutil.rmtree(folder, ignore_errors=True)
        logger.info("removed checkpoint folder %s", folder)


# -- finding and reading ----------------------------------------------------------------

def read_manifest(path: str | os.PathLike) -> dict:
    """Return a checkpoint folder's manifest: n_ranks, step, time [s], n_rows,
    pieces [(rank, file, rows)], scalars, config_toml. Raises OSError or KeyError.
    """
    with h5py.File(Path(path) / MANIFEST, "r") as f:
        if f.attrs["format"] != FORMAT:
            raise KeyError(f"unknown checkpoint format {f.attrs['format']!r}")
        pieces = list(zip(f["pieces/rank"][:].tolist(), f["pieces/file"].asstr()[:].tolist(),
                          f["pieces/rows"][:].tolist()))
        info = {key: f.attrs[key].item() for key in ("n_ranks", "step", "time", "n_rows")}
        info.update(pieces=pieces, config_toml=f["config_toml"].asstr()[()],
                    scalars={name: _scalar(ds) for name, ds in f["scalars"].items()})
    return info


def _scalar(dataset: h5py.Dataset):
    value = dataset[()]
    if isinstance(value, bytes):
        return value.decode()
    return value.item() if dataset.shape == () else value


def latest_checkpoint(run_dir: str | os.PathLike, *, before: int | None = None,
                      warn: bool = True, deep: bool = True) -> Path | None:
    """Return the newest intact ``RUN_DIR/checkpoints/ckpt_*`` folder (of a step under
    ``before`` where given), or None.

    Ignores ``.tmp_*`` folders and folders that are not intact (:func:`checkpoint_problem`;
    each skipped one warned of, unless ``warn`` is False). Local (no communication): call
    it on one rank and broadcast, or on all where ``deep`` is False.
    """
    intact, skipped = checkpoint_search(run_dir, before=before, deep=deep)
    for folder, problem in skipped if warn else ():
        logger.warning("skipping checkpoint %s: %s", folder, problem)
    return intact


def checkpoint_search(run_dir: str | os.PathLike, *, before: int | None = None,
                      deep: bool = True) -> tuple[Path | None, list]:
    """(the newest intact ``ckpt_*`` folder of RUN_DIR, or None; [(folder, why)] for each newer one that is
    not intact, newest first). A restart refuses to go on while that list is not empty."""
    root = Path(run_dir) / "checkpoints"
    folders = sorted((p for p in root.iterdir() if p.is_dir() and _step_of(p) is not None
                      and (before is None or _step_of(p) < before)), key=_step_of, reverse=True) \
        if root.is_dir() else []
    skipped = []
    for folder in folders:
        problem = checkpoint_problem(folder, deep=deep)
        if problem is None:
            return folder, skipped
        skipped.append((folder, problem))
    return None, skipped


def checkpoint_problem(folder: Path, deep: bool = True) -> str | None:
    """Why a checkpoint folder cannot be restarted from, or None: its manifest unreadable, a piece missing;
    ``deep`` (one process of a job: it opens every piece) also a piece unreadable (truncated) or not the
    manifest's (another step, other rows)."""
    try:
        info = read_manifest(folder)
    except (OSError, KeyError, ValueError) as exc:
        return f"unreadable manifest ({exc})"
    if _step_of(folder) != info["step"]:  # a folder copied under another name: it would be taken as the newest
        return f"its name says step {_step_of(folder)}, its manifest step {info['step']}"
    missing = [name for _, name, _ in info["pieces"] if not (folder / name).is_file()]
    if missing:
        return f"missing pieces {missing}"
    for _, name, rows in info["pieces"] if deep else ():
        try:
            with open_unlocked(folder / name, "r") as f:
                step, got = int(f.attrs.get("step", info["step"])), int(f.attrs.get("rows", -1))
        except Exception as exc:  # noqa: BLE001 - h5py raises OSError, RuntimeError, KeyError...: all damage
            return f"piece {name} cannot be read ({exc})"
        if step != info["step"] or got != rows:
            return (f"piece {name} is not this checkpoint's: step {step}, {got} rows, where the manifest "
                    f"lists step {info['step']}, {rows} rows")
    return None


def read_checkpoint(path: str | os.PathLike, comm, *,
                    select: Callable[[dict], np.ndarray] | None = None):
    """Read a checkpoint; return (fields, scalars, config_toml) on every rank.

    Same rank count as written: each rank reads exactly its own rows, in stored order.
    Otherwise every rank reads every piece and keeps the rows where
    ``select(piece_fields) -> bool mask (rows,)`` is True (the caller passes "owned by
    my slab"); ``select`` is then required, and the ranks together must keep every row
    exactly once. ``scalars`` holds the written scalars plus ``step`` and ``time`` [s]
    (unless given). Collective; raises on every rank if any rank failed.
    """
    path = Path(path)
    info = run_on_root(comm, read_manifest, path)
    scalars = dict(info["scalars"])
    scalars.setdefault("step", info["step"])
    scalars.setdefault("time", info["time"])
    if comm.size == info["n_ranks"]:
        mine = [name for rank, name, _ in info["pieces"] if rank == comm.rank]
        fields = run_each(comm, _read_pieces, path, mine, None)
    else:
        if select is None:
            raise ValueError(f"checkpoint {path} was written by {info['n_ranks']} ranks, "
                             f"this run has {comm.size}: pass select= (rows owned here)")
        fields = run_each(comm, _read_pieces, path, [p[1] for p in info["pieces"]], select)
        _check_coverage(comm, fields, info["n_rows"])
    return fields, scalars, info["config_toml"]


def _read_piece(file: Path) -> dict[str, np.ndarray]:
    with h5py.File(file, "r") as f:
        return {name: ds[()] for name, ds in f.items()}


def _read_pieces(folder: Path, names: list[str], select) -> dict[str, np.ndarray]:
    """Concatenate the given pieces' rows, keeping those ``select`` marks (all if None)."""
    parts = []
    for name in names:
        piece = _read_piece(folder / name)
        if select is not None:
            rows = len(next(iter(piece.values()), ()))
            mask = np.asarray(select(piece), dtype=bool)
            if mask.shape != (rows,):
                raise ValueError(f"select must return a bool mask of shape ({rows},), "
                                 f"got {mask.shape}")
            piece = {key: values[mask] for key, values in piece.items()}
        parts.append(piece)
    if not parts:
        raise ValueError(f"no checkpoint pieces for this rank in {folder}")
    return {key: np.concatenate([part[key] for part in parts]) for key in parts[0]}


def _check_coverage(comm, fields: dict[str, np.ndarray], n_rows: int) -> None:
    """Raise ValueError on every rank unless the ranks kept n_rows rows in total. A count: a select that kept
    one row twice and dropped another would pass (the driver's select is a partition of x, lo <= x < hi)."""
    kept = len(next(iter(fields.values()), ()))
    total = sum(comm.allgather(kept))
    if total != n_rows:
        raise ValueError(f"select kept {total} rows over all ranks, the checkpoint has "
                         f"{n_rows}: every row must be owned by exactly one rank")
