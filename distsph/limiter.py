"""Which particle sets a collapsed time step, and why (the failure path of ``Solver.step``).

Each particle's CFL bracket (``timestep.py``, SCHEME.md) is

    min( sqrt(h / |a_i|),  h / (c_s + h max_j |v_ij . r_ij| / r_ij^2) ),

so a collapsed step (``time.dt_min_ratio``) is set by one particle: either
its acceleration blew up, or a neighbour closes on it from very near. The
second is how an inviscid scheme usually dies: two particles pressed onto
one point (the Gaussian's gradient vanishes at r = 0, so nothing pushes them
apart), where even a tiny closing speed over a tiny distance gives a huge
|v_ij . r_ij| / r_ij^2. Measured: Molteni diffusion on the 2D solitary wave
at delta = 25 mm merged the two particles in the bottom corner at the
right-hand wall to 1.5e-11 m by t = 3.0 s and collapsed the step at
t = 3.17 s (docs/tradeoffs.md).

``limiting_particle`` names that particle, the term and, for the closing
term, the neighbour, their distance and their closing speed. It is host
numpy over one rank's slots (owned and halo), run once on the way out.
"""

from __future__ import annotations

import math

import numpy as np


def closest_closing(xi: np.ndarray, vi: np.ndarray, x: np.ndarray, v: np.ndarray, delta: float,
                    period_y: float = 0.0) -> tuple[int, float, float]:
    """The neighbour j of a particle at xi [m] with velocity vi [m/s] that has the largest |v_ij . r_ij| / r_ij^2.

    x, v: every slot's position [m] and velocity [m/s]; neighbours lie within
    ``delta`` [m], with their periodic y images when ``period_y`` [m] > 0.
    Returns (slot j, |r_ij| [m], closing speed |v_ij . r_ij| / |r_ij| [m/s]); j = -1 when none.
    """
    reach = math.ceil(delta / period_y) if period_y > 0.0 else 0
    best = (-1, math.inf, 0.0, -1.0)  # slot, distance, closing speed, term
    v_ij = vi - v
    for k in range(-reach, reach + 1):
        r = xi - x - np.array([0.0, k * period_y, 0.0])
        r2 = np.einsum("ij,ij->i", r, r)
        near = np.flatnonzero((r2 < delta * delta) & (r2 > 0.0))
        if near.size == 0:
            continue
        rate = np.abs(np.einsum("ij,ij->i", v_ij[near], r[near]))
        term = rate / r2[near]
        m = int(np.argmax(term))
        if term[m] > best[3]:
            dist = math.sqrt(r2[near[m]])
            best = (int(near[m]), dist, float(rate[m]) / dist, float(term[m]))
    return best[:3]


def limiting_particle(dt_each: np.ndarray, fields: dict, n_own: int, *, h: float, cs: float, delta: float,
                      dx: float, period_y: float = 0.0) -> tuple[float, str]:
    """(its bracket [s], a sentence) for the owned particle with the smallest bracket ``dt_each`` [s].

    ``fields``: host copies of every slot's "x", "v", "acc", "gid" (owned first).
    (inf, "") when the rank owns no particle.
    """
    if n_own == 0:
        return math.inf, ""
    i = int(np.argmin(dt_each[:n_own]))
    x, v, acc, gid = (fields[k] for k in ("x", "v", "acc", "gid"))
    where = f"global id {int(gid[i])} at ({x[i, 0]:.4f}, {x[i, 1]:.4f}, {x[i, 2]:.4f}) m"
    amag = float(np.linalg.norm(acc[i]))
    by_force = math.sqrt(h / amag) if amag > 0.0 else math.inf
    j, dist, speed = closest_closing(x[i], v[i], x, v, delta, period_y)
    if j < 0 or by_force <= h / (cs + h * speed / dist):
        return float(dt_each[i]), f"the step is set by {where}: its acceleration {amag:.3g} m/s^2"
    return float(dt_each[i]), (f"the step is set by {where}: global id {int(gid[j])} closes on it at "
                               f"{speed:.3g} m/s from {dist:.3g} m ({dist / dx:.3g} dx) away")
