"""Periodic y (SCHEME.md, boundaries): positions wrapped into one period.

Owned particles are mapped into [0, W_y) at the start of every evaluation,
before migration and the x-halo, so halo copies arrive wrapped too. The
neighbour loops see the other periods by shifting a neighbour by k W_y
(``neighbors.py``): no image particles are stored. A slab narrower than
2 delta (the paper's n_y = 5 gives 1.96 delta, n_y = 1 gives 0.39 delta)
lets a particle see several shifted copies of one neighbour, itself
included: all count.
"""


import warp as wp

from ..state import ParticleState


@wp.kernel(enable_backward=False, grid_stride=False)
def _wrap(x: wp.array(dtype=wp.vec3d), width: wp.float64):
    i = wp.tid()
    p = x[i]
    y = p[1] - width * wp.floor(p[1] / width)
    if y >= width:  # floor rounding at the top edge
        y = y - width
    if y < wp.float64(0.0):
        y = wp.float64(0.0)
    x[i] = wp.vec3d(p[0], y, p[2])


class PeriodicY:
    """Wraps one rank's owned y positions into [0, W_y)."""

    def __init__(self, width: float):
        self.width = float(width)

    def wrap(self, state: ParticleState) -> None:
        """Map owned y into [0, W_y) [m]."""
        if state.n_own:
            wp.launch(_wrap, dim=state.n_own, inputs=[state["x"], self.width], device=state.device)
