"""Scalar types of a run: float32 (default) or float64 arithmetic.

Positions are always float64 (``wp.vec3d``): near x = 8 m the float32 spacing
is about 1e-6 m, comparable to a particle's displacement in one step
(SCHEME.md, precision). Pair distances are formed in float64 and then cast to
the arithmetic type. Densities are stored as the perturbation rho - rho_0, so
float32 keeps the small differences that density diffusion and the gradient
need.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp


@dataclass(frozen=True)
class Precision:
    """The Warp and NumPy types of one precision choice."""

    name: str

    @property
    def scalar(self):
        return wp.float32 if self.name == "float32" else wp.float64

    @property
    def vec3(self):
        return wp.types.vector(3, self.scalar)

    @property
    def mat33(self):
        return wp.types.matrix((3, 3), self.scalar)

    @property
    def np(self):
        return np.float32 if self.name == "float32" else np.float64

    @property
    def big(self) -> float:
        """A finite 'infinity' for min-reductions."""
        return 3.0e38 if self.name == "float32" else 1.0e300
