"""Periodic images along y (SCHEME.md, boundaries).

The slab width W_y = n_y dx can be narrower than 2 delta (the paper's n_y = 5
gives 1.96 delta, n_y = 1 gives 0.39 delta), so a particle may see several
images of one neighbour: all count. Every owned and x-halo particle within
delta of the strip [0, W_y) after a shift by k W_y (k = +-1 .. +-K,
K = ceil(delta / W_y)) is copied as an image; images and x-halo compose, since
x-halo particles get images too. Images keep the index of their source
(``src``), so fields computed later in the evaluation (the renormalised
gradient G) are refreshed by a gather instead of a new search.
"""


import math
from typing import Any

import warp as wp

from ..state import HALO, ParticleState


@wp.kernel
def _wrap(x: wp.array(dtype=wp.vec3d), width: wp.float64):
    i = wp.tid()
    p = x[i]
    y = p[1] - width * wp.floor(p[1] / width)
    if y >= width:  # floor rounding at the top edge
        y = y - width
    x[i] = wp.vec3d(p[0], y, p[2])


@wp.func
def _image_inside(y: wp.float64, k: int, width: wp.float64, delta: wp.float64):
    yk = y + wp.float64(k) * width
    return yk > -delta and yk < width + delta


@wp.kernel
def _count(x: wp.array(dtype=wp.vec3d), width: wp.float64, delta: wp.float64, kmax: int,
           count: wp.array(dtype=wp.int32)):
    i = wp.tid()
    y = x[i][1]
    c = int(0)
    for k in range(-kmax, kmax + 1):
        if k != 0 and _image_inside(y, k, width, delta):
            c += 1
    count[i] = c


@wp.kernel
def _write_pos(x: wp.array(dtype=wp.vec3d), width: wp.float64, delta: wp.float64, kmax: int,
               base: int, offset: wp.array(dtype=wp.int32), src: wp.array(dtype=wp.int32)):
    i = wp.tid()
    p = x[i]
    slot = base + offset[i]
    for k in range(-kmax, kmax + 1):
        if k != 0 and _image_inside(p[1], k, width, delta):
            x[slot] = wp.vec3d(p[0], p[1] + wp.float64(k) * width, p[2])
            src[slot] = i
            slot += 1


@wp.kernel
def _copy_from_src(field: wp.array(dtype=Any), src: wp.array(dtype=wp.int32), base: int):
    m = wp.tid()
    field[base + m] = field[src[base + m]]


class PeriodicImages:
    """Builds the y images of one rank's owned + halo particles."""

    def __init__(self, width: float, delta: float):
        self.width = float(width)
        self.delta = float(delta)
        self.kmax = max(1, math.ceil(delta / width))
        self._count = self._offset = None  # persistent scratch, grown as needed

    def _scratch(self, n: int, device):
        if self._count is None or self._count.shape[0] < n or self._count.device != device:
            size = max(n, int(1.25 * (self._count.shape[0] if self._count is not None else 0)))
            self._count = wp.empty(size, dtype=wp.int32, device=device)
            self._offset = wp.empty(size, dtype=wp.int32, device=device)
        return self._count[:n], self._offset[:n]

    def wrap(self, state: ParticleState) -> None:
        """Map owned y into [0, W_y)."""
        if state.n_own:
            wp.launch(_wrap, dim=state.n_own, inputs=[state["x"], self.width], device=state.device)

    def build(self, state: ParticleState) -> None:
        """Append the images after owned + x-halo slots (count first, then write)."""
        n_src = state.n_own + state.n_halo
        state.n_img = 0
        if n_src == 0:
            return
        dev = state.device
        count, offset = self._scratch(n_src, dev)
        wp.launch(_count, dim=n_src, inputs=[state["x"], self.width, self.delta, self.kmax, count], device=dev)
        wp.utils.array_scan(count, offset, inclusive=False)
        n_img = int(offset[n_src - 1 : n_src].numpy()[0] + count[n_src - 1 : n_src].numpy()[0])
        state.reserve(state.n_own, n_src + n_img)
        wp.launch(_write_pos, dim=n_src,
                  inputs=[state["x"], self.width, self.delta, self.kmax, n_src, offset, state["src"]], device=dev)
        state.n_img = n_img
        for name in HALO:
            if name != "x":
                self.refresh(state, name)

    def refresh(self, state: ParticleState, name: str) -> None:
        """Copy a field from each image's source (e.g. G after the gradient pass)."""
        if state.n_img:
            base = state.n_own + state.n_halo
            wp.launch(_copy_from_src, dim=state.n_img, inputs=[state[name], state["src"], base], device=state.device)
