"""Midpoint predictor-corrector (SCHEME.md, time integration).

1. derivatives at state n: drho^n, a^n
2. ``predict``: save state n, then rho' = rho^n + dt/2 drho^n, v' = v^n + dt/2 a^n,
   r' = r^n + dt/2 v^n
3. derivatives at the predicted state: drho', a'
4. ``correct``: rho^{n+1} = rho^n + dt drho', v^{n+1} = v^n + dt a', r^{n+1} = r^n + dt v'

r^n is not kept: the corrector writes r^{n+1} = r' + dt (v' - v^n / 2), which
equals r^n + dt v' and saves 24 bytes per particle. The increment is formed in
the arithmetic precision and added to the float64 position.

The step size lives on the device, ``dt = [CFL dt_min, dt used]`` [s] in
float64 (``step_size``; ``dt used`` is 0 when the candidate is not finite
or not positive, so the predictor still names the bad particles but moves
nothing): a one-rank step then needs no host value and is replayed as one
captured graph (``solver.py``); with several ranks the host takes the global
minimum and writes the same two numbers.

The predictor checks the state the step starts from and the corrector the
state it ends with: a non-finite value or a position beyond a wall plane is
counted and the largest offending global id recorded (``health`` = [count and
id after the step, count and id at its start]), so the host sees it within
the step, read once with the step's other scalars. The start-of-step count
names the particle that went bad before its neighbours caught it.
"""


from typing import Any

import warp as wp

from .params import params_struct


@wp.kernel(enable_backward=False, grid_stride=False)
def step_size(dt_min: wp.array(dtype=Any), cfl: wp.float64, dt: wp.array(dtype=wp.float64)):
    """dt = [cfl * dt_min [s], the same where finite and positive, else 0]."""
    raw = cfl * wp.float64(dt_min[0])
    dt[0] = raw
    if wp.isfinite(raw) and raw > wp.float64(0.0):
        dt[1] = raw
    else:
        dt[1] = wp.float64(0.0)


def make_integrator(scalar, walls: tuple[str, ...]):
    """Return the (predict, correct) kernels for one precision and wall set."""
    S = scalar
    V = wp.types.vector(3, S)
    P = params_struct(scalar)
    check = [name in walls for name in ("x_min", "x_max", "z_min", "z_max")]

    @wp.func
    def outside(x: wp.vec3d, p: P):
        bad = False
        if wp.static(check[0]):
            bad = bad or x[0] < wp.float64(0.0)
        if wp.static(check[1]):
            bad = bad or x[0] > p.box_hi[0]
        if wp.static(check[2]):
            bad = bad or x[2] < wp.float64(0.0)
        if wp.static(check[3]):
            bad = bad or x[2] > p.box_hi[2]
        return bad

    @wp.func
    def flag(x: wp.vec3d, v: V, d: S, p: P, g: wp.int32, health: wp.array(dtype=wp.int32), slot: int):
        if not (wp.isfinite(x) and wp.isfinite(v) and wp.isfinite(d)) or outside(x, p):
            wp.atomic_add(health, slot, 1)
            wp.atomic_max(health, slot + 1, g)

    @wp.kernel(module="unique", enable_backward=False, grid_stride=False)
    def predict(p: P, x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=V), drho: wp.array(dtype=S),
                acc: wp.array(dtype=V), ddrho: wp.array(dtype=S), dt_s: wp.array(dtype=wp.float64),
                v0: wp.array(dtype=V), drho0: wp.array(dtype=S),
                gid: wp.array(dtype=wp.int32), health: wp.array(dtype=wp.int32)):
        i = wp.tid()
        half = S(0.5) * S(dt_s[1])
        xn = x[i]
        vn = v[i]
        flag(xn, vn, drho[i], p, gid[i], health, 2)  # the state the step starts from
        v0[i] = vn
        drho0[i] = drho[i]
        x[i] = xn + wp.vec3d(half * vn)
        v[i] = vn + half * acc[i]
        drho[i] = drho[i] + half * ddrho[i]

    @wp.kernel(module="unique", enable_backward=False, grid_stride=False)
    def correct(p: P, x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=V), drho: wp.array(dtype=S),
                acc: wp.array(dtype=V), ddrho: wp.array(dtype=S), dt_s: wp.array(dtype=wp.float64),
                v0: wp.array(dtype=V), drho0: wp.array(dtype=S),
                gid: wp.array(dtype=wp.int32), health: wp.array(dtype=wp.int32)):
        i = wp.tid()
        dt = S(dt_s[1])
        vh = v[i]
        vold = v0[i]
        xn = x[i] + wp.vec3d(dt * (vh - S(0.5) * vold))
        vn = vold + dt * acc[i]
        dn = drho0[i] + dt * ddrho[i]
        x[i] = xn
        v[i] = vn
        drho[i] = dn
        flag(xn, vn, dn, p, gid[i], health, 0)

    return predict, correct
