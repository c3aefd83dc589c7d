"""A fluid block pushed along x through the slab cuts (no walls, no gravity).

Rank 0 saves the global-id set before and after and the number of crossings.
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from distsph.runtime import init_warp  # noqa: E402

init_warp()
from distsph.decomp.distributor import Distributor  # noqa: E402
from distsph.decomp.layout import SlabLayout  # noqa: E402
from distsph.solver import Solver  # noqa: E402
from helpers import tank  # noqa: E402


def main():
    cfg = tank(domain={"length": 0.6, "n_y": 1}, physics={"walls": [], "gravity": 0.0, "sound_speed": 10.0},
               fluid=[{"x": [0.05, 0.2], "z": [0.05, 0.12]}])
    dist = Distributor()
    s = Solver(cfg, dist, "cpu", layout=SlabLayout((0.12, 0.18), cfg.domain.length))
    s.populate()
    st = s.state
    v = np.zeros((st.n_own, 3))
    v[:, 0] = 2.0  # m/s: about 0.1 m in 350 steps, through both cuts
    st["v"].assign(np.concatenate([v, st["v"].numpy()[st.n_own:]]).astype(st["v"].numpy().dtype))
    gid_start = dist.comm.gather(st["gid"].numpy()[: st.n_own].copy(), root=0)
    owner = {}
    crossings = 0
    for _ in range(350):
        s.step()
        mine = st["gid"].numpy()[: st.n_own]
        new = dist.comm.allgather(mine)
        now = {int(g): r for r, gids in enumerate(new) for g in gids}
        crossings += sum(1 for g, r in now.items() if owner.get(g, r) != r)
        owner = now
    gid_end = dist.comm.gather(st["gid"].numpy()[: st.n_own].copy(), root=0)
    if dist.rank == 0:
        np.savez(sys.argv[1], gid_start=np.concatenate(gid_start), gid_end=np.concatenate(gid_end),
                 crossings=crossings)


if __name__ == "__main__":
    main()
