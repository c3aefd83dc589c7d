"""Scheme parameters bundled in one ``wp.struct`` per precision.

Numbers that change with the case (h, c_s, wall stiffness, ...) are launch
arguments in this struct, so one compiled kernel serves every resolution;
choices that change the code (precision, which walls, which diffusion) are
compile-time constants of the kernel factories instead.
"""


import functools
import math

import warp as wp

from .kernel import normalization


@functools.cache
def params_struct(scalar):
    """The parameter struct type for one scalar type."""
    S = scalar
    V = wp.types.vector(3, S)

    @wp.struct
    class Params:
        inv_h2: S          # 1/h^2 [1/m^2]
        delta2: S          # support radius squared [m^2]
        c0: S              # kernel offset C0
        inv_c1: S          # 1/C1 [1/m^3]
        h: S               # smoothing length [m]
        cs: S              # sound speed [m/s]
        cs2: S             # c_s^2 [m^2/s^2]
        rho0: S            # reference density [kg/m^3]
        diff_coef: S       # xi h c_s [m^2/s]
        visc_coef: S       # alpha c_s [m/s] (the artificial viscosity, viscosity.py)
        gravity: V         # body acceleration [m/s^2]
        wall_k: S          # spring per unit mass [1/s^2]
        wall_c: S          # damper per unit mass [1/s]
        wall_dc: S         # contact distance [m]
        box_hi: wp.vec3d   # far wall planes (x = L, y = W, z = top) [m]
        det_min: S         # renormalisation fallback threshold on det(M_i)
        closing_eta2: S    # eta^2 of the step's closing term (timestep.py) [m^2]

    return Params


def make_params(cfg, precision):
    """Fill the struct from a validated Config (SCHEME.md constants)."""
    P = params_struct(precision.scalar)()
    h = cfg.h
    q = cfg.resolution.support
    c0, c1 = normalization(h, q, cfg.dim, cfg.physics.kernel_normalization)
    cs = cfg.sound_speed
    dx = cfg.dx
    k = cfg.walls.stiffness * (cs / dx) ** 2
    P.inv_h2 = 1.0 / h**2
    P.delta2 = cfg.resolution.delta**2
    P.c0 = c0
    P.inv_c1 = 1.0 / c1
    P.h = h
    P.cs = cs
    P.cs2 = cs * cs
    P.rho0 = cfg.physics.rho0
    P.diff_coef = cfg.physics.xi * h * cs
    P.visc_coef = cfg.physics.alpha * cs
    P.gravity = precision.vec3(0.0, 0.0, -cfg.physics.gravity)
    P.wall_k = k
    P.wall_c = cfg.walls.damping * math.sqrt(k)
    P.wall_dc = cfg.wall_contact  # with mirrored walls the spring is only a backstop (walls.py)
    P.box_hi = wp.vec3d(cfg.domain.length, cfg.width, cfg.domain.height)
    P.det_min = cfg.numerics.det_threshold
    P.closing_eta2 = cfg.closing_eta2
    return P
