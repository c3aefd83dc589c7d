"""The derivative pass: one neighbour loop that sums every pair term.

For each owned particle i it evaluates, from SCHEME.md,

- continuity (``continuity.py``) plus density diffusion (``diffusion.py``),
- the pressure force (``momentum.py``) with the linear EOS (``eos.py``),
  and, where the case names it, the artificial viscosity (``viscosity.py``),
- gravity and the penalty walls (``walls.py``), or the mirrored ghost walls
  (``mirror.py``: the pairs with the neighbours' mirror images),
- the particle's CFL bracket (``timestep.py``), reduced with ``atomic_min``
  (and stored per particle when ``dt_each`` is not empty: the failure path
  that names the particle setting a collapsed step, ``Solver._limiter``).

The terms live in their own modules as Warp functions; this module only
fuses them into one pass so each pair is read once. What the scene does not
need is not compiled in: ``diffusion="off"`` drops the diffusion sum,
``viscosity=False`` the viscous sum, an empty wall set the wall code, the
penalty model the ghost transforms.

The loop nest over images, rows and sorted slots is written out here and in
``gradient.py`` (the pair access inside it is shared: ``neighbors.py``). A
shared nest, a ``wp.func`` body returning an accumulator struct, has not
been tried: this is the loop whose register use was tuned
(``numerics.cuda_max_registers``), so such a change needs ``benchmarks/throughput.py``
rerun on a GPU beside the current code.
"""


import warp as wp

from .continuity import make_continuity
from .diffusion import make_diffusion
from .eos import make_eos
from .kernel import make_kernel_funcs
from .momentum import make_momentum
from .mirror import Mirrors, applies, ghost_drho, reflect
from .neighbors import Grid, cell_of, make_pair_access, make_row_range, sorted_struct
from .params import params_struct
from .timestep import make_dt_candidate
from .viscosity import make_viscosity
from .walls import make_wall_accel


def make_derivative_kernel(scalar, *, walls: tuple[str, ...], diffusion: str, reach: int = 1,
                           periodic_y: bool = False, mirror: bool = False, max_registers: int = 0,
                           packed: bool = False, viscosity: bool = False, fast_math: bool = False):
    """The derivative kernel; ``walls`` are the penalty walls, ``mirror`` adds the ghost-wall pairs.

    ``max_registers`` > 0 caps the registers per thread on CUDA (``__maxnreg__``;
    ``numerics.cuda_max_registers``); the CPU build ignores it. ``packed`` reads the
    neighbours' positions relative to the grid origin (``numerics.pair_positions``). ``fast_math``
    builds the kernel's module with nvcc's ``--use_fast_math`` (``numerics.fast_math``: approximate
    division, square root and exp); Warp's CPU build ignores it.
    """
    S = scalar
    V = wp.types.vector(3, S)
    P = params_struct(scalar)
    Nb = sorted_struct(scalar)
    _, kernel_f = make_kernel_funcs(scalar)
    width, row_range, row_origin = make_row_range(reach, periodic_y)
    row_point, pair, pair_drho, pair_x = make_pair_access(scalar, packed)
    continuity_pair = make_continuity(scalar)
    diffusion_pair = make_diffusion(scalar, diffusion)
    pressure_pair = make_momentum(scalar)
    viscous_pair = make_viscosity(scalar)
    pressure = make_eos(scalar)
    wall_accel = make_wall_accel(scalar, walls)
    dt_candidate = make_dt_candidate(scalar)
    with_diffusion = diffusion != "off"
    with_gradient = diffusion == "renormalized"  # G is read only by the renormalised diffusion
    with_walls = len(walls) > 0
    with_mirror = mirror
    with_viscosity = viscosity

    @wp.kernel(module="unique", enable_backward=False, grid_stride=False,
               cuda_max_registers=max_registers or None, module_options={"fast_math": bool(fast_math)})
    def derivatives(p: P, grid: Grid, nb: Nb, x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=V),
                    drho: wp.array(dtype=S), grad: wp.array(dtype=V),
                    acc: wp.array(dtype=V), ddrho: wp.array(dtype=S), dt_min: wp.array(dtype=S), mir: Mirrors,
                    dt_each: wp.array(dtype=S)):
        i = wp.tid()
        xi = x[i]
        vi = v[i]
        drho_i = drho[i]
        rho_i = p.rho0 + drho_i
        p_i = pressure(drho_i, p.cs2)
        g_i = grad[i]
        conv = S(0.0)
        diff = S(0.0)
        force = V()
        visc = V()
        vmax = S(0.0)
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
                            if r2 < p.delta2 and r2 > S(0.0):
                                gw = kernel_f(r2, p.inv_h2, p.inv_c1) * r_ij
                                drho_j = pair_drho(nb, k, q)
                                v_j = nb.v[k]
                                g_j = V()
                                if wp.static(with_gradient):
                                    g_j = nb.grad[k]
                                if wp.static(with_mirror):
                                    drho_j = drho_j + S(ghost_drho(mir, r, pair_x(nb, k)))
                                    v_j = wp.cw_mul(sg, v_j)
                                    g_j = wp.cw_mul(sg, g_j) + V(mir.grad_0[r])
                                m_j = nb.mass[k]
                                rho_j = p.rho0 + drho_j
                                vol_j = m_j / rho_j
                                v_ij = vi - v_j
                                conv = conv + continuity_pair(rho_i, v_ij, gw, vol_j)
                                if wp.static(with_diffusion):
                                    diff = diff + diffusion_pair(drho_i - drho_j, r_ij, r2, g_i, g_j, gw, vol_j)
                                force = force + pressure_pair(p_i, pressure(drho_j, p.cs2), gw, vol_j)
                                if wp.static(with_viscosity):
                                    visc = visc + viscous_pair(v_ij, r_ij, r2, gw, rho_i, rho_j, m_j, p.h)
                                vmax = wp.max(vmax, wp.abs(wp.dot(v_ij, r_ij)) / (r2 + p.closing_eta2))
        a = force / rho_i + p.gravity
        if wp.static(with_viscosity):
            a = a + p.visc_coef * visc
        if wp.static(with_walls):
            a = a + wall_accel(xi, vi, p)
        acc[i] = a
        ddrho[i] = conv + p.diff_coef * diff
        dt_i = dt_candidate(a, vmax, p.h, p.cs)
        wp.atomic_min(dt_min, 0, dt_i)
        if dt_each.shape[0] > 0:  # empty but on the failure path: one branch per particle
            dt_each[i] = dt_i

    return derivatives
