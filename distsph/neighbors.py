"""Cell list on the device: particles binned in cubes of edge >= delta.

The grid is dense and sized to the rank's slab (x fastest, then y, then z), so
there are no hash collisions (a 128^3 hash grid on the 10 m channel cut
throughput five-fold, ../shared/STACK.md). Particles are sorted by cell with
Warp's stable radix sort, and ``lb[c]`` (the first sorted slot of cell c, for
every c, empty ones too) makes each run of three x-adjacent cells one
contiguous range: a neighbour loop visits 9 ranges instead of 27 cells
(``reach`` = 1), or 25 ranges of five delta/2 cells (``reach`` = 2, fewer
candidates per neighbour).

Particles outside the grid are clamped into its border cells. Clamping is
1-Lipschitz in the cell index, so two particles within delta still land in
adjacent cells: results stay exact, only slower if many particles pile up
outside (a splash above ``domain.height``).
"""


import numpy as np
import warp as wp


@wp.struct
class Grid:
    """Cell-list view passed to neighbour kernels."""

    origin: wp.vec3d
    inv_cell: wp.vec3d
    dims: wp.vec3i
    lb: wp.array(dtype=wp.int32)
    idx: wp.array(dtype=wp.int32)


@wp.func
def cell_of(grid: Grid, p: wp.vec3d):
    """Clamped integer cell coordinates of position p [m]."""
    q = wp.cw_mul(p - grid.origin, grid.inv_cell)
    ix = wp.clamp(int(wp.floor(q[0])), 0, grid.dims[0] - 1)
    iy = wp.clamp(int(wp.floor(q[1])), 0, grid.dims[1] - 1)
    iz = wp.clamp(int(wp.floor(q[2])), 0, grid.dims[2] - 1)
    return wp.vec3i(ix, iy, iz)


def make_row_range(reach: int):
    """A Warp function giving the sorted-slot range of row t of the stencil.

    With cells of edge >= delta / reach, the stencil is (2 reach + 1)^2 rows
    (y, z) of 2 reach + 1 x-adjacent cells; ``rows = (2 reach + 1)^2``.
    ``row_range(grid, c, t)`` returns (start, end), (0, 0) for a row outside
    the grid. reach = 2 (cells of delta/2) visits 15.6 delta^3 of candidates
    instead of 27 delta^3 with reach = 1.
    """
    width = 2 * reach + 1

    @wp.func
    def row_range(grid: Grid, c: wp.vec3i, t: int):
        iy = c[1] + t % width - reach
        iz = c[2] + t / width - reach
        if iy < 0 or iy >= grid.dims[1] or iz < 0 or iz >= grid.dims[2]:
            return wp.vec2i(0, 0)
        row = (iz * grid.dims[1] + iy) * grid.dims[0]
        x0 = wp.max(c[0] - reach, 0)
        x1 = wp.min(c[0] + reach, grid.dims[0] - 1)
        return wp.vec2i(grid.lb[row + x0], grid.lb[row + x1 + 1])

    return width * width, row_range


@wp.kernel
def cell_keys(grid: Grid, x: wp.array(dtype=wp.vec3d), keys: wp.array(dtype=wp.int32),
               vals: wp.array(dtype=wp.int32)):
    i = wp.tid()
    c = cell_of(grid, x[i])
    keys[i] = (c[2] * grid.dims[1] + c[1]) * grid.dims[0] + c[0]
    vals[i] = i


@wp.kernel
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


class CellList:
    """Owns the sort buffers and the cell bounds of one rank."""

    def __init__(self, device, capacity: int):
        self.device = device
        self._alloc(capacity)
        self.grid = Grid()
        self._ncells = 0

    def _alloc(self, capacity: int) -> None:
        self.capacity = capacity
        self.keys = wp.zeros(2 * capacity, dtype=wp.int32, device=self.device)
        self.vals = wp.zeros(2 * capacity, dtype=wp.int32, device=self.device)

    def set_box(self, lo: np.ndarray, hi: np.ndarray, cell: float) -> None:
        """Cover the box [lo, hi] [m] with cells whose every edge is >= ``cell`` [m]."""
        lo = np.asarray(lo, dtype=np.float64)
        extent = np.maximum(np.asarray(hi, dtype=np.float64) - lo, cell)
        dims = np.maximum(np.floor(extent / cell).astype(np.int64), 1)
        edge = extent / dims  # >= cell on every axis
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
        g.lb = self.lb
        self.edge = edge

    def sort_keys(self, x: wp.array, n: int):
        """Cell keys of the first n positions, sorted, with the permutation (device arrays)."""
        if n > self.capacity:
            self._alloc(max(n, int(1.25 * self.capacity)))
        if n > 0:
            wp.launch(cell_keys, dim=n, inputs=[self.grid, x, self.keys, self.vals], device=self.device)
            wp.utils.radix_sort_pairs(self.keys, self.vals, n)
        return self.keys, self.vals

    def build(self, x: wp.array, n: int) -> Grid:
        """Sort the first n positions of x by cell; return the grid view."""
        self.sort_keys(x, n)
        wp.launch(_lower_bounds, dim=self._ncells + 1, inputs=[self.keys, n, self.lb], device=self.device)
        self.grid.idx = self.vals
        return self.grid
