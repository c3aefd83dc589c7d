"""Initial particles of a case: fluid blocks on one global lattice.

Decisions (SCHEME.md asks to decide and document them):

- Lattice: points at ((i + 1/2) dx, (j + 1/2) dx, (k + 1/2) dx) from the tank
  origin, so the first layer sits dx/2 = d_c from each wall (no initial
  overlap). A block takes the points whose centre lies in [x0, x1) x [z0, z1);
  a point already taken by an earlier block is skipped. A depth that is not a
  whole number of dx is therefore rounded to the nearest layer count
  (H/dx = 52.67 at delta = 5 mm fills 53 layers, 0.1037 m): ``filled_levels``
  reports what was filled, and the analysis reports the depth it used.
- Hydrostatic start: each block's still-water level is ``level`` if given,
  else the top of its filled lattice (n_z dx); p = rho_0 g (level - z) and
  rho = rho_0 + p / c_s^2 (the EOS), at rest.
- Mass: m_i = rho_i dx^3, so every particle starts with volume exactly dx^3.
- Global ids: block by block, x-major then z then y, computable per slab, so
  each rank builds only its own particles and ids agree for any rank count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BlockLattice:
    """Index ranges of one fluid block on the global lattice."""

    i0: int
    i1: int
    k0: int
    k1: int
    level: float

    @property
    def count_2d(self) -> int:
        return max(self.i1 - self.i0, 0) * max(self.k1 - self.k0, 0)


def _index_range(lo: float, hi: float, dx: float) -> tuple[int, int]:
    """Indices i with lo <= (i + 1/2) dx < hi."""
    return int(np.ceil(lo / dx - 0.5 - 1e-9)), int(np.ceil(hi / dx - 0.5 - 1e-9))


def block_lattices(cfg) -> list[BlockLattice]:
    dx = cfg.dx
    out = []
    for block in cfg.fluid:
        i0, i1 = _index_range(*block.x, dx)
        k0, k1 = _index_range(*block.z, dx)
        level = block.as_dict().get("level", k1 * dx)
        out.append(BlockLattice(i0, i1, k0, k1, level))
    return out


def count_particles(cfg) -> int:
    """Global particle count of a case, without building it."""
    ny = cfg.domain.n_y
    total = 0
    lats = block_lattices(cfg)
    for b, lat in enumerate(lats):
        i, k = np.meshgrid(np.arange(lat.i0, lat.i1), np.arange(lat.k0, lat.k1), indexing="ij")
        total += int(np.count_nonzero(_not_in_earlier(i.ravel(), k.ravel(), lats[:b]))) * ny
    return total


def _not_in_earlier(i, k, earlier) -> np.ndarray:
    keep = np.ones(i.shape, dtype=bool)
    for lat in earlier:
        keep &= ~((i >= lat.i0) & (i < lat.i1) & (k >= lat.k0) & (k < lat.k1))
    return keep


def filled_levels(cfg) -> list[float]:
    """Still-water level of each block [m] as filled by the lattice."""
    return [lat.level for lat in block_lattices(cfg)]


def build_particles(cfg, x_lo: float = -np.inf, x_hi: float = np.inf) -> dict[str, np.ndarray]:
    """Particles with lo <= x < hi: position, velocity, drho, mass, gid (host arrays)."""
    dx, ny = cfg.dx, cfg.domain.n_y
    g, rho0, cs = cfg.physics.gravity, cfg.physics.rho0, cfg.sound_speed
    lats = block_lattices(cfg)
    parts, base = [], 0
    for b, lat in enumerate(lats):
        i_all = np.arange(lat.i0, lat.i1)
        k_all = np.arange(lat.k0, lat.k1)
        i, k, j = (a.ravel() for a in np.meshgrid(i_all, k_all, np.arange(ny), indexing="ij"))
        keep = _not_in_earlier(i, k, lats[:b])
        local_id = np.cumsum(keep) - 1
        x = (i + 0.5) * dx
        mine = keep & (x >= x_lo) & (x < x_hi)
        z = (k[mine] + 0.5) * dx
        drho = rho0 * g * (lat.level - z) / cs**2
        y = np.zeros(z.shape) if cfg.dim == 2 else (j[mine] + 0.5) * dx
        parts.append({
            "x": np.stack([x[mine], y, z], axis=1),
            "drho": drho,
            "mass": (rho0 + drho) * cfg.cell_volume,
            "gid": (base + local_id[mine]).astype(np.int32),
        })
        base += int(np.count_nonzero(keep))
    out = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
    out["v"] = np.zeros_like(out["x"])
    return out


def column_counts(cfg) -> tuple[np.ndarray, np.ndarray]:
    """Particles per lattice column along x and the column edges [m] (for the balancer)."""
    dx, ny = cfg.dx, cfg.domain.n_y
    n_col = int(np.ceil(cfg.domain.length / dx)) + 1
    counts = np.zeros(n_col)
    lats = block_lattices(cfg)
    for b, lat in enumerate(lats):
        i, k = (a.ravel() for a in np.meshgrid(np.arange(lat.i0, lat.i1), np.arange(lat.k0, lat.k1), indexing="ij"))
        keep = _not_in_earlier(i, k, lats[:b])
        np.add.at(counts, np.clip(i[keep], 0, n_col - 1), ny)
    return counts, np.arange(n_col + 1) * dx
