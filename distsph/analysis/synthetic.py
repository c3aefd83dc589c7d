"""Synthetic surface records of an exact KdV soliton, sampled like the solver.

The solver records, every t_s, the altitude of the highest particle in each
delta-sized cell along x, shifted up by dx (SCHEME.md, wave analysis; Toth
2017 sec. 7). :func:`soliton_record` builds the same arrays for a soliton
A(t) sech^2(k(t) (x - x_p(t))) (paper eqs. 3, 4) travelling towards -x, so
the analysis can be checked against known speeds. Units are SI.
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial import Polynomial

from . import wave


def soliton_record(*, amplitude: float = 0.045, amplitude_end: float | None = None,
                   speed: str | float = "c2", depth: float = 0.103, length: float = 10.13,
                   delta: float = 0.005, dx: float = 0.0019555, t_s: float = 0.033,
                   duration: float = 10.0, x_start: float | None = None, g: float = wave.GRAVITY,
                   quantise: bool = False) -> dict:
    """A sampled soliton record: the arrays of ``/surface`` in run.h5, plus the truth.

    ``amplitude`` [m] at t = 0 decays linearly to ``amplitude_end`` [m] at
    ``duration`` [s] (constant if None). ``speed``: ``"c2"`` or ``"c1"`` of the
    instantaneous amplitude (paper eqs. 6, 5) or a constant [m/s]; the crest
    moves as x_p(t) = x_start - int_0^t c dt (exact: c is a polynomial in t),
    from ``x_start`` (default L - 0.5 m). The still water fills ``depth`` [m]
    with layers of spacing ``dx`` whose centres are at (j + 1/2) dx, so the top
    particle sits at depth - dx/2 + eta and the sampled surface, top + dx, at
    depth + dx/2 + eta. Particles lie at x = (i + 1/2) dx; each cell
    [m delta, (m+1) delta) reports its highest particle. ``quantise=True``
    puts the top particle on the highest lattice layer at or below it, the
    layers spaced dx below the still top particle (eta floored to dx).

    Returns a dict: ``time`` (nt,), ``x`` (nc,), ``height`` (nt, nc) [m],
    ``attrs`` (the ``/surface`` attributes), ``level`` (depth + dx/2, m) and
    ``true`` = {``x_p``, ``A``, ``c``} (nt,) at the sample times.
    """
    time = t_s * np.arange(int(np.floor(duration / t_s + 1e-9)) + 1)
    amp = Polynomial([amplitude, ((amplitude_end if amplitude_end is not None else amplitude)
                                  - amplitude) / duration])
    c_poly = _speed_polynomial(speed, amp, depth, g)
    x0 = length - 0.5 if x_start is None else x_start
    x_p = x0 - c_poly.integ()(time)
    x_part = dx * (np.arange(int(np.floor(length / dx))) + 0.5)
    eta = np.stack([wave.kdv_profile(x_part, a, xp, depth) for a, xp in zip(amp(time), x_p)])
    top = depth - 0.5 * dx + (np.floor(eta / dx + 1e-9) * dx if quantise else eta)
    x_cell, height = _cell_maxima(x_part, top + dx, delta, length)
    attrs = {"depth_nominal": depth, "depth_filled": depth, "dx": dx, "delta": delta,
             "length": length, "sample_interval": t_s}
    return {"time": time, "x": x_cell, "height": height, "attrs": attrs, "level": depth + 0.5 * dx,
            "true": {"x_p": x_p, "A": amp(time), "c": c_poly(time)}}


def _speed_polynomial(speed, amp: Polynomial, depth: float, g: float) -> Polynomial:
    """c(t) [m/s] as a polynomial in t, for c2 or c1 of the linear amplitude A(t)."""
    c_0 = wave.c0(g, depth)
    a = amp / depth
    if speed == "c2":
        return c_0 * (1.0 + 0.5 * a - 0.15 * a * a)
    if speed == "c1":
        return c_0 * (1.0 + 0.5 * a)
    if isinstance(speed, (int, float)):
        return Polynomial([float(speed)])
    raise ValueError(f"soliton_record: speed must be 'c2', 'c1' or a number in m/s (got {speed!r})")


def _cell_maxima(x_part, values, delta: float, length: float):
    """Cell centres (nc,) and per-cell maxima (nt, nc) of ``values`` (nt, np); NaN if empty."""
    n_cells = int(np.ceil(length / delta - 1e-9))
    x_cell = delta * (np.arange(n_cells) + 0.5)
    cell = np.minimum((x_part / delta).astype(int), n_cells - 1)
    starts = np.flatnonzero(np.r_[True, cell[1:] != cell[:-1]])
    out = np.full((values.shape[0], n_cells), np.nan)
    out[:, cell[starts]] = np.maximum.reduceat(values, starts, axis=1)
    return x_cell, out
