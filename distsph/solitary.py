"""The Serre-Green-Naghdi solitary wave's closed form, shared by the solver and the analysis.

The initial soliton of a case (:mod:`distsph.geometry`) and the SGN reference
(:mod:`distsph.analysis.sgn`) use the same wave, so its wave number lives here,
below both: the solver's package does not import the analysis.

SGN solitary wave of amplitude A [m] on depth H [m] (Serre 1953; e.g. Pitt,
Zoppou & Roberts 2018): eta = A sech^2(kappa (x - x0)),
kappa = sqrt(3 A / (4 H^2 (H + A))) [1/m], c = sqrt(g (H + A)) [m/s].
"""

from __future__ import annotations

import math


def solitary_wavenumber(A: float, H: float) -> float:
    """kappa = sqrt(3 A / (4 H^2 (H + A))) [1/m] of the SGN solitary wave of amplitude A on depth H [m]."""
    return math.sqrt(3.0 * A / (4.0 * H * H * (H + A)))
