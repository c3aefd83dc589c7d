"""Linear equation of state (SCHEME.md): p = c_s^2 (rho - rho_0).

The density is stored as the perturbation drho = rho - rho_0, so the pressure
is formed without cancellation: p = c_s^2 drho [Pa].
"""

import warp as wp


def make_eos(scalar):
    S = scalar

    @wp.func
    def pressure(drho: S, cs2: S):
        return cs2 * drho

    return pressure
