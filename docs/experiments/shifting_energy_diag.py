"""Where the Fickian shift's energy goes (CPU diagnostic for particle_shifting_ale.patch; not part of distsph).

    git apply docs/experiments/particle_shifting_ale.patch
    [DIAG_ALE=1] [DIAG_ZCUT=0.02] CASE=soliton_2d_cpu_fit python docs/experiments/shifting_energy_diag.py T_END [KEY=VALUE ...]

Every 0.1 s of simulated time: PE - PE(0) and KE [J/m], the SPH volume sum m/rho against its start, the
median kernel sum Gamma of the bulk and of the bottom layer, and the work m g dr_z the shift itself did so
far in three regions: within delta of the local surface, within delta of the bottom, the rest (the bulk).
DIAG_ALE=1 adds the shift's divergence to the density; DIAG_ZCUT drops the vertical shift below that height.
"""
import os
import sys
import time
import numpy as np
from distsph.config import load_case
from distsph.decomp.distributor import Distributor
from distsph.geometry import build_particles
from distsph.solver import Solver

t_end = float(sys.argv[1]); sets = sys.argv[2:]
cfg = load_case(f"cases/{os.environ.get('CASE', 'soliton_2d_cpu')}.toml",
                ["physics.shifting=fickian", "physics.wall_model=mirror"] + sets)
s = Solver(cfg, Distributor(), "cpu"); s.load(build_particles(cfg))
g = cfg.physics.gravity; delta = cfg.resolution.delta
acc = {"surface": 0.0, "bottom": 0.0, "bulk": 0.0}
t, n, t0, nxt = 0.0, 0, time.time(), 0.0
def pe(st): return float((st["mass"] * g * st["x"][:, 2]).sum())
def ke(m, v): return float((0.5 * m * (v ** 2).sum(1)).sum())
st = s.state.owned_numpy(("x", "mass", "drho")); pe0 = pe(st)
rho0 = cfg.physics.rho0; vol0 = float((st["mass"] / (rho0 + st["drho"])).sum())
while t < t_end:
    t += s.step(); n += 1
    x = s.state["x"].numpy()[: s.state.n_own]; m = s.state["mass"].numpy()[: s.state.n_own]
    dr = s.state["shift"].numpy()[: s.state.n_own] if "shift" in s.state.arrays else np.zeros_like(x); v = s.state["v"].numpy()[: s.state.n_own]
    # local surface: the highest particle within delta in x
    bins = np.floor(x[:, 0] / delta).astype(int); top = np.full(bins.max() + 2, -1.0)
    np.maximum.at(top, bins, x[:, 2]); topn = np.maximum(top, np.maximum(np.roll(top, 1), np.roll(top, -1)))
    depth = topn[bins] - x[:, 2]
    reg = np.where(depth < delta, 0, np.where(x[:, 2] < delta, 1, 2))
    w = m * g * dr[:, 2]
    for k, name in enumerate(acc):
        acc[name] += float(w[reg == k].sum())
    if t >= nxt:
        gam = s.state.arrays["gamma"].numpy()[: s.state.n_own] if "gamma" in s.state.arrays else np.zeros(len(x))
        print(f"   gamma bulk median {np.median(gam[reg == 2]):.5f} bottom {np.median(gam[reg == 1]):.5f}", flush=True)
        dv = float((m / (rho0 + s.state.arrays["drho"].numpy()[: s.state.n_own])).sum()) / vol0 - 1
        print(f"t={t:.3f} step={n} PE-PE0={pe({'x': x, 'mass': m}) - pe0:+.4f} KE={ke(m, v):.4f} J/m dV/V={dv:+.2e}  shift-work " +
              " ".join(f"{k}={v:+.4f}" for k, v in acc.items()) + f"  wall {time.time() - t0:.0f}s", flush=True)
        nxt += 0.1
