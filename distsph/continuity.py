"""Continuity, convective part (SCHEME.md, governing equations):

    drho_i/dt |_conv = rho_i sum_j (v_i - v_j) . gradW_ij V_j    [kg/m^3/s]
"""

import warp as wp


def make_continuity(scalar):
    S = scalar
    V = wp.types.vector(3, S)

    @wp.func
    def continuity_pair(rho_i: S, v_ij: V, grad_w: V, vol_j: S):
        return rho_i * wp.dot(v_ij, grad_w) * vol_j

    return continuity_pair
