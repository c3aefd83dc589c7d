"""Renormalised density gradient, the "L" correction (SCHEME.md):

    M_i = sum_j (r_j - r_i) (x) gradW_ij V_j       (symmetric 3x3; 2x2 in 2D, padded with M_yy = 1)
    G_i = inverse(M_i) sum_j (rho_j - rho_i) gradW_ij V_j      [kg/m^4]

With this sign convention G_i is exact for any linear density field, at a free
surface too (tested). With mirrored walls (``mirror.py``) the sums include
the neighbours' mirror images, whose density is the hydrostatic extension. M_i and the raw gradient are accumulated in one
neighbour pass and combined per particle afterwards.

Fallback: a full support gives det(M_i) ~ 1 (0.84 measured on a jittered
lattice), a free surface about 0.5, the corner of a fluid block (support cut
on two sides) 0.03 to 0.1. Where det(M_i) falls below
``numerics.det_threshold`` (default 0.01: an isolated splash particle or a
thin sheet) L_i = I is used and the particle is counted (``fallback`` in the
diagnostics).
"""


import warp as wp

from .kernel import make_kernel_funcs
from .mirror import Mirrors, applies, ghost_drho, reflect
from .neighbors import Grid, cell_of, make_pair_access, make_row_range, sorted_struct
from .params import params_struct


def make_gradient_kernel(scalar, *, reach: int = 1, dim: int = 3, periodic_y: bool = False,
                         mirror: bool = False, max_registers: int = 0,
                         packed: bool = False, fast_math: bool = False):
    """The gradient kernel; ``mirror`` adds the pairs with mirror images across the walls.

    ``max_registers`` > 0 caps the registers per thread on CUDA (``__maxnreg__``;
    ``numerics.cuda_max_registers``); the CPU build ignores it. ``packed`` reads the
    neighbours' positions relative to the grid origin (``numerics.pair_positions``). ``fast_math``:
    as ``forces.make_derivative_kernel``'s (``numerics.fast_math``; CUDA builds only).
    """
    with_mirror = mirror
    S = scalar
    V = wp.types.vector(3, S)
    M33 = wp.types.matrix((3, 3), S)
    V6 = wp.types.vector(6, S)  # M's upper triangle (xx, xy, xz, yy, yz, zz): gradW_ij = F r_ij makes M symmetric
    # In 2D (x-z) the sum leaves M's y row and column zero: M + e_y e_y^T is the 2x2 block's inverse problem.
    y_fill = V6(S(0.0), S(0.0), S(0.0), S(1.0 if dim == 2 else 0.0), S(0.0), S(0.0))
    P = params_struct(scalar)
    Nb = sorted_struct(scalar)
    _, kernel_f = make_kernel_funcs(scalar)
    width, row_range, row_origin = make_row_range(reach, periodic_y)
    row_point, pair, pair_drho, pair_x = make_pair_access(scalar, packed)

    @wp.kernel(module="unique", enable_backward=False, grid_stride=False,
               cuda_max_registers=max_registers or None, module_options={"fast_math": bool(fast_math)})
    def renormalized_gradient(p: P, grid: Grid, nb: Nb, x: wp.array(dtype=wp.vec3d), drho: wp.array(dtype=S),
                              grad: wp.array(dtype=V),
                              n_fallback: wp.array(dtype=wp.int32), mir: Mirrors):
        i = wp.tid()
        xi = x[i]
        drho_i = drho[i]
        m = y_fill
        g = V()
        for r in range(mir.n):  # the particles themselves, then their mirror images (mirror.py)
            if applies(mir, r, xi):
                xc = xi
                sg = V(S(1.0), S(1.0), S(1.0))
                if wp.static(with_mirror):
                    xc = reflect(mir, r, xi)
                    sg = V(mir.sign[r])
                c = cell_of(grid, xc)
                for dz in range(width):
                    for dy in range(2 * grid.ry + 1):
                        rng = row_range(grid, c, dz, dy)
                        xp = row_point(row_origin(xc, grid, c, dy), grid)
                        for k in range(rng[0], rng[1]):  # sorted slots: nb.*[k] (neighbors.py)
                            r_ij, q = pair(nb, k, xp)
                            if wp.static(with_mirror):
                                r_ij = wp.cw_mul(sg, r_ij)
                            r2 = wp.dot(r_ij, r_ij)
                            if r2 < p.delta2:
                                drho_j = pair_drho(nb, k, q)
                                if wp.static(with_mirror):
                                    drho_j = drho_j + S(ghost_drho(mir, r, pair_x(nb, k)))
                                f = kernel_f(r2, p.inv_h2, p.inv_c1)
                                vol_j = nb.mass[k] / (p.rho0 + drho_j)
                                rf = (f * vol_j) * r_ij  # r_ij (x) gradW_ij V_j = r_ij (x) rf
                                m = m - V6(r_ij[0] * rf[0], r_ij[0] * rf[1], r_ij[0] * rf[2],
                                           r_ij[1] * rf[1], r_ij[1] * rf[2], r_ij[2] * rf[2])
                                g = g + (drho_j - drho_i) * rf
        mm = M33(m[0], m[1], m[2], m[1], m[3], m[4], m[2], m[4], m[5])
        if wp.determinant(mm) > p.det_min:
            grad[i] = wp.inverse(mm) * g
        else:
            grad[i] = g
            wp.atomic_add(n_fallback, 0, 1)

    return renormalized_gradient
