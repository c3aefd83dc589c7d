"""Global diagnostics: particle count, mass, momentum, energies, extremes.

Each rank sums its owned particles on the device in float64 (one small
array leaves the device); the distributor adds the ranks. Kinetic energy
sum m v^2 / 2 [J], potential energy sum m g z [J], momentum sum m v [kg m/s].
"""


import numpy as np
import warp as wp

FIELDS = ("count", "mass", "px", "py", "pz", "kinetic", "potential", "rho_sum")


def make_diagnostics_kernel(scalar):
    S = scalar
    V = wp.types.vector(3, S)

    @wp.kernel(module="unique", enable_backward=False, grid_stride=False)
    def sums(x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=V), drho: wp.array(dtype=S),
             mass: wp.array(dtype=S), g: wp.float64, rho0: wp.float64,
             out: wp.array(dtype=wp.float64), vmax: wp.array(dtype=wp.float64)):
        i = wp.tid()
        m = wp.float64(mass[i])
        vi = wp.vec3d(v[i])
        wp.atomic_add(out, 0, wp.float64(1.0))
        wp.atomic_add(out, 1, m)
        wp.atomic_add(out, 2, m * vi[0])
        wp.atomic_add(out, 3, m * vi[1])
        wp.atomic_add(out, 4, m * vi[2])
        wp.atomic_add(out, 5, wp.float64(0.5) * m * wp.dot(vi, vi))
        wp.atomic_add(out, 6, m * g * x[i][2])
        wp.atomic_add(out, 7, rho0 + wp.float64(drho[i]))
        wp.atomic_max(vmax, 0, wp.length(vi))

    return sums


def local_sums(kernel, state, gravity: float, rho0: float) -> np.ndarray:
    """This rank's sums in FIELDS order, then the largest speed."""
    out = wp.zeros(len(FIELDS), dtype=wp.float64, device=state.device)
    vmax = wp.zeros(1, dtype=wp.float64, device=state.device)
    if state.n_own:
        wp.launch(kernel, dim=state.n_own,
                  inputs=[state["x"], state["v"], state["drho"], state["mass"], gravity, rho0, out, vmax],
                  device=state.device)
    return np.concatenate([out.numpy(), vmax.numpy()])


def global_diagnostics(kernel, state, dist, gravity: float, rho0: float) -> dict[str, float]:
    local = local_sums(kernel, state, gravity, rho0)
    total = dist.sum(local[:-1])
    out = dict(zip(FIELDS, total.tolist()))
    out["vmax"] = dist.max(local[-1])
    out["mean_density"] = out["rho_sum"] / out["count"] if out["count"] else float("nan")
    return out
