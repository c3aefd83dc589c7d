"""delta-SPH density diffusion (SCHEME.md; Antuono et al. 2010):

    drho_i/dt |_diff = xi h c_s sum_j psi_ji . gradW_ij V_j
    psi_ji = 2 (rho_j - rho_i) (r_j - r_i) / |r_j - r_i|^2 - (G_i + G_j)

``mode`` picks the variant at compile time:

- ``"renormalized"``: the paper's form, with the L-renormalised gradients G;
- ``"molteni"``: Molteni & Colagrossi (2009), the same without the G terms;
- ``"off"``: no diffusion (the pair function is never called).

The returned pair function gives psi_ji . gradW_ij V_j; the caller multiplies
the sum by xi h c_s once.
"""

import warp as wp


def make_diffusion(scalar, mode: str):
    S = scalar
    V = wp.types.vector(3, S)
    with_gradient = mode == "renormalized"

    @wp.func
    def diffusion_pair(drho_ij: S, r_ij: V, r2: S, g_i: V, g_j: V, grad_w: V, vol_j: S):
        # drho_ij = rho_i - rho_j and r_ij = r_i - r_j, so
        # 2 (rho_j - rho_i)(r_j - r_i)/r^2 = 2 drho_ij r_ij / r^2
        psi = (S(2.0) * drho_ij / r2) * r_ij
        if wp.static(with_gradient):
            psi = psi - (g_i + g_j)
        return wp.dot(psi, grad_w) * vol_j

    return diffusion_pair
