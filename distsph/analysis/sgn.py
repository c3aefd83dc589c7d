"""A depth-averaged reference for the dam-break wave: the Serre-Green-Naghdi equations.

The SPH solver and the two theories of SCHEME.md ("Wave analysis") disagree
in ways that need a third, independent answer: how large is the wave that the
paper's dam break launches, and how fast does it travel, when nothing
dissipates? The fully nonlinear, weakly dispersive Serre-Green-Naghdi (SGN)
equations answer that for a flat bottom in one horizontal dimension, at the
cost of a tridiagonal solve per stage. They keep a solitary wave of any
amplitude permanent (exactly: c = sqrt(g (H + A))), dissipate nothing but the
scheme's own limiter error, and cannot break; they are the long-wave model of
an inviscid fluid, not of the SPH scheme.

Equations (Pitt, Zoppou & Roberts 2018, "Behaviour of the Serre equations in
the presence of steep gradients revisited", Wave Motion 76), depth h [m],
depth-averaged velocity u [m/s], g [m/s^2]:

    G = u h - (1/3) (h^3 u_x)_x
    h_t + (u h)_x = 0
    G_t + (u G + g h^2 / 2 - (2/3) h^3 u_x^2)_x = 0

Discretisation: cells of width dx between walls at x = 0 and x = L (u = 0
there, by reflected ghost cells); Kurganov-Tadmor central-upwind fluxes with
minmod-limited linear reconstruction of h, u and G; u_x at a face by the
central difference of the cell values; u from G by a tridiagonal solve
(parallel cyclic reduction, vectorised); two-stage SSP Runge-Kutta with
dt = cfl dx / max(|u| + sqrt(g h)). Second order where the solution is smooth.

:func:`dam_break` runs the paper's channel (or any case's [[fluid]] blocks)
and returns the free surface every sample interval, the record that
``distsph reference`` writes as a run directory for ``distsph analyze``.
"""

from __future__ import annotations

import math

import numpy as np

from ..solitary import solitary_wavenumber
from .wave import GRAVITY


def tridiagonal_solve(lower, diag, upper, rhs):
    """x with lower[i] x[i-1] + diag[i] x[i] + upper[i] x[i+1] = rhs[i] (lower[0], upper[-1] unused).

    Parallel cyclic reduction: log2(n) vectorised sweeps, stable for the
    diagonally dominant systems of :func:`velocity`.
    """
    a, b, c, d = (np.array(v, dtype=float) for v in (lower, diag, upper, rhs))
    a[0], c[-1] = 0.0, 0.0
    n, s = b.size, 1
    while s < n:
        am, bm, cm, dm = _shift(a, s, 0.0), _shift(b, s, 1.0), _shift(c, s, 0.0), _shift(d, s, 0.0)
        ap, bp, cp, dp = _shift(a, -s, 0.0), _shift(b, -s, 1.0), _shift(c, -s, 0.0), _shift(d, -s, 0.0)
        alpha, gamma = -a / bm, -c / bp
        a, c = alpha * am, gamma * cp
        b = b + alpha * cm + gamma * ap
        d = d + alpha * dm + gamma * dp
        s *= 2
    return d / b


def _shift(v, s: int, fill: float):
    """v[i - s] at i (fill outside the range)."""
    out = np.full_like(v, fill)
    if s > 0:
        out[s:] = v[:-s]
    else:
        out[:s] = v[-s:]
    return out


def velocity(h, G, dx: float):
    """u [m/s] from G = u h - (1/3)(h^3 u_x)_x with u = 0 at both walls (reflected ghosts)."""
    k = 1.0 / (3.0 * dx * dx)
    face = 0.5 * (h[1:] ** 3 + h[:-1] ** 3) * k  # h^3 / (3 dx^2) at the n - 1 inner faces
    diag = h.astype(float).copy()
    diag[:-1] += face
    diag[1:] += face
    diag[0] += 2.0 * h[0] ** 3 * k  # the wall face: ghost u = -u
    diag[-1] += 2.0 * h[-1] ** 3 * k
    off = np.concatenate(([0.0], -face))
    return tridiagonal_solve(off, diag, np.concatenate((-face, [0.0])), G)


def _minmod(a, b):
    return np.where(a * b > 0.0, np.sign(a) * np.minimum(np.abs(a), np.abs(b)), 0.0)


def _faces(q, odd: bool):
    """Left and right states at the n + 1 faces of cells with two reflected ghosts a side."""
    sign = -1.0 if odd else 1.0
    g = np.concatenate(([sign * q[1], sign * q[0]], q, [sign * q[-1], sign * q[-2]]))
    slope = _minmod(g[1:-1] - g[:-2], g[2:] - g[1:-1])
    right_face, left_face = g[1:-1] + 0.5 * slope, g[1:-1] - 0.5 * slope
    return right_face[:-1], left_face[1:], g


def tendency(h, G, dx: float, g: float = GRAVITY):
    """(dh/dt, dG/dt, u) of the SGN equations on the cells [SI]."""
    u = velocity(h, G, dx)
    hl, hr, _ = _faces(h, odd=False)
    ul, ur, ug = _faces(u, odd=True)
    gl, gr, _ = _faces(G, odd=True)
    ux = (ug[2:-1] - ug[1:-2]) / dx
    h3 = (0.5 * (hl + hr)) ** 3
    fh_l, fh_r = hl * ul, hr * ur
    fg_l = ul * gl + 0.5 * g * hl**2 - (2.0 / 3.0) * h3 * ux**2
    fg_r = ur * gr + 0.5 * g * hr**2 - (2.0 / 3.0) * h3 * ux**2
    a = np.maximum(np.abs(ul) + np.sqrt(g * hl), np.abs(ur) + np.sqrt(g * hr))
    fh = 0.5 * (fh_l + fh_r) - 0.5 * a * (hr - hl)
    fg = 0.5 * (fg_l + fg_r) - 0.5 * a * (gr - gl)
    return -(fh[1:] - fh[:-1]) / dx, -(fg[1:] - fg[:-1]) / dx, u


def step(h, G, dx: float, cfl: float = 0.3, g: float = GRAVITY, dt_max: float = math.inf):
    """One SSP-RK2 step of at most ``dt_max`` [s]; returns (h, G, dt [s])."""
    dh, dG, u = tendency(h, G, dx, g)
    dt = min(cfl * dx / float(np.max(np.abs(u) + np.sqrt(g * h))), dt_max)
    h1, G1 = h + dt * dh, G + dt * dG
    dh1, dG1, _ = tendency(h1, G1, dx, g)
    return 0.5 * (h + h1 + dt * dh1), 0.5 * (G + G1 + dt * dG1), dt


def initial_G(h, u, dx: float):
    """G of a state (h, u) on the cells, u = 0 at the walls."""
    h3 = h**3
    ug = np.concatenate(([-u[0]], u, [-u[-1]]))
    hg = np.concatenate(([h3[0]], h3, [h3[-1]]))
    flux = 0.5 * (hg[1:] + hg[:-1]) * (ug[1:] - ug[:-1]) / dx
    return u * h - (flux[1:] - flux[:-1]) / (3.0 * dx)


def solitary_wave(x, A: float, H: float, x0: float, g: float = GRAVITY):
    """The SGN solitary wave (h, u) [m, m/s] of amplitude A [m] at x0 [m], travelling towards -x.

    h = H + A sech^2(kappa (x - x0)), kappa = sqrt(3 A / (4 H^2 (H + A))),
    c = sqrt(g (H + A)), u = -c (h - H) / h.
    """
    kappa = solitary_wavenumber(A, H)
    h = H + A / np.cosh(kappa * (np.asarray(x, dtype=float) - x0)) ** 2
    return h, -math.sqrt(g * (H + A)) * (h - H) / h


def run_record(h, u, dx: float, t_end: float, t_s: float, cfl: float = 0.3, g: float = GRAVITY):
    """Integrate from (h, u) to t_end [s]; the depth every t_s [s] as (time (nt,), height (nt, n))."""
    if not t_s > 0:  # every sample time would be 0: the step to the next one is 0 and time never moves
        raise ValueError(f"run_record: the sample interval t_s must be > 0 [s] (got {t_s!r})")
    G = initial_G(np.asarray(h, dtype=float), np.asarray(u, dtype=float), dx)
    h = np.asarray(h, dtype=float).copy()
    times, rows, t, k = [], [], 0.0, 0
    while True:
        if t >= k * t_s - 1e-12:
            times.append(t)
            rows.append(h.copy())
            k += 1
        if t >= t_end - 1e-12:
            break
        h, G, dt = step(h, G, dx, cfl, g, dt_max=min(k * t_s, t_end) - t)  # lands on the sample times
        t += dt
        if not np.all(np.isfinite(h)) or np.min(h) <= 0.0:
            raise FloatingPointError(f"SGN: the depth left (0, inf) at t = {t:.4f} s")
    return np.array(times), np.array(rows)


def dam_break(blocks, length: float, dx: float, t_end: float, t_s: float, *, smooth: float | None = None,
              solitons=(), cfl: float = 0.3, g: float = GRAVITY):
    """The case's fluid released at t = 0: (x (n,), time (nt,), height (nt, n)) [m, s, m].

    ``blocks``: [(x0, x1, top)] [m]; the depth is the highest top among the
    blocks holding each point, at rest, and each cell takes its mean over the
    cell (:func:`cell_means`: a block edge inside a cell fills that cell in
    part, so the volume is the blocks' own). ``smooth`` [m] (default: one cell)
    is the standard deviation of a Gaussian that rounds the steps of that
    initial depth (reflected at the walls, so the volume is kept): the SGN
    equations have no solution for a sharp step. ``solitons``: [(x0, A, H)]
    [m], solitary waves (:func:`solitary_wave`) added on top, with their
    velocity.
    """
    n = int(round(length / dx))
    dx = length / n
    x = (np.arange(n) + 0.5) * dx
    h = cell_means(blocks, length, n)
    h = _gaussian_smooth(h, (smooth if smooth is not None else dx) / dx)
    u = np.zeros(n)
    for x0, amp, depth in solitons:
        hs, us = solitary_wave(x, amp, depth, x0, g)
        u = (h * u + hs * us) / (h + hs - depth)  # the wave's volume flux added to the flow's
        h = h + hs - depth
    times, height = run_record(h, u, dx, t_end, t_s, cfl, g)
    return x, times, height


def cell_means(blocks, length: float, n: int) -> np.ndarray:
    """Mean over each of n equal cells of [0, length] of the highest block top at x [m].

    The depth is piecewise constant between the blocks' edges, so its running
    integral is exact at those edges and linear between them; the cell means
    are that integral's differences at the cell edges. A stretch of the bottom
    that no block covers is refused, however narrow: SGN has no dry bed, and a
    gap inside one cell would otherwise pass as a shallower cell.
    """
    cuts = np.unique(np.clip([0.0, length] + [e for b in blocks for e in b[:2]], 0.0, length))
    mids = 0.5 * (cuts[:-1] + cuts[1:])
    tops = np.zeros(mids.size)
    for x0, x1, top in blocks:
        tops = np.where((mids >= x0) & (mids < x1), np.maximum(tops, top), tops)
    dry = np.flatnonzero(tops <= 0.0)
    if dry.size:
        from ..schema import ConfigError  # a case's geometry: exit 2 from the CLI

        i = dry[0]
        raise ConfigError(f"SGN dam break: no fluid block covers x in [{cuts[i]:.6g}, {cuts[i + 1]:.6g}] m; "
                          "the fluid blocks must cover the whole bottom (no dry bed): extend them to the "
                          "walls, or start from the blocks the SPH lattice fills (distsph reference --lattice)")
    integral = np.concatenate(([0.0], np.cumsum(tops * np.diff(cuts))))
    return np.diff(np.interp(np.linspace(0.0, length, n + 1), cuts, integral)) * n / length


def _gaussian_smooth(h, sigma_cells: float):
    """h convolved with a Gaussian of sigma_cells cells, reflected at both ends."""
    if sigma_cells <= 0.0:
        return h
    r = int(math.ceil(4.0 * sigma_cells))
    w = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma_cells) ** 2)
    padded = np.concatenate((h[r - 1::-1], h, h[:-r - 1:-1]))
    return np.convolve(padded, w / w.sum(), mode="valid")
