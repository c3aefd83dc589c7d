"""Slab layout: which rank owns which x, as pure, MPI-free geometry.

Rank r owns ``[cut_{r-1}, cut_r)`` with cut_{-1} = -inf and cut_{n-1} = +inf,
so every x has exactly one owner even outside the tank. ``extent`` clips the
slab to the tank [0, L] for sizing grids.

>>> lay = SlabLayout(cuts=(1.0, 2.5), length=4.0)
>>> lay.n_ranks, lay.owner(np.array([0.2, 1.0, 3.9])).tolist()
[3, [0, 1, 2]]
>>> lay.halo_neighbours(1, delta=0.1)
[0, 2]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SlabLayout:
    """Interior cut positions (ascending, n_ranks - 1 of them) in a tank of length L [m]."""

    cuts: tuple[float, ...]
    length: float

    def __post_init__(self):
        if any(b < a for a, b in zip(self.cuts, self.cuts[1:])):
            raise ValueError(f"slab cuts must ascend: {self.cuts}")

    @classmethod
    def uniform(cls, n_ranks: int, length: float) -> "SlabLayout":
        return cls(tuple(length * r / n_ranks for r in range(1, n_ranks)), length)

    @property
    def n_ranks(self) -> int:
        return len(self.cuts) + 1

    def owner(self, x: np.ndarray) -> np.ndarray:
        """Owning rank of each x [m]."""
        return np.searchsorted(np.asarray(self.cuts), np.asarray(x), side="right").astype(np.int32)

    def bounds(self, rank: int) -> tuple[float, float]:
        """Owned interval [lo, hi) of a rank; infinite at the ends."""
        lo = -np.inf if rank == 0 else self.cuts[rank - 1]
        hi = np.inf if rank == self.n_ranks - 1 else self.cuts[rank]
        return float(lo), float(hi)

    def extent(self, rank: int) -> tuple[float, float]:
        """Owned interval clipped to the tank [0, L]."""
        lo, hi = self.bounds(rank)
        return max(lo, 0.0), min(hi, self.length)

    def halo_neighbours(self, rank: int, delta: float) -> list[int]:
        """Ranks whose slab lies within delta of this rank's slab (a symmetric relation)."""
        lo, hi = self.bounds(rank)
        out = []
        for r in range(self.n_ranks):
            if r == rank:
                continue
            a, b = self.bounds(r)
            if a < hi + delta and b > lo - delta:
                out.append(r)
        return out
