"""Penalty-force free-slip walls (SCHEME.md, boundaries; Sun, Sakai & Yamada 2013).

A Voigt spring and damper act along the wall normal only, so the wall is
exactly free-slip. For a particle at distance d from a wall with inward normal
n and overlap e = d_c - d > 0:

    a_wall = (k e - c (v . n)) n        [m/s^2], zero while e <= 0.

Defaults (``[walls]``): d_c = dx/2 (the initial lattice distance),
k = (c_s/dx)^2 and c = 2 sqrt(k) (critical damping). With dt ~ 0.2 h/c_s this
keeps sqrt(k) dt ~ 0.17 at every resolution; it holds the one-sided-support
load on the bottom layer (of order 2 g H / (sqrt(pi) h), over a hundred g)
with an overlap of a few hundredths of dx (the still-water test measures it).

Walls are the planes of the box [0, L] x [0, W] x [0, top]; which ones exist
is a compile-time choice, so a case without walls runs no wall code at all.

With mirrored walls (``physics.wall_model = "mirror"``, mirror.py) the same
spring is a backstop with d_c = ``walls.mirror_contact`` dx (default 0.15 dx,
against the lattice's 0.5 dx): the images alone do not keep a particle off
the wall plane, since the pair with its own image pushes with the Gaussian's
gradient, which vanishes at contact, and pulls under tension. Measured
without it: the 2D dam break collapsed its step with a particle on the
right-hand wall and its own image (at 20 mm without diffusion, t = 0.29 s;
at 15 mm with the renormalised diffusion, t = 0.92 s; docs/tradeoffs.md);
with 0.15 dx both ran on (to 0.6 s and, from the 0.5 s checkpoint, to
1.0 s). The coarse still tank never comes within 0.15 dx of a wall (its
figures are the same with and without the backstop); 0.25 dx touched in its
start-up sloshing (largest speed 0.103 c0 against 0.089).
"""


import warp as wp

from .params import params_struct

# wall name -> (axis, side): side 0 is the plane at 0, side 1 the plane at box_hi
WALL_AXES = {"x_min": (0, 0), "x_max": (0, 1), "y_min": (1, 0), "y_max": (1, 1), "z_min": (2, 0), "z_max": (2, 1)}


def make_penalty(scalar):
    """A Warp function penalty(d, vn, P): k e - c vn for overlap e = d_c - d > 0, else 0 [m/s^2], the
    acceleration along a wall's inward normal of a particle at distance d [m] moving at vn = v . n [m/s]."""
    S = scalar
    P = params_struct(scalar)

    @wp.func
    def penalty(d: S, vn: S, p: P):
        e = p.wall_dc - d
        if e > S(0.0):
            return p.wall_k * e - p.wall_c * vn
        return S(0.0)

    return penalty


def make_wall_accel(scalar, walls: tuple[str, ...]):
    """A Warp function a_wall(x, v, P) for the given set of walls."""
    S = scalar
    V = wp.types.vector(3, S)
    P = params_struct(scalar)
    on = [name in walls for name in ("x_min", "x_max", "z_min", "z_max")]
    penalty = make_penalty(scalar)

    @wp.func
    def wall_accel(x: wp.vec3d, v: V, p: P):
        a = V()
        if wp.static(on[0]):
            a[0] = a[0] + penalty(S(x[0]), v[0], p)
        if wp.static(on[1]):
            a[0] = a[0] - penalty(S(p.box_hi[0] - x[0]), -v[0], p)
        if wp.static(on[2]):
            a[2] = a[2] + penalty(S(x[2]), v[2], p)
        if wp.static(on[3]):
            a[2] = a[2] - penalty(S(p.box_hi[2] - x[2]), -v[2], p)
        return a

    return wall_accel


def make_wall_force_kernel(scalar, walls: tuple[str, ...]):
    """Kernel summing each wall's force on the fluid along its inward normal, sum_i m_i penalty_i [N], into
    ``lower[axis]`` (the wall at 0) and ``upper[axis]`` (the far wall), float64 (diagnostics): positive a
    push, negative the damper's pull on a particle leaving the wall. Each wall's own term, not the sign of
    the sum: booked by sign, a pull from x = L counted as a push from x = 0 (1278 N for one 1 kg particle
    leaving at 1 m/s), and the bottom's pulls went to the top."""
    S = scalar
    V = wp.types.vector(3, S)
    P = params_struct(scalar)
    on = [name in walls for name in ("x_min", "x_max", "z_min", "z_max")]
    penalty = make_penalty(scalar)

    @wp.kernel(module="unique", enable_backward=False, grid_stride=False)
    def wall_force(p: P, x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=V), mass: wp.array(dtype=S),
                   lower: wp.array(dtype=wp.float64), upper: wp.array(dtype=wp.float64)):
        i = wp.tid()
        xi = x[i]
        vi = v[i]
        m = wp.float64(mass[i])
        if wp.static(on[0]):
            wp.atomic_add(lower, 0, m * wp.float64(penalty(S(xi[0]), vi[0], p)))
        if wp.static(on[1]):
            wp.atomic_add(upper, 0, m * wp.float64(penalty(S(p.box_hi[0] - xi[0]), -vi[0], p)))
        if wp.static(on[2]):
            wp.atomic_add(lower, 2, m * wp.float64(penalty(S(xi[2]), vi[2], p)))
        if wp.static(on[3]):
            wp.atomic_add(upper, 2, m * wp.float64(penalty(S(p.box_hi[2] - xi[2]), -vi[2], p)))

    return wall_force
