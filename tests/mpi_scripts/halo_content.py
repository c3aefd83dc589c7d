"""Halo check: fill drho with rank + 1, exchange, and compare every ghost with
what the other ranks own within delta of this slab (periodic images included).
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
    # images: of owned and halo particles, shifted by whole widths, carrying the source's data
    img = slice(n + st.n_halo, st.n_total)
    src = st["src"].numpy()[img]
    x, xs = st["x"].numpy()[img], st["x"].numpy()[src]
    shift = (x[:, 1] - xs[:, 1]) / width
    assert np.allclose(shift, np.round(shift)) and np.all(np.round(shift) != 0)
    assert np.all((x[:, 1] > -delta) & (x[:, 1] < width + delta))
    np.testing.assert_array_equal(st["drho"].numpy()[img], st["drho"].numpy()[src])
    assert (src >= n).any() == (st.n_halo > 0), "halo particles must have images too"
    print(f"rank {dist.rank}: {n} owned, {st.n_halo} halo, {st.n_img} images: ok")


if __name__ == "__main__":
    main()
