"""Slab layout: which rank owns which x, as pure, MPI-free geometry.

Rank r owns ``[cut_{r-1}, cut_r)`` with cut_{-1} = -inf and cut_{n-1} = +inf,
so every x has exactly one owner even outside the tank. ``extent`` clips the
slab to the tank [0, L] for sizing grids.

>>> lay = SlabLayout(cuts=(1.0, 2.5), length=4.0)
>>> lay.n_ranks, lay.owner(np.array([0.2, 1.0, 3.9])).tolist()
(3, [0, 1, 2])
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
        """Ranks whose slab lies within delta [m] of this rank's slab.

        The relation must be symmetric: each rank posts a receive for every
        rank it names, so a pair that only one of its ranks names hangs the
        exchange. Each pair is therefore judged by one expression, the gap
        between the lower rank's upper cut and the upper rank's lower cut,
        which both ranks compute alike (``hi_r + delta > lo_s`` and
        ``lo_s - delta < hi_r`` can round apart: cuts 0.12000000000000002 and
        0.14 at delta 0.02 did).
        """
        return [r for r in range(self.n_ranks) if r != rank and self._near(min(r, rank), max(r, rank), delta)]

    def _near(self, r: int, s: int, delta: float) -> bool:
        """Whether slabs r < s are within delta: adjacent, or the gap between them under delta."""
        return s == r + 1 or self.cuts[s - 1] - self.cuts[r] < delta
