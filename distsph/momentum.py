"""Inviscid momentum, pressure part (SCHEME.md, governing equations):

    dv_i/dt = -(1/rho_i) sum_j (p_i + p_j) gradW_ij V_j + g + a_wall,i   [m/s^2]

The pair term is antisymmetric once multiplied by m_i, so linear momentum is
conserved to round-off (tested). The caller divides the sum by rho_i once.
"""

import warp as wp


def make_momentum(scalar):
    S = scalar
    V = wp.types.vector(3, S)

    @wp.func
    def pressure_pair(p_i: S, p_j: S, grad_w: V, vol_j: S):
        return -(p_i + p_j) * vol_j * grad_w

    return pressure_pair
