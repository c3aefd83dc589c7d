"""Initial particles of a case: fluid blocks on one global lattice.

Decisions (SCHEME.md asks to decide and document them):

- Lattice: points at ((i + 1/2) dx, (j + 1/2) dx, (k + 1/2) dx) from the tank
  origin, so the first layer sits dx/2 = d_c from each wall (no initial
  overlap). A block takes the points whose centre lies in [x0, x1) x [z0, z1);
  a point already taken by an earlier block is skipped. A depth that is not a
  whole number of dx is therefore rounded to the nearest layer count
  (H/dx = 52.67 at delta = 5 mm fills 53 layers, 0.1037 m): ``filled_levels``
  reports what was filled, and the analysis reports the depth it used.
  The rounding changes the experiment, not only the resolution: at
  delta = 12.99 mm (2D, N = 60, dx = 2.97 mm) H = 0.103 m fills 0.1040 m and
  the 0.17 m column 0.1694 m, and the dam break's wave is 6 % lower (mean
  A/H 0.234 against 0.248 and 0.249 at dx 3.96 and 1.98 mm, which fill
  0.1030 m and 0.1704 m; M = 0.025 on the GPU).
  ``distsph info`` prints each block's rounding and ``whole_layer_deltas``,
  the nearest deltas that fill H exactly (docs/results/wide_kernel/, section 9).
  x is rounded the same way (``width_report``); the 0.13 m column fills
  0.1308 m at dx 3.96, 2.97, 2.78 and 1.98 mm alike. Filling H exactly is
  not enough: at dx 2.78 mm the 0.17 m column fills 0.1698 m where 3.96 and
  1.98 mm fill 0.1704 m (section 17), so ``info`` also prints
  ``same_fill_deltas``, the finer deltas at which every block fills its top
  and width as at this delta: the lattices of one dam break.
- The wall x = L: the first column sits dx/2 from x = 0, but the last one
  anywhere from 0 to dx from x = L, as L / dx rounds (0.13 dx in the 4 m
  tank of cases/soliton_2d_cpu.toml, 0.26 dx in the paper's 10.13 m tank
  at delta 5 mm, 0.84 dx in cases c and d). ``x_wall_gaps`` measures it,
  ``distsph info`` prints it with the ``domain.length`` that fits, and a run
  logs a warning beyond a quarter dx off (``case_notes.wall_gap_notes``). The lattice
  is left as it was: every result so far was measured on it. It matters:
  at dx 3.96 mm a column 0.90 dx from its back wall instead of 0.43 dx made
  the dam-break wave 2.8 % lower (docs/results/wide_kernel/ section 24);
  ``domain.fit_length = true`` moves the wall (and the blocks ending there)
  to the length that fits (config._fitted).
- Hydrostatic start: each block's still-water level is ``level`` if given,
  else the top of its filled lattice (n_z dx); p = rho_0 g (level - z) and
  rho = rho_0 + p / c_s^2 (the EOS), at rest.
- Mass: m_i = rho_i dx^d (``cfg.cell_volume``: dx^3 in 3D, dx^2 per metre of span in 2D), so every
  particle starts with volume exactly one lattice cell.
- Global ids: block by block, x-major then z then y, computable per slab, so
  each rank builds only its own particles and ids agree for any rank count.
- A solitary wave on a block (``soliton = [x0, A]``): the block's surface is
  raised to level + eta(x), eta = A sech^2(kappa (x - x0)) with the
  Serre-Green-Naghdi kappa = sqrt(3 A / (4 H^2 (H + A))), H the block's depth
  (level - z0); each lattice column keeps the points below level + eta(x_i)
  (``_index_range`` as for z1). The particles move with the SGN wave towards
  -x: u = -c eta / (H + eta), c = sqrt(g (H + A)), uniform over the depth,
  and w = -(z - z0) du/dx, which makes the field divergence-free; the
  pressure is hydrostatic below the raised surface. This is the SGN wave to
  the lattice's resolution, without the SGN's non-hydrostatic pressure
  (of order (kappa H)^2 rho g A, a seventh of rho g A at A/H = 0.23), so
  the wave sheds a small tail as it settles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .schema import ConfigError
from .solitary import solitary_wavenumber


@dataclass(frozen=True)
class BlockLattice:
    """Index ranges of one fluid block on the global lattice (k1: the top without a soliton)."""

    i0: int
    i1: int
    k0: int
    k1: int
    level: float
    z0: float = 0.0
    dx: float = 1.0
    soliton: tuple[float, float] | None = None

    @property
    def kappa(self) -> float:
        """The soliton's SGN wave number sqrt(3 A / (4 H^2 (H + A))) [1/m], H = level - z0."""
        return solitary_wavenumber(self.soliton[1], self.level - self.z0)

    def eta(self, x) -> np.ndarray:
        """The soliton's elevation at x [m] (zero without one)."""
        x = np.asarray(x, dtype=float)
        if self.soliton is None:
            return np.zeros(x.shape)
        x0, amp = self.soliton
        return amp / np.cosh(self.kappa * (x - x0)) ** 2

    def top(self, i) -> np.ndarray:
        """End of the block's k range in lattice column i (k1, raised under a soliton)."""
        i = np.asarray(i)
        if self.soliton is None:
            return np.full(i.shape, self.k1)
        surface = self.k1 * self.dx + self.eta((i + 0.5) * self.dx)
        return np.ceil(surface / self.dx - 0.5 - 1e-9).astype(int)

    def points(self) -> tuple[np.ndarray, np.ndarray]:
        """(i, k) of every lattice point of the block, x-major then z."""
        i_all = np.arange(self.i0, self.i1)
        tops = self.top(i_all)
        k_hi = int(tops.max(initial=self.k1))
        i, k = (a.ravel() for a in np.meshgrid(i_all, np.arange(self.k0, k_hi), indexing="ij"))
        inside = k < np.repeat(tops, k_hi - self.k0)
        return i[inside], k[inside]

    def contains(self, i, k) -> np.ndarray:
        return (i >= self.i0) & (i < self.i1) & (k >= self.k0) & (k < self.top(i))


def _index_range(lo: float, hi: float, dx: float) -> tuple[int, int]:
    """Indices i with lo <= (i + 1/2) dx < hi."""
    return int(np.ceil(lo / dx - 0.5 - 1e-9)), int(np.ceil(hi / dx - 0.5 - 1e-9))


def block_lattices(cfg) -> list[BlockLattice]:
    """Each fluid block's index ranges at the case's dx (another delta: ``Config.at_delta``)."""
    dx = cfg.dx
    out = []
    for block in cfg.fluid:
        i0, i1 = _index_range(*block.x, dx)
        k0, k1 = _index_range(*block.z, dx)
        spec = block.as_dict()
        soliton = tuple(spec["soliton"]) if "soliton" in spec else None
        out.append(BlockLattice(i0, i1, k0, k1, spec.get("level", k1 * dx), block.z[0], dx, soliton))
    return out


def check_fills(cfg) -> None:
    """ConfigError naming the first fluid block that holds no lattice point (centres (i + 1/2) dx)."""
    for n, (block, lat) in enumerate(zip(cfg.fluid, block_lattices(cfg))):
        tops = lat.top(np.arange(lat.i0, lat.i1))
        if lat.i1 <= lat.i0 or int(tops.max(initial=lat.k0)) <= lat.k0:
            raise ConfigError(
                f"fluid[{n}] (x = {list(block.x)}, z = {list(block.z)} m) holds no particle at dx = "
                f"{cfg.dx * 1e3:.4g} mm (centres at (i + 1/2) dx): make it at least dx wide and tall, or use a "
                f"smaller resolution.delta (now {cfg.resolution.delta:g} m)")


def count_particles(cfg) -> int:
    """Global particle count of a case, without building it."""
    ny = cfg.domain.n_y
    total = 0
    lats = block_lattices(cfg)
    for b, lat in enumerate(lats):
        i, k = lat.points()
        total += int(np.count_nonzero(not_in_earlier(i, k, lats[:b]))) * ny
        _check_gid_room(total)
    return total


def not_in_earlier(i, k, earlier) -> np.ndarray:
    """Mask of the lattice points (i, k) that no ``earlier`` block holds (the first block wins)."""
    keep = np.ones(i.shape, dtype=bool)
    for lat in earlier:
        keep &= ~lat.contains(i, k)
    return keep


def filled_levels(cfg) -> list[float]:
    """Still-water level of each block [m] as filled by the lattice."""
    return [lat.level for lat in block_lattices(cfg)]


def tallest_block(cfg) -> tuple[float, float, float] | None:
    """(asked top, filled level, filled width) [m] of the tallest fluid block as the lattice fills it (the
    dam-break column: 0.1704 m by 0.1308 m for the asked 0.17 by 0.13 m at dx 3.96 mm), None without blocks."""
    levels = filled_levels(cfg)
    if not levels:
        return None
    tall = int(np.argmax(levels))
    return float(cfg.fluid[tall].z[1]), float(levels[tall]), float(width_report(cfg)[tall][1])


def fill_report(cfg) -> list[tuple[float, float]]:
    """(asked top z1, filled top k1 dx) [m] of each fluid block (the lattice rounds a top to whole layers)."""
    return [(block.z[1], lat.k1 * lat.dx) for block, lat in zip(cfg.fluid, block_lattices(cfg))]


def width_report(cfg) -> list[tuple[float, float]]:
    """(asked width x1 - x0, filled width (i1 - i0) dx) [m] of each fluid block (x is rounded like z)."""
    return [(block.x[1] - block.x[0], (lat.i1 - lat.i0) * lat.dx)
            for block, lat in zip(cfg.fluid, block_lattices(cfg))]


def whole_layer_deltas(cfg) -> list[tuple[float, int]]:
    """(delta [m], layers) nearest ``resolution.delta`` at which the depth H fills whole layers.

    dx is proportional to delta at a fixed neighbour count and dimension, so
    n layers of dx = H / n need delta_n = delta H / (n dx); returned for the
    layer counts either side of H / dx, finer first (one entry if H / dx is whole).
    """
    ratio = cfg.physics.depth / cfg.dx  # within 1e-4 of a whole count (a delta given to 7 digits) is whole
    counts = sorted({max(1, math.floor(ratio + 1e-4)), max(1, math.ceil(ratio - 1e-4))}, reverse=True)
    return [(cfg.resolution.delta * ratio / n, n) for n in counts]


FILL_TOL = 1e-3  # relative difference of a filled top or width [-] past which two lattices are two experiments
# (distsph info's same fill, and the report's checks: analysis/acceptance.py)


def filled_extents(cfg) -> list[float]:
    """Each fluid block's filled top and width [m] (``fill_report``, ``width_report``), block by block: the
    experiment the lattice makes."""
    return [v for (_, top), (_, width) in zip(fill_report(cfg), width_report(cfg)) for v in (top, width)]


def same_fill_deltas(cfg, finest: float = 0.3) -> list[tuple[float, int, int]]:
    """(delta [m], layers of H, particles) below ``resolution.delta`` and down to ``finest`` times it at
    which every block fills the top and width it fills at this delta, within ``FILL_TOL``: the deltas of
    a resolution series that keeps one dam break (docs/results/wide_kernel/, section 17).

    Candidates fill this lattice's depth, n_0 layers of dx, in n > n_0 layers (dx_n = n_0 dx / n; delta
    scales with dx). At dx 3.96 mm the 0.17 m column fills 0.1704 m; at 2.78 mm, which fills H in whole
    layers, it fills 0.1698 m, another experiment; at 1.98 mm 0.1704 m again. Each candidate is the case
    at that delta (``Config.at_delta``), so with ``domain.fit_length`` it has the wall its own run fits.
    """
    n0 = max(1, round(cfg.physics.depth / cfg.dx))
    here = filled_extents(cfg)
    out = []
    for n in range(n0 + 1, math.floor(n0 / finest) + 1):
        delta_n = cfg.resolution.delta * n0 / n
        try:
            there = cfg.at_delta(delta_n)
        except ConfigError:  # a case that delta cannot run (a fitted length that does not hold it)
            continue
        if all(abs(b - a) <= FILL_TOL * abs(a) for a, b in zip(here, filled_extents(there))):
            try:
                out.append((delta_n, n, count_particles(there)))
            except ConfigError:  # beyond int32 ids: said as such, not as this case's refusal
                out.append((delta_n, n, None))
    return out


def same_fill_text(cfg, finest: float = 0.3) -> str:
    """``same_fill_deltas`` as text (distsph info)."""
    found = same_fill_deltas(cfg, finest)
    if not found:
        return (f"none between {finest:g} delta and delta fills every block as this lattice does "
                f"(within {FILL_TOL:.1%})")
    return ", ".join(f"{d * 1e3:.5g} mm ({n} layers, " + (f"{p:,d} particles)" if p is not None else
                                                         f"over the {MAX_PARTICLES:,} particles int32 ids hold)")
                     for d, n, p in found)


def x_wall_gaps(cfg) -> list[tuple[int, str, float, float]]:
    """(block, wall, wall x [m], gap [dx]) for each fluid block whose lattice holds the tank's first or last
    column, at an x wall of ``physics.walls``.

    The lattice keeps the columns whose centres (i + 1/2) dx lie in the block, so a block ending at the wall
    x = L leaves its outermost column anywhere from 0 to dx from it; a lattice that fits leaves dx / 2, as
    at x = 0 and on the bottom. The 4 m channel of cases/soliton_2d_cpu.toml at dx 7.93 mm leaves 0.13 dx.
    """
    walls, length, out = cfg.physics.walls, cfg.domain.length, []
    first, last = _index_range(0.0, length, cfg.dx)  # the columns the tank holds
    for b, lat in enumerate(block_lattices(cfg)):
        if "x_min" in walls and lat.i0 <= first < lat.i1:
            out.append((b, "x_min", 0.0, lat.i0 + 0.5))
        if "x_max" in walls and lat.i0 < last <= lat.i1:
            out.append((b, "x_max", length, end_gap(length, lat.dx)))
    return out


def end_gap(length: float, dx: float) -> float:
    """How far [dx] the tank's last lattice column (centre (i + 1/2) dx < L) sits from the wall x = L.

    In (0, 1]; 0.5 where the lattice fits. docs/results/wide_kernel/ section 24: at dx 3.96 mm a column
    0.90 dx from its back wall instead of 0.43 dx makes a wave 2.8 % lower.
    """
    return length / dx - (_index_range(0.0, length, dx)[1] - 0.5)


def fitted_length(length: float, dx: float) -> float:
    """The tank length [m] within dx/2 of ``length`` whose wall x = L sits dx/2 from the last lattice column.

    A length that fits to 1e-9 dx is returned unchanged: fitted again (a run's config.toml read back) the
    formula moved 20.129729959047772 m to ...77, and a study took its own run for another case."""
    gap = end_gap(length, dx)
    return length if abs(gap - 0.5) < 1e-9 else length + (0.5 - gap) * dx


def fill_text(cfg) -> tuple[str, str, str]:
    """(filled tops, filled widths, whole-layer deltas) as text (distsph info, the run log).

    Tops and widths are each given against the asked ones, in per cent.
    """
    def against(report) -> str:
        return (", ".join(f"{got:.4f} m ({100 * (got / asked - 1.0):+.2f} %)" for asked, got in report)
                + " of the asked " + ", ".join(f"{asked:.4g}" for asked, _ in report) + " m")

    layers = " or ".join(f"{n} layers at delta = {d * 1e3:.5g} mm" for d, n in whole_layer_deltas(cfg))
    return against(fill_report(cfg)), against(width_report(cfg)), layers


def build_particles(cfg, x_lo: float = -np.inf, x_hi: float = np.inf) -> dict[str, np.ndarray]:
    """Particles with lo <= x < hi: position, velocity, drho, mass, gid (host arrays)."""
    dx, ny = cfg.dx, cfg.domain.n_y
    g, rho0, cs = cfg.physics.gravity, cfg.physics.rho0, cfg.sound_speed
    lats = block_lattices(cfg)
    parts, base = [], 0
    for b, lat in enumerate(lats):
        i2, k2 = lat.points()
        keep2 = not_in_earlier(i2, k2, lats[:b])  # on the x-z lattice: every y layer keeps the same points
        _check_gid_room(base + int(np.count_nonzero(keep2)) * ny)
        i, k, j = np.repeat(i2, ny), np.repeat(k2, ny), np.tile(np.arange(ny), i2.size)
        keep = np.repeat(keep2, ny)
        local_id = np.cumsum(keep) - 1
        x = (i + 0.5) * dx
        mine = keep & (x >= x_lo) & (x < x_hi)
        z = (k[mine] + 0.5) * dx
        drho = rho0 * g * (lat.level + lat.eta(x[mine]) - z) / cs**2
        y = np.zeros(z.shape) if cfg.dim == 2 else (j[mine] + 0.5) * dx
        parts.append({
            "x": np.stack([x[mine], y, z], axis=1),
            "drho": drho,
            "mass": (rho0 + drho) * cfg.cell_volume,
            "gid": (base + local_id[mine]).astype(np.int32),
            "v": _soliton_velocity(lat, x[mine], z, g),
        })
        base += int(np.count_nonzero(keep))
    return {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}


MAX_PARTICLES = 2**31
"""The most particles a case may hold: global ids are int32 (state.py), 0 to 2^31 - 1."""


def _check_gid_room(total: int) -> None:
    """ConfigError before a case's ids would wrap (and collide in checkpoints and sorts by gid)."""
    if total > MAX_PARTICLES:
        raise ConfigError(f"the case fills at least {total:,} particles; global ids are int32, for at most "
                          f"{MAX_PARTICLES:,}: use a coarser resolution.delta or a shorter domain")


def _soliton_velocity(lat: BlockLattice, x, z, g: float) -> np.ndarray:
    """(n, 3) velocity [m/s] of a block's SGN solitary wave at the points (zero without one)."""
    v = np.zeros((x.size, 3))
    if lat.soliton is None or x.size == 0:
        return v
    depth, amp = lat.level - lat.z0, lat.soliton[1]
    c = np.sqrt(g * (depth + amp))
    eta = lat.eta(x)
    deta = -2.0 * lat.kappa * eta * np.tanh(lat.kappa * (x - lat.soliton[0]))
    v[:, 0] = -c * eta / (depth + eta)
    v[:, 2] = (z - lat.z0) * c * depth * deta / (depth + eta) ** 2  # -(z - z0) du/dx
    return v


def _n_columns(cfg) -> int:
    return int(np.ceil(cfg.domain.length / cfg.dx)) + 1


def column_edges(cfg) -> np.ndarray:
    """Edges [m] of the balancer's lattice columns along x, (n_columns + 1,): its histogram's bins."""
    return np.arange(_n_columns(cfg) + 1) * cfg.dx


def column_span(cfg) -> float:
    """Length [m] that the balancer's lattice columns span (``column_edges``' last)."""
    return float(column_edges(cfg)[-1])


def column_counts(cfg) -> tuple[np.ndarray, np.ndarray]:
    """Particles per lattice column along x and the column edges [m] (for the balancer)."""
    ny = cfg.domain.n_y
    n_col = _n_columns(cfg)
    counts = np.zeros(n_col)
    lats = block_lattices(cfg)
    for b, lat in enumerate(lats):
        i, k = lat.points()
        keep = not_in_earlier(i, k, lats[:b])
        np.add.at(counts, np.clip(i[keep], 0, n_col - 1), ny)
    return counts, column_edges(cfg)
