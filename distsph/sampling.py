"""In-run surface sampling (SCHEME.md, wave analysis; paper section 7).

A uniform grid of cells along x on the bottom plane, delta wide as in the
paper unless ``output.sample_cell`` sets the width (each cell spans the full
periodic width); the altitude of the highest owned particle
of each cell is found on the device with ``atomic_max``; only the nc cell
values leave the device. The distributor takes the maximum over ranks onto
rank 0, which shifts it up by dx: that is the surface height. Gauges read
the cell that holds them.
"""


import math

import numpy as np
import warp as wp

_EMPTY = -1.0e30


@wp.kernel(enable_backward=False, grid_stride=False)
def _highest(x: wp.array(dtype=wp.vec3d), inv_cell: wp.float64, nc: int, zmax: wp.array(dtype=wp.float64)):
    i = wp.tid()
    p = x[i]
    c = wp.clamp(int(wp.floor(p[0] * inv_cell)), 0, nc - 1)
    wp.atomic_max(zmax, c, p[2])


class SurfaceSampler:
    """The grid of cells of width ``cell`` [m] along x of one run, and its gauges."""

    def __init__(self, length: float, cell: float, dx: float, gauges, device):
        self.nc = max(1, math.ceil(length / cell - 1e-9))
        self.cell = cell
        self.dx = dx
        self.x = (np.arange(self.nc) + 0.5) * cell
        self.gauge_x = np.asarray(gauges, dtype=np.float64)
        self.gauge_cell = np.clip(np.floor(self.gauge_x / cell).astype(int), 0, self.nc - 1)
        self.zmax = wp.zeros(self.nc, dtype=wp.float64, device=device)
        self.device = device

    def local_highest(self, state) -> np.ndarray:
        """This rank's highest particle altitude per cell [m] (-1e30 where empty)."""
        self.zmax.fill_(_EMPTY)
        if state.n_own:
            wp.launch(_highest, dim=state.n_own, inputs=[state["x"], 1.0 / self.cell, self.nc, self.zmax],
                      device=self.device)
        return self.zmax.numpy()

    def sample(self, state, dist):
        """(surface height per cell, gauge heights) on rank 0; (None, None) elsewhere.

        The gauge heights are None in a run without gauges (``output.gauges = []``), whose run.h5 has no
        ``/gauges`` group to append them to."""
        zmax = dist.max_to_root(self.local_highest(state))
        if zmax is None:
            return None, None
        height = np.where(zmax > 0.5 * _EMPTY, zmax + self.dx, np.nan)
        return height, (height[self.gauge_cell] if self.gauge_cell.size else None)
