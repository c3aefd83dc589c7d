"""Rank-local particle arrays (structure of arrays, fixed capacity).

Slots are laid out as::

    [0, n_own)                      owned particles (this rank integrates them)
    [n_own, n_own + n_halo)         x-halo: copies of other ranks' particles

(periodic y needs no image slots: the neighbour loops shift, ``neighbors.py``).

``SHARED`` fields exist for every slot (neighbour kernels read them);
``OWNED`` fields only for owned particles. ``MIGRATE`` lists what travels with
a particle that changes rank (the n-state v^n, rho^n too, since migration
happens between predictor and corrector; r^n is not stored, see
``integrator.py``). Capacities grow by 25 % (or to what is
needed) and the counts are always known before data is written, so nothing is
ever truncated.
"""

from __future__ import annotations

import numpy as np
import warp as wp

SHARED = ("x", "v", "drho", "mass", "gid", "grad")
OWNED = ("v0", "drho0", "acc", "ddrho")
MIGRATE = ("x", "v", "drho", "mass", "gid", "v0", "drho0")
HALO = ("x", "v", "drho", "mass", "gid")


class ParticleState:
    """Owns the device arrays of one rank."""

    def __init__(self, device, precision, n_own: int = 0, cap_own: int = 16, cap_all: int = 32):
        self.device = device
        self.prec = precision
        self.cap_own = max(cap_own, 16)
        self.cap_all = max(cap_all, self.cap_own)
        self.n_own = n_own
        self.n_halo = 0
        self.arrays: dict[str, wp.array] = {}
        for name in SHARED + OWNED:
            self.arrays[name] = wp.zeros(self._cap(name), dtype=self.dtype(name), device=device)

    def dtype(self, name: str):
        p = self.prec
        return {"x": wp.vec3d, "gid": wp.int32,
                "v": p.vec3, "v0": p.vec3, "acc": p.vec3, "grad": p.vec3,
                "drho": p.scalar, "drho0": p.scalar, "ddrho": p.scalar, "mass": p.scalar}[name]

    def _cap(self, name: str) -> int:
        return self.cap_own if name in OWNED else self.cap_all

    def __getitem__(self, name: str) -> wp.array:
        return self.arrays[name]

    @property
    def n_total(self) -> int:
        return self.n_own + self.n_halo

    def reserve(self, n_own: int, n_all: int) -> None:
        """Grow so that n_own owned and n_all slots in all fit; contents are kept."""
        grow_own = n_own > self.cap_own
        grow_all = n_all > self.cap_all or (grow_own and self.cap_own > self.cap_all)
        if grow_own:
            self.cap_own = max(n_own, int(1.25 * self.cap_own))
        if grow_all:
            self.cap_all = max(n_all, int(1.25 * self.cap_all), self.cap_own)
        for name, arr in list(self.arrays.items()):
            cap = self.cap_own if name in OWNED else self.cap_all
            if arr.shape[0] < cap:
                new = wp.zeros(cap, dtype=arr.dtype, device=self.device)
                keep = min(arr.shape[0], self.n_own if name in OWNED else self.n_total)
                if keep:
                    wp.copy(new, arr, count=keep)
                self.arrays[name] = new

    def load_owned(self, fields: dict[str, np.ndarray]) -> None:
        """Replace the owned particles by host data (keys of MIGRATE or a subset)."""
        n = len(fields["x"])
        self.n_halo = 0
        self.n_own = 0
        self.reserve(n, n)
        self.n_own = n
        for name, data in fields.items():
            if n:
                src = wp.array(np.ascontiguousarray(data), dtype=self.dtype(name), device=self.device)
                wp.copy(self.arrays[name], src, count=n)

    def owned_numpy(self, names=MIGRATE) -> dict[str, np.ndarray]:
        """Host copies of the owned particles' fields."""
        return {name: self.arrays[name].numpy()[: self.n_own].copy() for name in names}

    def nbytes(self) -> int:
        """Device bytes held by the particle arrays."""
        return sum(a.capacity for a in self.arrays.values())
