"""Monaghan's artificial viscosity (Monaghan 1992; the delta-SPH of Antuono et al. 2010 carries one), off by default:

    dv_i/dt |_visc = -sum_j m_j Pi_ij gradW_ij                                   [m/s^2]
    Pi_ij = -alpha c_s mu_ij / rho_bar_ij   where v_ij . r_ij < 0, else 0
    mu_ij = h v_ij . r_ij / (r_ij^2 + 0.01 h^2),   rho_bar_ij = (rho_i + rho_j) / 2

with r_ij = r_i - r_j, v_ij = v_i - v_j. The paper's scheme is inviscid
(SCHEME.md); this term is not part of it and runs only where a case names it
(``physics.viscosity = "artificial"``, ``physics.alpha``).

Why a case may need it: pressure alone cannot stop two particles that close
on each other, since the Gaussian's gradient F(r) r vanishes at contact. The
viscous pair force is F(r) r_ij Pi_ij ~ F(0) alpha c_s h v_ij . r_ij r_ij /
(0.01 h^2) near r = 0: finite, and it opposes the closing speed itself. Only
approaching pairs feel it, and it is central and antisymmetric, so linear and
angular momentum stay conserved (tested). Its shear viscosity in the
continuum limit is of order alpha h c_s / 8 in 2D and / 10 in 3D [m^2/s]
(Monaghan 2005, Sec. 4.4, derived for the cubic spline; the constant
depends on the kernel's second moment).
"""

import warp as wp


def make_viscosity(scalar):
    S = scalar
    V = wp.types.vector(3, S)

    @wp.func
    def viscous_pair(v_ij: V, r_ij: V, r2: S, grad_w: V, rho_i: S, rho_j: S, m_j: S, h: S):
        """-m_j Pi_ij gradW_ij / (alpha c_s): the caller multiplies the sum by alpha c_s once."""
        vr = wp.dot(v_ij, r_ij)
        out = V()
        if vr < S(0.0):
            mu = h * vr / (r2 + S(0.01) * h * h)
            out = (m_j * S(2.0) * mu / (rho_i + rho_j)) * grad_w
        return out

    return viscous_pair
