"""The particle-approximation error of the Gaussian kernel against its width, at one particle spacing.

    python benchmarks/kernel_width.py [--dx 0.0079] [--neighbours 20 30 40 60 80] [--device cpu]

Builds a 2D tank of still water (0.6 m by H = 0.103 m, the hydrostatic start of
``geometry.py``) at one spacing dx for each neighbour count N (delta =
dx sqrt(N / pi), h = delta / 3), evaluates the derivatives once and prints the
vertical acceleration the fluid should not have (a_z = 0 at rest; the pressure
gradient should carry gravity exactly), in units of g, over the middle third of
the tank: in the deep interior (more than delta from the bottom and the
surface) and over the whole depth. The deep-interior value is the lattice
error of the kernel sums (SCHEME.md's kernel; its Fourier transform falls as
exp(-k^2 h^2 / 4), so the error at the lattice wavenumber 2 pi / dx is about
exp(-pi^2 (h / dx)^2)); near the surface the truncated support adds its own
error, which grows with delta. Mirrored walls, so the bottom has full support.
Prints a Markdown table; docs/results/wide_kernel/ quotes it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from distsph.config import config_from_dict  # noqa: E402
from distsph.decomp.distributor import Distributor  # noqa: E402
from distsph.geometry import build_particles  # noqa: E402
from distsph.solver import Solver  # noqa: E402

DEPTH, LENGTH = 0.103, 0.6


def tank(dx: float, n: int):
    delta = dx / np.sqrt(np.pi / n)
    return config_from_dict({
        "case": {"name": "kernel_width"},
        "domain": {"length": LENGTH, "height": 0.3, "n_y": 1, "dimension": 2},
        "resolution": {"delta": float(delta), "neighbours": n},
        "physics": {"periodic": [], "wall_model": "mirror"},
        "output": {"interval": 0.0, "sample_interval": 0.0},
        "fluid": [{"x": [0.0, LENGTH], "z": [0.0, DEPTH]}],
    })


def spurious(cfg, device: str, jitter: float = 0.0, seed: int = 1) -> dict[str, float]:
    """RMS a_z / g deep inside and over the depth, max |a_z| / g, of the still tank's first evaluation.

    ``jitter`` > 0 moves every particle by a uniform random offset of up to that many dx per axis (x, z),
    keeping it inside the tank, and gives it the hydrostatic density of its new height: the disordered
    arrangement a flow leaves, with the pressure field still exact.
    """
    s, g = Solver(cfg, Distributor(), device), cfg.physics.gravity
    fields = build_particles(cfg)
    if jitter > 0:
        rng = np.random.default_rng(seed)
        x, c2 = fields["x"], cfg.sound_speed**2
        # the start's still level [m], from its hydrostatic density
        level = float(np.mean(x[:, 2] + fields["drho"] * c2 / (cfg.physics.rho0 * g)))
        for axis in (0, 2):
            x[:, axis] += jitter * cfg.dx * rng.uniform(-1.0, 1.0, x.shape[0])
        x[:, 0] = np.clip(x[:, 0], 0.05 * cfg.dx, LENGTH - 0.05 * cfg.dx)
        x[:, 2] = np.clip(x[:, 2], 0.05 * cfg.dx, None)
        fields["drho"] = (cfg.physics.rho0 * g * (level - x[:, 2]) / c2).astype(fields["drho"].dtype)
    s.load(fields)
    s.evaluate()
    host = s.state.owned_numpy(("x", "acc"))
    x, az = host["x"], host["acc"][:, 2] / g
    middle = (x[:, 0] > LENGTH / 3) & (x[:, 0] < 2 * LENGTH / 3)
    d = cfg.resolution.delta
    deep = middle & (x[:, 2] > d) & (x[:, 2] < DEPTH - d)
    rms = lambda m: float(np.sqrt(np.mean(az[m] ** 2)))  # noqa: E731
    return {"deep": rms(deep), "all": rms(middle), "max": float(np.abs(az[middle]).max()), "n": int(x.shape[0])}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dx", type=float, default=0.02 * np.sqrt(np.pi / 20), help="particle spacing [m]")
    ap.add_argument("--neighbours", type=int, nargs="+", default=[20, 30, 40, 60, 80])
    ap.add_argument("--jitter", type=float, nargs="+", default=[0.0, 0.1, 0.2],
                    help="random offsets of up to this many dx per axis (0: the lattice)")
    ap.add_argument("--device", default="cpu")
    a = ap.parse_args()
    from distsph.runtime import init_warp

    init_warp()  # Warp's banner and module-load lines at their quiet level, not inside the table
    print(f"still water, H = {DEPTH} m, dx = {a.dx * 1e3:.2f} mm, mirrored walls, device {a.device}\n")
    print("| jitter [dx] | N | delta [mm] | h/dx | particles | RMS a_z/g, deep | RMS a_z/g, whole depth "
          "| max abs(a_z)/g |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for jitter in a.jitter:
        for n in a.neighbours:
            cfg = tank(a.dx, n)
            r = spurious(cfg, a.device, jitter)
            d = cfg.resolution.delta
            print(f"| {jitter:g} | {n} | {d * 1e3:.2f} | {cfg.h / cfg.dx:.2f} | {r['n']} | {r['deep']:.2e} "
                  f"| {r['all']:.2e} | {r['max']:.2e} |", flush=True)


if __name__ == "__main__":
    main()
