"""Two-rank scenario of distsph.io, started by tests/test_io.py under ``mpiexec -n 2``.

``python io_two_rank.py OUT [per-rank|collective]`` writes ``OUT/run`` (VTK series,
run.h5, checkpoints) with rank 0 owning no particle at step 10 and rank 1 none at
step 20, checks inside the ranks what only the ranks can check (checkpoint round trips,
errors raised on every rank), and writes ``OUT/checks_rank<r>.json`` listing the checks
passed. The test process then reads the files back serially. Importing this module
(the test does, for ``particles``) starts no MPI.
"""

from __future__ import annotations

import json
import sys
import traceback
from pathlib import Path

import numpy as np

STEPS = (0, 10, 20)
TIMES = {0: 0.0, 10: 0.125, 20: 0.25}
COUNTS = {0: (5, 7), 10: (0, 12), 20: (9, 0)}   # step -> (rank 0, rank 1) particles
SURFACE_X = np.linspace(0.05, 0.95, 10)          # [m]
GAUGE_X = np.array([0.25, 0.75])                 # [m]
SAMPLE_TIMES = (0.0, 0.05, 0.1, 0.15)            # [s]
CONFIG = '[case]\nname = "two-rank io test"\n'
MAX_PIECE = 10240 + 5 * 60                       # 5 rows of 60 bytes per piece


def particles(step: int, rank: int) -> dict[str, np.ndarray]:
    """The particles rank ``rank`` owns at ``step``: slab x in [0.5 rank, 0.5 rank + 0.5)."""
    n = COUNTS[step][rank]
    rng = np.random.default_rng(100 * step + rank)
    position = rng.random((n, 3)) * [0.5, 0.1, 0.3] + [0.5 * rank, 0.0, 0.0]
    first_gid = 1000 * step + sum(COUNTS[step][:rank])
    return {
        "position": position,
        "velocity": rng.normal(size=(n, 3)).astype(np.float32),
        "density": 1000.0 + rng.random(n),
        "pressure": rng.random(n).astype(np.float32) * 100.0,
        "rank": np.full(n, rank, dtype=np.int32),
        "gid": np.arange(first_gid, first_gid + n, dtype=np.int64),
    }


def all_particles(step: int) -> dict[str, np.ndarray]:
    """Both ranks' particles at ``step``, rank 0's rows first."""
    parts = [particles(step, rank) for rank in (0, 1)]
    return {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}


def surface_row(k: int) -> np.ndarray:
    """Rank 0's surface heights [m] at sample k (a NaN marks an empty cell)."""
    row = 0.3 + 0.01 * k * np.sin(SURFACE_X)
    row[3] = np.nan
    return row


class Checks:
    """Collects the names of passed checks; a failed one raises AssertionError."""

    def __init__(self):
        self.passed: list[str] = []

    def __call__(self, name: str, condition: bool) -> None:
        if not condition:
            raise AssertionError(f"check failed: {name}")
        self.passed.append(name)


def same_fields(a: dict, b: dict) -> bool:
    """True when both dicts hold the same arrays: keys, dtypes, shapes, values, order."""
    return a.keys() == b.keys() and all(
        a[k].dtype == b[k].dtype and a[k].shape == b[k].shape and np.array_equal(a[k], b[k])
        for k in a)


def write_outputs(run: Path, comm, mode: str) -> None:
    from distsph.io.hdf5 import HDF5RunWriter
    from distsph.io.vtk import VTKSeriesWriter

    rank = comm.rank
    vtk = VTKSeriesWriter(run, comm)
    h5 = HDF5RunWriter(
        run, comm, mode=mode,
        metadata={"version": "test", "n_ranks": comm.size, "devices": "cpu,cpu",
                  "config_toml": CONFIG},
        surface_attrs={"dx": 0.01, "delta": 0.1, "length": 1.0, "sample_interval": 0.05},
        surface_x=SURFACE_X if rank == 0 else None, gauge_x=GAUGE_X if rank == 0 else None)
    for step in STEPS:
        vtk.write(step, TIMES[step], particles(step, rank))
        h5.write_snapshot(step, TIMES[step], particles(step, rank))
    for k, time in enumerate(SAMPLE_TIMES):
        if rank == 0:
            h5.append_samples(time, surface_row(k), np.array([k, -k], dtype=float))
        else:  # only rank 0's arrays count
            h5.append_samples(-1.0, np.full(len(SURFACE_X), -9.0), None)
    h5.update_metadata(wall_time_s=1.5 if rank == 0 else -1.0)
    h5.close()


def check_checkpoints(run: Path, out: Path, comm, check: Checks) -> None:
    from mpi4py import MPI

    from distsph.io.checkpoint import latest_checkpoint, read_checkpoint, write_checkpoint
    from distsph.io._collective import CollectiveIOError

    rank = comm.rank
    scalars = {"dt": 1.25e-4, "n_steps": 10, "origin": np.array([0.0, 0.5, 1.0])}
    for step in (10, 20):
        path = write_checkpoint(run, comm, step=step, time=TIMES[step],
                                fields=particles(step, rank), scalars=scalars,
                                config_toml=CONFIG, max_piece_bytes=MAX_PIECE)
    check("latest is step 20", latest_checkpoint(run) == path)
    for step in (10, 20):
        fields, got, config = read_checkpoint(run / "checkpoints" / f"ckpt_{step:08d}", comm)
        check(f"same-rank read step {step} exact", same_fields(fields, particles(step, rank)))
        check(f"scalars step {step}", got["dt"] == 1.25e-4 and got["n_steps"] == 10
              and np.array_equal(got["origin"], scalars["origin"]) and got["step"] == step)
        check(f"config step {step}", config == CONFIG)

    broken = particles(10, rank)
    if rank == 1:  # h5py cannot store object arrays: rank 1 fails mid-write
        broken["pressure"] = broken["pressure"].astype(object)
    try:
        write_checkpoint(run, comm, step=30, time=0.375, fields=broken, scalars=scalars,
                         config_toml=CONFIG, max_piece_bytes=MAX_PIECE)
        check("interrupted write raises on every rank", False)
    except CollectiveIOError:
        check("interrupted write raises on every rank", True)
    check("previous checkpoint still latest", latest_checkpoint(run) == path)
    fields, _, _ = read_checkpoint(latest_checkpoint(run), comm)
    check("previous checkpoint loads", same_fields(fields, particles(20, rank)))

    # 1 rank -> 2 ranks: rank 0 alone writes every particle, both read their slab.
    serial = out / "serial_run"
    if rank == 0:
        write_checkpoint(serial, MPI.COMM_SELF, step=5, time=0.0, fields=all_particles(0),
                         scalars={}, config_toml=CONFIG)
    comm.Barrier()
    ckpt = latest_checkpoint(serial)
    def mine(piece):  # the rank's slab [0.5 rank, 0.5 rank + 0.5) in x
        x = piece["position"][:, 0]
        return (x >= 0.5 * rank) & (x < 0.5 * rank + 0.5)

    fields, _, _ = read_checkpoint(ckpt, comm, select=mine)
    check("1->2 ranks by slab", same_fields(fields, particles(0, rank)))
    try:
        read_checkpoint(ckpt, comm)
        check("1->2 ranks without select raises", False)
    except ValueError:
        check("1->2 ranks without select raises", True)


def main(out: Path, mode: str) -> None:
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    check = Checks()
    try:
        run = out / "run"
        write_outputs(run, comm, mode)
        check("outputs written", True)
        if mode == "per-rank":
            check_checkpoints(run, out, comm, check)
        comm.Barrier()
    except Exception:  # noqa: BLE001 - abort every rank rather than hang the test
        traceback.print_exc()
        sys.stderr.flush()
        comm.Abort(1)
    (out / f"checks_rank{comm.rank}.json").write_text(json.dumps(check.passed))


if __name__ == "__main__":
    main(Path(sys.argv[1]), sys.argv[2] if len(sys.argv) > 2 else "per-rank")
