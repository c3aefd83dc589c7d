"""Halo check: fill drho with rank + 1, exchange, and compare every ghost with
what the other ranks own within delta of this slab (wrapped into one y period);
then a refresh on rank 0 that expects one row more from its neighbour than it
sent must fail naming that rank (MPI's buffers take a short message silently).
Exits non-zero (assertion) on any mismatch."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from distsph.runtime import init_warp  # noqa: E402

init_warp()
from distsph.decomp.distributor import Distributor  # noqa: E402
from distsph.solver import Solver  # noqa: E402
from helpers import dam_break  # noqa: E402


def main():
    cfg = dam_break(numerics={"precision": "float64"})
    dist = Distributor()
    s = Solver(cfg, dist, "cpu")
    s.populate()
    st = s.state
    n = st.n_own
    st["drho"].assign(np.full(st["drho"].shape[0], dist.rank + 1.0))
    s.prepare()
    delta, width = cfg.resolution.delta, cfg.width
    everyone = dist.allgather((st["gid"].numpy()[:n].copy(), st["x"].numpy()[:n].copy(), dist.rank))
    lo, hi = s.layout.bounds(dist.rank)
    expect = set()
    for gids, xs, r in everyone:
        if r != dist.rank:
            near = (xs[:, 0] >= lo - delta) & (xs[:, 0] < hi + delta)
            expect |= {(int(g), r + 1) for g in gids[near]}
    halo = slice(n, n + st.n_halo)
    got = set(zip(st["gid"].numpy()[halo].tolist(), st["drho"].numpy()[halo].astype(int).tolist()))
    assert got == expect, f"rank {dist.rank}: halo differs ({len(got)} vs {len(expect)})"
    assert st.n_halo == len(expect)
    # every slot (owned and halo) lies in one y period: the neighbour loops shift by whole widths
    y = st["x"].numpy()[: st.n_total, 1]
    assert st.n_total == n + st.n_halo and np.all((y >= 0.0) & (y < width))
    _short_refresh_fails(s.halo, st, dist.rank)
    print(f"rank {dist.rank}: {n} owned, {st.n_halo} halo: ok")


def _short_refresh_fails(halo, st, rank):
    if rank == 0:
        r = halo.neighbours[0]
        slot, count = halo._recv_slots[r]
        halo._recv_slots[r] = (slot, count + 1)  # room for one row more than rank r sends
        st.reserve(st.n_own, st.n_total + 1)
        try:
            halo.refresh(st, "grad")
        except RuntimeError as e:
            assert f"from rank {r}" in str(e) and f"({count + 1} rows)" in str(e), e
        else:
            raise AssertionError("a short halo message was taken")
        halo._recv_slots[r] = (slot, count)
    else:
        halo.refresh(st, "grad")  # the neighbours' messages are whole


if __name__ == "__main__":
    main()
