"""Run a test case for a number of steps on however many ranks; rank 0 saves the result.

    python run_steps.py CASE STEPS PRECISION OUT.npz [uniform|balanced] [rebalance_every]

CASE is "still" or "dam" (tests/helpers.py), "partial" the still tank with water only in its
first 0.06 m (cut uniformly on 3 ranks, the last two own nothing), "dam_mirror" the dam break with mirrored walls,
"dam_wide" that with a wider kernel (N = 150 at the same dx) and the artificial viscosity.
The npz holds gid, x, v, drho of every particle (gathered), the dt of every step as seen by each rank, and the
owned counts per rank. The device is $DISTSPH_DEVICE (default cpu; benchmarks/gpu_check.py
runs this script on cuda and compares with a CPU result).
"""

import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from distsph.runtime import init_warp  # noqa: E402

init_warp()
from distsph.decomp.distributor import Distributor  # noqa: E402
from distsph.decomp.layout import SlabLayout  # noqa: E402
from distsph.solver import Solver  # noqa: E402
from helpers import dam_break, tank  # noqa: E402


def main():
    case, steps, precision, out = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
    layout_kind = sys.argv[5] if len(sys.argv) > 5 else "balanced"
    rebalance = int(sys.argv[6]) if len(sys.argv) > 6 else 0
    over = {"numerics": {"precision": precision}, "decomp": {"rebalance_every": rebalance, "rebalance_threshold": 0.0}}
    if case.endswith("_mirror"):
        case, over["physics"] = case[: -len("_mirror")], {"wall_model": "mirror"}
    if case.endswith("_wide"):  # N = 150 at the N = 70 spacing, mirrored walls, the artificial viscosity
        case, over["physics"] = case[: -len("_wide")], {"wall_model": "mirror", "viscosity": "artificial", "alpha": 0.05}
        over["resolution"] = {"delta": 0.02 * (150 / 70) ** (1 / 3), "neighbours": 150}
    if case == "partial":
        case, over["fluid"] = "still", [{"x": [0.0, 0.06], "z": [0.0, 0.103]}]
    cfg = (tank if case == "still" else dam_break)(**over)
    dist = Distributor()
    layout = SlabLayout.uniform(dist.size, cfg.domain.length) if layout_kind == "uniform" else None
    s = Solver(cfg, dist, os.environ.get("DISTSPH_DEVICE", "cpu"), layout=layout)
    s.populate()
    dts, counts = [], []
    for _ in range(steps):
        dts.append(s.step())
        s.maybe_rebalance()
        counts.append(s.state.n_own)
    host = s.state.owned_numpy(("gid", "x", "v", "drho"))
    parts = dist.comm.gather(host, root=0)
    all_dts = dist.comm.gather(np.array(dts), root=0)
    all_counts = dist.comm.gather(np.array(counts), root=0)
    if dist.rank == 0:
        merged = {k: np.concatenate([p[k] for p in parts]) for k in host}
        order = np.argsort(merged["gid"])
        np.savez(out, **{k: v[order] for k, v in merged.items()}, dts=np.stack(all_dts),
                 counts=np.stack(all_counts), dx=cfg.dx)


if __name__ == "__main__":
    main()
