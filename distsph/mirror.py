"""Mirrored ghost walls: the alternative to the penalty force for plane walls.

With ``physics.wall_model = "mirror"`` a particle i within delta of a wall
plane also sums over the mirror images j' of its neighbours across that plane
(and across both planes at a corner), so its kernel support is complete at
the wall. For a reflection R(x) = S x + o (S diagonal, entries +-1):

    x_j' = R(x_j)                       position [m]
    v_j' = S v_j                        free slip: the normal velocity flips
    rho_j' = rho_j + rho_0 / c_s^2 g . (x_j' - x_j)
                                        the hydrostatic extension (p = c_s^2 (rho - rho_0)
                                        grows by rho_0 g . dx across the wall)
    G_j' = S G_j + rho_0 / c_s^2 (g - S g)
                                        the gradient of that extended field
    m_j' = m_j

(the mirrored ghost particles of Colagrossi & Landrini 2003, with the density
continued hydrostatically, the usual correction under gravity). Pairs with ghosts enter every sum of the pair (the renormalised
gradient, continuity, diffusion, pressure, the CFL bracket); the only wall
force is the penalty spring as a backstop within ``walls.mirror_contact`` dx
of a wall (walls.py: the images alone let a particle reach the wall plane).
The candidates of the ghost pairs are the neighbours of R(x_i),
since |x_i - R(x_j)| = |R(x_i) - x_j|: the neighbour loop walks the stencil
once more around R(x_i) and forms r_ij' = S (R(x_i) - x_j). The grid is
padded by at least delta beyond every wall, so R(x_i) is always inside it.

Reflections are the non-empty sets of mirrored walls without two opposite
walls (x_min and x_max are never both within delta of a particle): for the
channel's x_min, x_max, z_min these are 5 (x_min, x_max, z_min and the two
bottom corners). Reflection r applies to particle i when x_i is inside its
box ``lo < x_i < hi`` (within delta of each of its walls).
"""

from itertools import combinations

import numpy as np
import warp as wp

from .walls import WALL_AXES


@wp.struct
class Mirrors:
    """The reflections of one case, index 0 the identity (the particles themselves)."""

    n: int                                # reflections, the identity included
    sign: wp.array(dtype=wp.vec3d)        # S (diagonal)
    offset: wp.array(dtype=wp.vec3d)      # o [m]
    lo: wp.array(dtype=wp.vec3d)          # reflection r applies where lo < x < hi [m]
    hi: wp.array(dtype=wp.vec3d)
    drho_x: wp.array(dtype=wp.vec3d)      # rho_0/c_s^2 (S - 1) g [kg/m^4]: rho_j' - rho_j = drho_x . x_j + drho_0
    drho_0: wp.array(dtype=wp.float64)    # rho_0/c_s^2 g . o [kg/m^3]
    grad_0: wp.array(dtype=wp.vec3d)      # rho_0/c_s^2 (g - S g) [kg/m^4]


def reflections(walls: tuple[str, ...], box_hi: tuple[float, float, float], delta: float) -> list[dict]:
    """The reflections (identity first) as host data: sign, offset, lo, hi."""
    out = [{"sign": (1.0, 1.0, 1.0), "offset": (0.0, 0.0, 0.0), "lo": (-np.inf,) * 3, "hi": (np.inf,) * 3}]
    for k in range(1, len(walls) + 1):
        for group in combinations(walls, k):
            axes = [WALL_AXES[w][0] for w in group]
            if len(set(axes)) < len(axes):
                continue
            sign, offset = [1.0, 1.0, 1.0], [0.0, 0.0, 0.0]
            lo, hi = [-np.inf] * 3, [np.inf] * 3
            for w in group:
                ax, side = WALL_AXES[w]
                plane = box_hi[ax] if side else 0.0
                sign[ax], offset[ax] = -1.0, 2.0 * plane
                if side:
                    lo[ax] = plane - delta
                else:
                    hi[ax] = plane + delta
            out.append({"sign": tuple(sign), "offset": tuple(offset), "lo": tuple(lo), "hi": tuple(hi)})
    return out


def mirror_reflections(cfg) -> list[dict]:
    """The reflections of a case: its mirrored walls' (``wall_model = "mirror"``), or the identity alone."""
    walls = tuple(cfg.physics.walls) if cfg.physics.wall_model == "mirror" else ()
    return reflections(walls, (cfg.domain.length, cfg.width, cfg.domain.height), cfg.resolution.delta)


def build_mirrors(cfg, device) -> Mirrors:
    """The Mirrors struct of a case ("mirror" wall model), or the identity alone ("penalty")."""
    refl = mirror_reflections(cfg)
    g = np.array([0.0, 0.0, -cfg.physics.gravity])
    scale = cfg.physics.rho0 / cfg.sound_speed**2
    sign = np.array([r["sign"] for r in refl])
    offset = np.array([r["offset"] for r in refl])
    m = Mirrors()
    m.n = len(refl)
    m.sign = wp.array(sign, dtype=wp.vec3d, device=device)
    m.offset = wp.array(offset, dtype=wp.vec3d, device=device)
    m.lo = wp.array(np.array([r["lo"] for r in refl]), dtype=wp.vec3d, device=device)
    m.hi = wp.array(np.array([r["hi"] for r in refl]), dtype=wp.vec3d, device=device)
    m.drho_x = wp.array(scale * (sign - 1.0) * g, dtype=wp.vec3d, device=device)
    m.drho_0 = wp.array(scale * offset @ g, dtype=wp.float64, device=device)
    m.grad_0 = wp.array(scale * (g - sign * g), dtype=wp.vec3d, device=device)
    return m


def count_reflections(cfg) -> int:
    """How many reflections the kernels loop over (1: the identity only, no mirrored walls)."""
    return len(mirror_reflections(cfg))


@wp.func
def applies(m: Mirrors, r: int, x: wp.vec3d):
    """Reflection r is used for a particle at x [m] (always for r = 0)."""
    lo = m.lo[r]
    hi = m.hi[r]
    return x[0] > lo[0] and x[0] < hi[0] and x[1] > lo[1] and x[1] < hi[1] and x[2] > lo[2] and x[2] < hi[2]


@wp.func
def reflect(m: Mirrors, r: int, x: wp.vec3d):
    """R_r(x) [m]."""
    return wp.cw_mul(m.sign[r], x) + m.offset[r]


@wp.func
def ghost_drho(m: Mirrors, r: int, xj: wp.vec3d):
    """rho_j' - rho_j [kg/m^3] for the image of a particle at xj [m] in reflection r (hydrostatic)."""
    return wp.dot(m.drho_x[r], xj) + m.drho_0[r]
