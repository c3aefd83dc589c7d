"""Steps of case e (1.39 M particles, float32) launched eagerly, for Nsight Compute.

    python benchmarks/device/ncu_case_e.py STEPS [KEY=VALUE ...]
"""
import sys
from pathlib import Path
ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
from distsph.runtime import init_warp
wp = init_warp()
from distsph.config import load_case
from distsph.decomp.distributor import Distributor
from distsph.solver import Solver
cfg = load_case(ROOT / "cases" / "solitary_e.toml", ["numerics.graph=false", *sys.argv[2:]])
s = Solver(cfg, Distributor(), "cuda:0")
s.populate()
for _ in range(int(sys.argv[1]) if len(sys.argv) > 1 else 3):
    s.step()
wp.synchronize()
print("particles", s.n_global, "rows", (2 * s.cells.grid.ry + 1) * 5)
