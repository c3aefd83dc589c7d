"""Cell list on the device: particles binned in cubes of edge >= delta.

The grid is dense and sized to the rank's slab (x fastest, then y, then z), so
there are no hash collisions (a 128^3 hash grid on the 10 m channel cut
throughput five-fold, ../shared/STACK.md). Particles are sorted by cell with
Warp's stable radix sort, and ``lb[c]`` (the first sorted slot of cell c, for
every c, empty ones too) makes each run of three x-adjacent cells one
contiguous range: a neighbour loop visits 9 ranges instead of 27 cells
(``reach`` = 1), or 25 ranges of five delta/2 cells (``reach`` = 2, fewer
candidates per neighbour).

Periodic y is wrapped inside the loop, not by copying images: the grid spans
exactly one period [0, W_y) in y, a stencil row is a y offset in an unwrapped
cell index v = c_y + dy (|dy| <= ry = ceil(delta / cell_y)), read from cell
v mod n_y with the neighbour shifted by k W_y, k = floor(v / n_y). A slab
narrower than 2 delta (the paper's n_y = 5 is 1.96 delta, n_y = 1 is 0.39
delta) then sees one neighbour at several shifts, each counted, as the image
copies did, without their memory (1.2 extra slots per particle at n_y = 5) or
the host read of their count.

The neighbour side of every pair is read from copies sorted by cell
(``Sorted``: x, v, drho, mass, grad gathered once per build, grad once more
after its pass), so the candidate loop walks contiguous slots k with no
``idx[k]`` indirection: one dependent load less per candidate in kernels
that Nsight Compute found latency-bound (benchmarks/results/gpu_notes.md).
The copies double as the reorder's scratch: 16 B per particle more in all
(175 against 159 B measured in float32 on an H200).

Particles outside the grid are clamped into its border cells. Clamping is
1-Lipschitz in the cell index, so two particles within delta still land in
adjacent cells: results stay exact, only slower if many particles pile up
outside (a splash above ``domain.height``).
"""


import functools
import math

import numpy as np
import warp as wp

from .halo.pack import gather


@wp.struct
class Grid:
    """Cell-list view passed to neighbour kernels."""

    origin: wp.vec3d
    inv_cell: wp.vec3d
    dims: wp.vec3i
    ry: int  # stencil half-width in y cells: 2 ry + 1 rows in y
    period_y: wp.float64  # W_y [m] when y is periodic, else 0
    lb: wp.array(dtype=wp.int32)
    idx: wp.array(dtype=wp.int32)


@functools.cache
def sorted_struct(scalar):
    """The struct of cell-sorted neighbour fields for one scalar type (slot k = sorted slot)."""
    V = wp.types.vector(3, scalar)

    @wp.struct
    class Sorted:
        x: wp.array(dtype=wp.vec3d)   # positions [m]
        v: wp.array(dtype=V)          # velocities [m/s]
        drho: wp.array(dtype=scalar)  # rho - rho0 [kg/m^3]
        mass: wp.array(dtype=scalar)  # [kg]
        grad: wp.array(dtype=V)       # renormalised density gradient [kg/m^4]
        xq: wp.array(dtype=wp.types.vector(4, scalar))  # packed: x - grid origin [m] and drho (else empty)

    return Sorted


SORTED = ("x", "v", "drho", "mass", "grad")


def make_pair_access(scalar, packed: bool = False):
    """Warp functions reading the neighbour side: ``(row_point, pair, pair_drho, pair_x)``.

    ``row_point(xr, grid)`` is what a row's candidates are differenced against,
    ``pair(nb, k, xp)`` gives (r_ij, q) for sorted slot k, ``pair_drho(nb, k, q)``
    drho_j and ``pair_x(nb, k)`` x_j [m] in float64 (mirror images only).
    Plain (``numerics.pair_positions = "float64"``): r_ij is the float64
    difference rounded once, drho is read only for neighbours inside delta.
    Packed (``"relative"``): positions relative to the grid origin and drho in
    one 4-vector of the arithmetic precision, one load per candidate; in
    float32 a difference is exact to about 6e-8 of the slab's extent (0.6 um
    on a 10 m rank) instead of 6e-8 of itself.
    """
    S = scalar
    V = wp.types.vector(3, S)
    Nb = sorted_struct(scalar)

    @wp.func
    def row_point(xr: wp.vec3d, grid: Grid):
        return V(xr - grid.origin)

    @wp.func
    def row_point_d(xr: wp.vec3d, grid: Grid):
        return xr

    @wp.func
    def pair(nb: Nb, k: int, xp: V):
        q = nb.xq[k]
        return xp - V(q[0], q[1], q[2]), q[3]

    @wp.func
    def pair_d(nb: Nb, k: int, xp: wp.vec3d):
        return V(xp - nb.x[k]), S(0.0)

    @wp.func
    def pair_drho(nb: Nb, k: int, q: S):
        if wp.static(packed):
            return q
        return nb.drho[k]

    @wp.func
    def pair_x(nb: Nb, k: int):
        return nb.x[k]  # the float64 copy, kept in both layouts

    if packed:
        return row_point, pair, pair_drho, pair_x
    return row_point_d, pair_d, pair_drho, pair_x


@wp.func
def cell_of(grid: Grid, p: wp.vec3d):
    """Clamped integer cell coordinates of position p [m]."""
    q = wp.cw_mul(p - grid.origin, grid.inv_cell)
    ix = wp.clamp(int(wp.floor(q[0])), 0, grid.dims[0] - 1)
    iy = wp.clamp(int(wp.floor(q[1])), 0, grid.dims[1] - 1)
    iz = wp.clamp(int(wp.floor(q[2])), 0, grid.dims[2] - 1)
    return wp.vec3i(ix, iy, iz)


def make_row_range(reach: int, periodic_y: bool = False):
    """Warp functions for the stencil rows: ``(width, row_range, row_origin)``.

    With cells of edge >= delta / reach, the stencil is ``width`` = 2 reach + 1
    z rows times 2 ``grid.ry`` + 1 y rows, each a run of 2 reach + 1
    x-adjacent cells. ``row_range(grid, c, dz, dy)`` (0 <= dz < width,
    0 <= dy <= 2 grid.ry) returns the sorted-slot range (start, end), (0, 0) for
    a row outside the grid. ``row_origin(xi, grid, c, dy)`` is x_i shifted by
    -k W_y [m] for the row's period index k (its neighbours sit at
    y_j + k W_y), once per row, so that the pair offset x_i - x_j' is
    ``row_origin - x_j`` in float64 with no per-neighbour work. Without
    ``periodic_y`` both compile to the plain grid. (The range is a vec2i:
    returning a vec3i with k made the CPU kernels 10 % slower.)
    reach = 2 (cells of delta/2) visits 15.6 delta^3 of candidates instead of
    27 delta^3 with reach = 1.
    """
    width = 2 * reach + 1

    @wp.func
    def wrap_row(grid: Grid, c: wp.vec3i, dy: int):
        """(y cell, k) of stencil row dy: the unwrapped index c_y + dy - ry taken modulo n_y."""
        iy = c[1] + dy - grid.ry
        k = int(0)
        if wp.static(periodic_y):
            ny = grid.dims[1]
            k = (iy + ny * (grid.ry + 1)) / ny - (grid.ry + 1)  # floor(iy / ny), iy >= -ry
            iy = iy - k * ny
        return wp.vec2i(iy, k)

    @wp.func
    def row_range(grid: Grid, c: wp.vec3i, dz: int, dy: int):
        iy = wrap_row(grid, c, dy)[0]
        iz = c[2] + dz - reach
        if iy < 0 or iy >= grid.dims[1] or iz < 0 or iz >= grid.dims[2]:
            return wp.vec2i(0, 0)
        row = (iz * grid.dims[1] + iy) * grid.dims[0]
        x0 = wp.max(c[0] - reach, 0)
        x1 = wp.min(c[0] + reach, grid.dims[0] - 1)
        return wp.vec2i(grid.lb[row + x0], grid.lb[row + x1 + 1])

    @wp.func
    def row_origin(xi: wp.vec3d, grid: Grid, c: wp.vec3i, dy: int):
        if wp.static(periodic_y):
            k = wrap_row(grid, c, dy)[1]
            return wp.vec3d(xi[0], xi[1] - wp.float64(k) * grid.period_y, xi[2])
        return xi

    return width, row_range, row_origin


# A stencil row's fixed cost (two bound look-ups, the loop's set-up, the divergence of its
# ragged end) in units of one candidate visited, fitted to one side-by-side pair on an H200
# with the sorted neighbour copies (case e, 1.38 M particles, n_y = 5): 5 y cells (35 rows,
# 8.2 candidates a row) ran 1.30e8 particle-steps/s, 3 cells (25 rows, 13.6 a row) 1.24e8
# (benchmarks/results/gpu_notes.md). On CPU the 5-cell split was also the faster one (by 3 %).
ROW_COST = 3.4


def periodic_y_cells(period: float, delta: float, reach: int, neighbours: float = 70.0) -> tuple[int, int]:
    """(y cells n, ry) for one period W_y [m]: the split with the cheapest stencil.

    Rows of (2 ry + 1) cells of edge e = W_y / n must reach delta: ry = ceil(delta / e).
    Each of the (2 reach + 1) (2 ry + 1) rows costs ROW_COST plus its candidates,
    (2 reach + 1) / reach^2 * 3 N / (4 pi) * e / delta of them (cells of delta / reach
    in x and z, N neighbours in a support sphere).
    """
    per_row = (2 * reach + 1) / reach**2 * 3.0 * neighbours / (4.0 * math.pi)
    best = None
    for n in range(1, max(1, int(period / (delta / (reach + 2)))) + 1):
        edge = period / n
        ry = max(1, math.ceil(delta / edge))
        cost = (2 * ry + 1) * (ROW_COST + per_row * edge / delta)
        if best is None or cost < best[0] - 1e-9:
            best = (cost, n, ry)
    return best[1], best[2]


@wp.kernel(enable_backward=False, grid_stride=False)
def cell_keys(grid: Grid, x: wp.array(dtype=wp.vec3d), keys: wp.array(dtype=wp.int32),
               vals: wp.array(dtype=wp.int32)):
    i = wp.tid()
    c = cell_of(grid, x[i])
    keys[i] = (c[2] * grid.dims[1] + c[1]) * grid.dims[0] + c[0]
    vals[i] = i


@wp.kernel(enable_backward=False, grid_stride=False)
def _lower_bounds(keys: wp.array(dtype=wp.int32), n: int, lb: wp.array(dtype=wp.int32)):
    c = wp.tid()
    lo = int(0)
    hi = n
    while lo < hi:
        mid = (lo + hi) / 2
        if keys[mid] < c:
            lo = mid + 1
        else:
            hi = mid
    lb[c] = lo


@functools.cache
def pack_relative(scalar):
    """xq[k] = (x[idx[k]] - origin, drho[idx[k]]) in the arithmetic precision (``make_pair_access``)."""
    V4 = wp.types.vector(4, scalar)

    @wp.kernel(module="unique", enable_backward=False, grid_stride=False)
    def pack(x: wp.array(dtype=wp.vec3d), drho: wp.array(dtype=scalar), idx: wp.array(dtype=wp.int32),
             origin: wp.vec3d, xq: wp.array(dtype=V4)):
        k = wp.tid()
        j = idx[k]
        d = x[j] - origin
        xq[k] = V4(scalar(d[0]), scalar(d[1]), scalar(d[2]), drho[j])

    return pack


class CellList:
    """Owns the sort buffers, the cell bounds and the sorted neighbour copies of one rank."""

    def __init__(self, device, capacity: int, scalar=wp.float64, packed: bool = False):
        self.device = device
        self.scalar = scalar
        self.packed = packed  # numerics.pair_positions = "relative": keep the packed (x - origin, drho) copy
        self.grid = Grid()
        self.sorted = sorted_struct(scalar)()
        self._alloc(capacity)
        self._ncells = 0

    def _alloc(self, capacity: int) -> None:
        self.capacity = capacity
        self.keys = wp.zeros(2 * capacity, dtype=wp.int32, device=self.device)
        self.vals = wp.zeros(2 * capacity, dtype=wp.int32, device=self.device)
        V = wp.types.vector(3, self.scalar)
        for name, dtype in zip(SORTED, (wp.vec3d, V, self.scalar, self.scalar, V)):
            setattr(self.sorted, name, wp.zeros(capacity, dtype=dtype, device=self.device))
        self.sorted.xq = wp.zeros(capacity if self.packed else 0, dtype=wp.types.vector(4, self.scalar),
                                  device=self.device)

    def nbytes(self) -> int:
        """Device bytes held by the sort buffers, the cell bounds and the sorted copies."""
        arrays = [self.keys, self.vals, *self.sorted_arrays(), self.sorted.xq] + ([self.lb] if self._ncells else [])
        return sum(a.capacity for a in arrays)

    def sorted_arrays(self) -> list[wp.array]:
        """The sorted copies (also lent out as scratch between builds)."""
        return [getattr(self.sorted, name) for name in SORTED]

    def set_box(self, lo: np.ndarray, hi: np.ndarray, cell: float, reach: int = 1,
                period_y: float = 0.0, neighbours: float = 70.0) -> None:
        """Cover the box [lo, hi] [m] with cells whose every edge is >= ``cell`` [m].

        ``cell`` = delta / reach. With ``period_y`` > 0 the y axis is periodic and
        [lo_y, hi_y) must be exactly one period [0, W_y).
        """
        lo = np.asarray(lo, dtype=np.float64)
        extent = np.maximum(np.asarray(hi, dtype=np.float64) - lo, cell)
        dims = np.maximum(np.floor(extent / cell).astype(np.int64), 1)
        if period_y > 0.0:
            extent[1] = period_y
            dims[1], ry = periodic_y_cells(period_y, reach * cell, reach, neighbours)
        else:
            ry = min(reach, int(dims[1]) - 1)
        edge = extent / dims  # >= cell along x and z; along a periodic y what periodic_y_cells chose
        ncells = int(np.prod(dims))
        if ncells >= 2**31 - 1:
            raise ValueError(f"cell grid of {dims.tolist()} cells is too large")
        if ncells != self._ncells:
            self.lb = wp.zeros(ncells + 1, dtype=wp.int32, device=self.device)
            self._ncells = ncells
        g = self.grid
        g.origin = wp.vec3d(*lo)
        g.inv_cell = wp.vec3d(*(1.0 / edge))
        g.dims = wp.vec3i(*[int(d) for d in dims])
        g.ry = int(ry)
        g.period_y = float(period_y)
        g.lb = self.lb
        self.edge = edge

    def reserve(self, n: int) -> None:
        """Make room to sort n positions (grows by 25 % or to n)."""
        if n > self.capacity:
            self._alloc(max(n, int(1.25 * self.capacity)))

    def sort_keys(self, x: wp.array, n: int):
        """Cell keys of the first n positions, sorted, with the permutation (device arrays)."""
        self.reserve(n)
        if n > 0:
            wp.launch(cell_keys, dim=n, inputs=[self.grid, x, self.keys, self.vals], device=self.device)
            wp.utils.radix_sort_pairs(self.keys, self.vals, n)
        return self.keys, self.vals

    def build(self, fields: dict, n: int) -> Grid:
        """Sort the first n slots by cell and gather their x, v, drho, mass; return the grid view.

        ``fields`` maps "x", "v", "drho", "mass" to the state's arrays (grad is
        gathered after its pass). The packed layout reads drho from ``xq``.
        """
        self.sort_keys(fields["x"], n)
        wp.launch(_lower_bounds, dim=self._ncells + 1, inputs=[self.keys, n, self.lb], device=self.device)
        self.grid.idx = self.vals
        for name in ("x", "v", "mass") if self.packed else ("x", "v", "drho", "mass"):
            self.gather(name, fields[name], n)
        if self.packed and n:
            wp.launch(pack_relative(self.scalar), dim=n, inputs=[fields["x"], fields["drho"], self.vals,
                                                                 self.grid.origin, self.sorted.xq],
                      device=self.device)
        return self.grid

    def gather(self, name: str, src: wp.array, n: int) -> None:
        """sorted.name[k] = src[idx[k]] for the first n sorted slots (after ``build``)."""
        gather(src, self.vals, getattr(self.sorted, name), n)
