"""Mechanical energy of runs against time, from their snapshots: where the dam-break energy goes.

    python benchmarks/energy_budget.py RUN_DIR [RUN_DIR ...] [--times 0.5 3 6 9]

For each run directory with snapshots in run.h5 (output.interval > 0) prints
E(t) - E(0) [J per metre of channel width], E = sum m |v|^2 / 2 + sum m g z, at
the snapshot nearest each time, and the mean rate between the last two times.
Masses: rho_0 dx^2 per particle in 2D, rho_0 dx^3 / (n_y dx) per metre in the
slab (the lattice's; the analysis needs only differences). The elastic energy
of the weakly compressible fluid (of order g^2 H^2 / (2 c_s^2) per unit mass,
a hundredth of the potential energy at M = 0.1) is left out. Prints a
Markdown table.
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

import h5py
import numpy as np


def energy_history(run_dir: Path, rho0: float = 1000.0, g: float = 9.81):
    """(times (n,), E - E(0) (n,) [J/m], the case) of a run's snapshots, or None without snapshots."""
    with h5py.File(run_dir / "run.h5", "r") as f:
        snaps = f.get("snapshots")
        keys = sorted(k for k in snaps.keys() if k.isdigit()) if snaps is not None else []
        if not keys:
            return None
        cfg = tomllib.loads(f["meta"].attrs["config_toml"])
        dx = float(f["surface"].attrs["dx"])
        m = rho0 * dx**2 if cfg["domain"]["dimension"] == 2 else rho0 * dx**2 / cfg["domain"]["n_y"]
        e = [m * (0.5 * np.sum(snaps[k]["velocity"][()] ** 2) + g * np.sum(snaps[k]["position"][()][:, 2]))
             for k in keys]
        return snaps["times"][()][: len(keys)], np.array(e) - e[0], cfg


def describe(cfg: dict) -> str:
    ph, t = cfg["physics"], cfg["time"]
    diffusion = ph["density_diffusion"] + ("" if ph["density_diffusion"] == "off" else f" xi {ph['xi']:g}")
    return f"{1e3 * cfg['resolution']['delta']:g} mm, {diffusion}, {ph['wall_model']} walls, CFL {t['cfl']:g}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dirs", nargs="+", type=Path)
    ap.add_argument("--times", type=float, nargs="+", default=[0.5, 3.0, 6.0, 9.0])
    args = ap.parse_args(argv)
    missing = [str(d) for d in args.run_dirs if not (d / "run.h5").is_file()]
    if missing:
        ap.error(f"no run.h5 in {', '.join(missing)} (give run directories)")
    head = " | ".join(f"E({t:g} s) - E(0)" for t in args.times)
    print(f"| run | setting | {head} | rate, last two [J/m/s] |")
    print("| --- | --- |" + " --- |" * (len(args.times) + 1))
    for d in args.run_dirs:
        hist = energy_history(d)
        if hist is None:
            print(f"| {d.name} | no snapshots |" + " |" * (len(args.times) + 1))
            continue
        t, e, cfg = hist
        picked = [(t[i], e[i]) for i in (int(np.argmin(np.abs(t - x))) for x in args.times)]
        cells = " | ".join(f"{v:.2f}" if abs(ts - x) < 0.26 else "(ended)" for (ts, v), x in zip(picked, args.times))
        (t0, e0), (t1, e1) = picked[-2], picked[-1]
        rate = (e1 - e0) / (t1 - t0) if t1 > t0 else float("nan")
        print(f"| {d.name} | {describe(cfg)} | {cells} | {rate:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
