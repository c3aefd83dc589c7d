"""The x-halo exchange alone, on two ranks: ``exchange`` then ``refresh("grad")`` of ROWS particles a side.

    mpiexec -n 2 python benchmarks/halo_bench.py [--rows 300,3000,30000] [--owned N] [--repeats R] [--device cpu]

Each rank owns N particles, ROWS of them within delta of the cut, so each sends ROWS rows of 9 columns
and ROWS gradients (float32) and receives as many. Every repeat starts after a barrier; the table gives
the median over repeats of the slower rank's wall time [ms] (what the step waits for). A measurement of
the messages' cost (pack, copy, MPI), not of a solver step: ``scaling.py`` gives the phases of a real one.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from distsph.runtime import init_warp  # noqa: E402

init_warp()
import warp as wp  # noqa: E402

from distsph.decomp.distributor import Distributor  # noqa: E402
from distsph.decomp.layout import SlabLayout  # noqa: E402
from distsph.halo.exchange import HaloExchange  # noqa: E402
from distsph.precision import Precision  # noqa: E402
from distsph.state import ParticleState  # noqa: E402

DELTA = 0.01  # [m]; the cut at x = 1 m of a 2 m tank


def make_state(rank: int, n_own: int, rows: int, device: str) -> ParticleState:
    """n_own particles in rank's metre, the last (rank 0) or first (rank 1) `rows` within DELTA of the cut."""
    rng = np.random.default_rng(rank)
    near = 1.0 + (rng.random(rows) - (1.0 if rank == 0 else 0.0)) * 0.99 * DELTA
    far = rank + (DELTA + rng.random(n_own - rows) * (1.0 - 2 * DELTA))
    x = np.zeros((n_own, 3))
    x[:, 0] = np.concatenate((far, near))
    st = ParticleState(device, Precision("float32"), n_own=n_own, cap_own=n_own, cap_all=n_own + rows + 16)
    st["x"].assign(np.concatenate((x, np.zeros((st.cap_all - n_own, 3)))))
    return st


def measure(dist, rows: int, n_own: int, repeats: int, device: str) -> float:
    st = make_state(dist.rank, n_own, rows, device)
    halo = HaloExchange(dist, SlabLayout.uniform(2, 2.0), DELTA)
    walls = []
    for _ in range(repeats + 2):  # two warm-up repeats (kernel loads, first allocations)
        dist.barrier()
        t0 = time.perf_counter()
        halo.exchange(st)
        halo.refresh(st, "grad")
        wp.synchronize_device(device)
        walls.append(dist.max(time.perf_counter() - t0))
    if st.n_halo != rows:
        raise RuntimeError(f"rank {dist.rank}: {st.n_halo} halo rows, expected {rows}")
    return float(np.median(walls[2:])) * 1e3


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", default="300,3000,30000", help="halo rows a side, comma separated (each <= --owned)")
    ap.add_argument("--owned", type=int, default=100_000, help="owned particles per rank")
    ap.add_argument("--repeats", type=int, default=50, help="timed exchanges per size (the median is printed)")
    ap.add_argument("--device", default="cpu", help="cpu or cuda:N")
    args = ap.parse_args()
    try:
        rows = [int(r) for r in args.rows.split(",")]
    except ValueError:
        rows = [-1]
    if min(rows) < 1 or max(rows) > args.owned or args.repeats < 1:
        ap.error(f"--rows {args.rows!r} --owned {args.owned} --repeats {args.repeats}: each row count a whole "
                 "number from 1 to --owned, repeats >= 1")
    dist = Distributor()
    if dist.size != 2:
        raise SystemExit(f"halo_bench.py runs on exactly 2 ranks (mpiexec -n 2), not {dist.size}")
    out = [(r, measure(dist, r, args.owned, args.repeats, args.device)) for r in rows]
    if dist.rank == 0:
        print(f"| halo rows a side | exchange + refresh [ms], median of {args.repeats}, slower rank |")
        print("| --- | --- |")
        for rows, ms in out:
            print(f"| {rows:,d} | {ms:.3f} |")


if __name__ == "__main__":
    main()
