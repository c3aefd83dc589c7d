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
term, the neighbour (or a mirror image across a mirrored wall, the
particle's own among them), their distance and their closing speed. It is
host numpy over one rank's slots (owned and halo), run once on the way out.
Measured: mirrored walls on the same case (at 20 mm without diffusion,
t = 0.29 s; at 15 mm with the renormalised diffusion, t = 0.92 s) collapsed
with a particle at the right-hand wall, x = L, and its own image
(docs/tradeoffs.md).
"""

from __future__ import annotations

import math

import numpy as np


def images(xi: np.ndarray, reflections: list[dict] | None) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """(S, o, label) of every image set a particle at xi [m] pairs with: itself, then each mirror that applies.

    ``reflections``: ``mirror.reflections`` (identity first); None or [] for no mirrored walls. A
    reflection applies where lo < xi < hi (within delta of each of its walls), as in the kernels.
    """
    out = [(np.ones(3), np.zeros(3), "")]
    for r in (reflections or [])[1:]:
        if np.all(np.asarray(r["lo"]) < xi) and np.all(xi < np.asarray(r["hi"])):
            out.append((np.asarray(r["sign"], float), np.asarray(r["offset"], float), _wall_words(r)))
    return out


def _wall_words(r: dict) -> str:
    """'the wall x = 10.13 m' (or 'the corner of x = 0 m and z = 0 m') of one reflection."""
    planes = [f"{'xyz'[ax]} = {r['offset'][ax] / 2:.4g} m" for ax in range(3) if r["sign"][ax] < 0]
    return f"the wall {planes[0]}" if len(planes) == 1 else "the corner of " + " and ".join(planes)


def closest_closing(xi: np.ndarray, vi: np.ndarray, x: np.ndarray, v: np.ndarray, delta: float,
                    period_y: float = 0.0, reflections: list[dict] | None = None,
                    eta2: float = 0.0) -> tuple[int, float, float, str, float]:
    """The neighbour j of a particle at xi [m] with velocity vi [m/s] with the largest |v_ij . r_ij| / (r_ij^2 + eta2).

    x, v: every slot's position [m] and velocity [m/s]; neighbours lie within
    ``delta`` [m], with their periodic y images when ``period_y`` [m] > 0 and
    their mirror images x_j' = S x_j + o, v_j' = S v_j across the mirrored walls
    near xi (``reflections``; the particle's own image among them).
    ``eta2`` [m^2]: the step's softening (``time.closing_softening`` h^2, timestep.py).
    Returns (slot j, |r_ij| [m], closing speed |v_ij . r_ij| / |r_ij| [m/s],
    the wall of the image or "" for a particle itself, the term [1/s]); j = -1 when none.
    """
    reach = math.ceil(delta / period_y) if period_y > 0.0 else 0
    best = (-1, math.inf, 0.0, "", -1.0)  # slot, distance, closing speed, wall, term
    for sign, offset, wall in images(xi, reflections):
        xs, v_ij = x * sign + offset, vi - v * sign
        for k in range(-reach, reach + 1):
            r = xi - xs - np.array([0.0, k * period_y, 0.0])
            r2 = np.einsum("ij,ij->i", r, r)
            near = np.flatnonzero((r2 < delta * delta) & (r2 > 0.0))
            if near.size == 0:
                continue
            rate = np.abs(np.einsum("ij,ij->i", v_ij[near], r[near]))
            term = rate / (r2[near] + eta2)
            m = int(np.argmax(term))
            if term[m] > best[4]:
                dist = math.sqrt(r2[near[m]])
                best = (int(near[m]), dist, float(rate[m]) / dist, wall, float(term[m]))
    return best


def limiting_particle(dt_each: np.ndarray, fields: dict, n_own: int, *, h: float, cs: float, delta: float,
                      dx: float, period_y: float = 0.0, reflections: list[dict] | None = None,
                      eta2: float = 0.0) -> tuple[float, str]:
    """(its bracket [s], a sentence) for the owned particle with the smallest bracket ``dt_each`` [s].

    ``fields``: host copies of every slot's "x", "v", "acc", "gid" (owned first);
    ``reflections``: the mirrored walls (``mirror.reflections``), None for penalty walls;
    ``eta2`` [m^2]: the closing term's softening (timestep.py).
    (inf, "") when the rank owns no particle.
    """
    if n_own == 0:
        return math.inf, ""
    i = int(np.argmin(dt_each[:n_own]))
    x, v, acc, gid = (fields[k] for k in ("x", "v", "acc", "gid"))
    where = f"global id {int(gid[i])} at ({x[i, 0]:.4f}, {x[i, 1]:.4f}, {x[i, 2]:.4f}) m"
    amag = float(np.linalg.norm(acc[i]))
    by_force = math.sqrt(h / amag) if amag > 0.0 else math.inf
    j, dist, speed, wall, term = closest_closing(x[i], v[i], x, v, delta, period_y, reflections, eta2)
    if j < 0 or by_force <= h / (cs + h * term):
        return float(dt_each[i]), f"the step is set by {where}: its acceleration {amag:.3g} m/s^2"
    who = f"global id {int(gid[j])}"
    if wall:
        who = f"its own mirror image across {wall}" if j == i else f"the mirror image of {who} across {wall}"
    hint = "" if eta2 > 0.0 else " (time.closing_softening = 0.01, Monaghan's, bounds this term: timestep.py)"
    return float(dt_each[i]), (f"the step is set by {where}: {who} closes on it at "
                               f"{speed:.3g} m/s from {dist:.3g} m ({dist / dx:.3g} dx) away{hint}")
