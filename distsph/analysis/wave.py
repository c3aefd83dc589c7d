"""Solitary-wave theory and measurements on the sampled surface (pure numpy).

Implements SCHEME.md, "Wave analysis" (Toth 2017, sections 2, 6 and 7):
the wave speeds c0, c1, c2 (paper eqs. 1, 5, 6) and the laws they truncate
(the exact Euler solitary wave, euler_soliton.py; SGN's), the KdV soliton shape
(eqs. 3, 4), the smoothed wave
speed, the RMS error sigma_II (eq. 22), the still-water level and the shape
fit at t = 6.6 s (Fig. 7; 6.6 s L / 10 in a tank under 10 m), the gauges' extremes; the peak
tracking on the delta-sized surface grid is peak.py's. Units are SI (m, s) throughout. The wave travels
towards -x; speeds are reported as positive numbers.
"""

from __future__ import annotations

import logging
from typing import NamedTuple

import numpy as np

from . import euler_soliton
from .peak import track_peak  # also wave.track_peak for report.py and the tests

log = logging.getLogger(__name__)

PAPER_STRETCH = (9.0, 4.0)
"""The paper's analysis stretch (FAR, NEAR): 9 m to 4 m measured from the right-hand end x = L [m]."""


PAPER_CHANNEL = 10.0
"""The length of the paper's channel [m] that its stretch is measured in (the ambient water of its 10.13 m tank)."""


def paper_scale(length: float) -> float:
    """How the paper's stretch and fit time scale to a tank of length ``length`` [m]: 1 in a tank at least as
    long as its 10 m channel, else L / 10 (the defaults below)."""
    return min(length, PAPER_CHANNEL) / PAPER_CHANNEL


def default_stretch(length: float) -> tuple[float, float]:
    """Where speeds are measured when none is asked [m from x = L]: the paper's 9 to 4 m in a tank at least
    as long as its 10 m channel, else their proportions 0.9 L to 0.4 L (the default case's 2 m tank: 1.8 to
    0.8 m). The two meet at L = 10 m, so the default is continuous; the paper's 9 m in a tank under 10 m put
    the stretch's far end within a wave's length of the wall x = 0 (at 9.13 m, 0.13 m from it: the last
    speed was the crest's run-up on the wall, +4.2 % from c2, and sigma_II 11 times the 10.13 m tank's)."""
    return (PAPER_STRETCH[0] * paper_scale(length), PAPER_STRETCH[1] * paper_scale(length))


PAPER_T_FIT = 6.6
"""The paper's time of the KdV shape fit (Fig. 7) in its 10.13 m tank [s]."""


def default_t_fit(length: float) -> float:
    """The shape fit's time when none is asked [s]: the paper's 6.6 s in a tank at least 10 m long, else
    6.6 s L / 10, scaled as :func:`default_stretch` is. A wave of the same depth then stands at the same
    proportion of the tank (in the paper's tank 7.6 m from x = L, inside its stretch); 6.6 s in a 3 m tank
    fitted the last sample, the crest in the first cell at the wall x = 0."""
    return PAPER_T_FIT * paper_scale(length)


GRAVITY = 9.81
"""Default gravitational acceleration g [m/s^2] (SCHEME.md, dam-break channel)."""

RESAMPLE_CHOICES = ("filter", "fine")


# --------------------------------------------------------------------------- theory


def c0(g: float, H: float) -> float:
    """Linear shallow-water speed c0 = sqrt(g H) [m/s] (paper eq. 1).

    ``g`` in m/s^2, ``H`` the ambient depth in m.
    """
    return float(np.sqrt(g * H))


def c1(A_over_H, c0: float):
    """First-order (KdV) soliton speed c1 = c0 (1 + A/(2H)) [m/s] (paper eq. 5)."""
    a = np.asarray(A_over_H, dtype=float)
    return c0 * (1.0 + 0.5 * a)


def c2(A_over_H, c0: float):
    """Second-order speed c2 = c0 (1 + A/(2H) - 3A^2/(20H^2)) [m/s] (paper eq. 6, Halasz 2009)."""
    a = np.asarray(A_over_H, dtype=float)
    return c0 * (1.0 + 0.5 * a - 0.15 * a * a)


def c_euler(A_over_H, c0: float):
    """Speed [m/s] of the exact Euler solitary wave of each A/H (euler_soliton.py; NaN beyond 0.79).

    The law the SPH scheme's equations have; c1 and c2 are its first two truncations.
    """
    return euler_soliton.speed(A_over_H, c0)


def c_sgn(A_over_H, c0: float):
    """SGN's solitary-wave speed c0 sqrt(1 + A/H) [m/s], exact for the SGN equations (sgn.py)."""
    return c0 * np.sqrt(1.0 + np.asarray(A_over_H, dtype=float))


SOLITON_LAWS = {"SGN": ("SGN", c_sgn)}
"""The solitary-wave speed law of a record's own equations, by its ``model``; any other model: Euler."""


def soliton_law(model: str | None):
    """(name, speed function) of the steady solitary wave of the equations ``model`` solves."""
    return SOLITON_LAWS.get(model or "SPH", ("Euler", c_euler))


def kdv_wavenumber(A, H: float):
    """Effective wave number k = sqrt(3A / (4H^3)) [1/m] (paper eq. 4); A, H in m."""
    return np.sqrt(3.0 * np.asarray(A, dtype=float) / (4.0 * H**3))


def kdv_profile(x, A: float, x_p: float, H: float):
    """KdV soliton elevation A sech^2(k (x - x_p)) [m] (paper eqs. 3, 4).

    ``x`` positions [m], ``A`` amplitude [m], ``x_p`` peak position [m],
    ``H`` ambient depth [m]. sech^2 is evaluated as 4 e^-2|u| / (1 + e^-2|u|)^2
    so that it never overflows far from the peak.
    """
    u = np.abs(kdv_wavenumber(A, H) * (np.asarray(x, dtype=float) - x_p))
    e = np.exp(-2.0 * u)
    return A * 4.0 * e / (1.0 + e) ** 2


# --------------------------------------------------------------------------- wave speed


class SpeedSeries(NamedTuple):
    """Wave speeds from :func:`wave_speed`; arrays (n,), n may be 0."""

    t: np.ndarray
    """times t_k [s]"""
    c: np.ndarray
    """speeds c_k [m/s], positive towards -x"""
    A: np.ndarray
    """smoothed amplitudes A_k [m]"""
    x: np.ndarray
    """smoothed peak positions at t_k [m]"""
    resample: str
    """'filter' (grid spacing window*t_s, the paper's) or 'fine' (every sample)"""
    reversed: int = 0
    """speeds in the stretch towards +x (a wave reflected from x = 0, a lost track), left out of the series"""


def wave_speed(time, x_p, A, *, t_s: float, window: int = 20, resample: str = "filter",
               x_range=None) -> SpeedSeries:
    """Smoothed wave speed c_k and amplitude A_k (SCHEME.md, wave analysis; paper sec. 7).

    ``time`` (nt,) [s], ``x_p`` and ``A`` (nt,) [m] from :func:`track_peak`,
    ``t_s`` the sample interval [s]. x_p and A are smoothed by a moving average
    of ``window`` samples (the paper's 20 t_s), differentiated by central
    differences of the smoothed series, and either resampled by linear
    interpolation on the uniform grid t = m * window * t_s (``"filter"``, the
    paper's choice, about seven speeds per run) or kept at every smoothed
    sample (``"fine"``). Only points whose smoothed peak lies in
    ``x_range = (x_lo, x_hi)`` [m] are kept (the paper: [L - 9, L - 4]).
    NaN samples void every speed whose window they touch. A speed towards +x (c <= 0: a wave reflected
    from x = 0 into the window, in a short tank or a long record) is left out and counted (``reversed``):
    pooled, one such speed made sigma_II 1.77 of an SGN reference of the default case to t = 2.5 s.
    """
    if resample not in RESAMPLE_CHOICES:
        raise ValueError(f"wave_speed: resample must be one of {RESAMPLE_CHOICES} (got {resample!r})")
    t_c, x_c, c, a_c = _smoothed_speed(time, x_p, A, window)
    if resample == "filter" and t_c.size:
        t_c, x_c, c, a_c = _resample(t_c, (x_c, c, a_c), window * t_s)
    keep = np.isfinite(c) & np.isfinite(a_c) & np.isfinite(x_c)
    if x_range is not None:
        keep &= (x_c >= x_range[0]) & (x_c <= x_range[1])
    reverse = keep & (c <= 0)  # not the wave that runs towards x = 0: left out, counted
    if np.any(reverse):
        log.warning("wave_speed: %d speeds towards +x left out (a wave reflected in the window?)",
                    int(np.sum(reverse)))
    keep &= ~reverse
    return SpeedSeries(t_c[keep], c[keep], a_c[keep], x_c[keep], resample, int(np.sum(reverse)))


def moving_average(values, window: int):
    """Moving average of ``window`` consecutive samples, mode 'valid': (n - window + 1,)."""
    values = np.asarray(values, dtype=float)
    if values.size < window:
        return np.empty(0)
    return np.convolve(values, np.full(window, 1.0 / window), mode="valid")


def _smoothed_speed(time, x_p, A, window: int):
    """Smoothed (t, x_p, c, A) at the interior smoothed samples; c = -dx_p/dt [m/s]."""
    if window < 1:
        raise ValueError(f"wave_speed: window must be >= 1 samples (got {window})")
    t_m, x_m, a_m = (moving_average(v, window) for v in (time, x_p, A))
    if t_m.size < 3:
        return (np.empty(0),) * 4
    c = -(x_m[2:] - x_m[:-2]) / (t_m[2:] - t_m[:-2])
    return t_m[1:-1], x_m[1:-1], c, a_m[1:-1]


def _resample(t, series, spacing: float):
    """Linear interpolation of each series onto t = m * spacing inside [t[0], t[-1]]."""
    grid = spacing * np.arange(np.ceil(t[0] / spacing - 1e-9), np.floor(t[-1] / spacing + 1e-9) + 1)
    return (grid, *(np.interp(grid, t, s) for s in series))


# --------------------------------------------------------------------------- errors and levels


def sigma_II(c_k, A_k, H: float, c0: float) -> float:
    """RMS deviation from the second-order speed, over c0 (paper eq. 22, SCHEME.md).

    sigma_II = sqrt(mean((c_k - c2(A_k/H))^2)) / c0; ``c_k`` [m/s], ``A_k`` [m],
    ``H`` [m], ``c0`` [m/s]. NaN when there are no speeds.
    """
    return _rms_rel(c_k, c2(np.asarray(A_k, dtype=float) / H, c0), c0)


def rms_c1(c_k, A_k, H: float, c0: float) -> float:
    """The same RMS as :func:`sigma_II` against the first-order speed c1 (paper eq. 5)."""
    return _rms_rel(c_k, c1(np.asarray(A_k, dtype=float) / H, c0), c0)


def deviation_from_c2(c_k, A_k, H: float, c0: float):
    """Per-sample relative deviation (c_k - c2(A_k/H)) / c2(A_k/H) [-] (SCHEME.md, wave analysis).

    sigma_II pools these into one number; this keeps them apart, so that a wave still settling
    where the stretch begins (a few slow first speeds) shows apart from a bias of every speed.
    ``c_k`` [m/s], ``A_k`` [m], ``H`` [m], ``c0`` [m/s].
    """
    c_theory = c2(np.asarray(A_k, dtype=float) / H, c0)
    return (np.asarray(c_k, dtype=float) - c_theory) / c_theory


def deviation_from_soliton(c_k, A_k, H: float, c0: float, model: str | None):
    """Per-sample (c_k - c_s) / c_s [-], c_s the steady solitary wave's speed under ``model``'s own law.

    A dam-break wave still settling towards its solitary wave shows here alone:
    what is left is neither a truncation of theory (c1, c2) nor the SGN/Euler
    difference. ``c_k`` [m/s], ``A_k`` [m], ``H`` [m], ``c0`` [m/s].
    """
    c_theory = soliton_law(model)[1](np.asarray(A_k, dtype=float) / H, c0)
    return (np.asarray(c_k, dtype=float) - c_theory) / c_theory


def rms_soliton(c_k, A_k, H: float, c0: float, model: str | None) -> float:
    """The RMS of :func:`sigma_II` against the model's own solitary-wave law (:func:`soliton_law`)."""
    return _rms_rel(c_k, soliton_law(model)[1](np.asarray(A_k, dtype=float) / H, c0), c0)


def _rms_rel(c_k, c_theory, c0: float) -> float:
    c_k = np.asarray(c_k, dtype=float)
    if c_k.size == 0:
        return float("nan")
    return float(np.sqrt(np.mean((c_k - c_theory) ** 2)) / c0)


def still_level(x, height_first_sample, *, length: float | None = None, column_width: float = 0.13,
                margin: float | None = None) -> float:
    """Still-water reference level [m] from the first surface sample.

    The sampled surface is the top particle plus dx (SCHEME.md), which at
    rest sits about dx/2 above the filled depth (the top layer's centre is
    dx/2 below it). The level is therefore measured, not assumed: the median
    of the finite heights [m] of the first sample over cells with
    ``margin <= x <= length - column_width - margin`` [m], i.e. the undisturbed
    stretch away from the left wall and from the dam-break column at the
    right-hand end x = L (``length``; default: the last cell centre). The
    elevation is then eta = height - level. ``margin`` [m] defaults to 0.25 m,
    or an eighth of the tank where that is less (a tank under 2 m: a still
    tank of 0.4 m would have no stretch left).
    """
    x = np.asarray(x, dtype=float)
    h = np.asarray(height_first_sample, dtype=float)
    length = x[-1] if length is None else length
    margin = min(0.25, length / 8) if margin is None else margin
    right = length - column_width - margin
    cells = (x >= margin) & (x <= right) & np.isfinite(h)
    if not np.any(cells):
        raise ValueError(f"still_level: no finite surface cell in [{margin:g}, {right:g}] m")
    return float(np.median(h[cells]))


# --------------------------------------------------------------------------- shape


MIN_FRONT_CELLS = 3
"""The fewest surface cells in the front region for a shape fit. A and x_p are the crest's (its highest cell,
a parabola's vertex), where the KdV profile matches by construction: one cell (a 3 m tank's crest at the wall,
s08) gave 'shape RMS 0.1 % of A' for a surface nothing like the soliton; three, the crest and two down its
front, are the fewest that see the front's curve. The coarsest committed runs (delta 34.6 and 57.9 mm) fit
3 to 5 cells, with RMS 3 to 14 % of A."""


class ShapeFit(NamedTuple):
    """KdV shape fit of one sample (:func:`shape_fit`); lengths in m, time in s."""

    t: float
    x_p: float
    A: float
    k: float
    rms: float
    """RMS of eta - KdV over the front region [m]; NaN where the fit is not made (``reason``)"""
    rms_over_A: float
    n_cells: int
    front: tuple
    """(x_lo, x_hi) of the front region [m]"""
    reason: str = ""
    """why no fit is made ('' where it is): too few front cells, or a front reaching past a wall"""
    t_asked: float | None = None
    """the time asked [s]; ``t`` is the sample nearest it"""


def shape_fit(time, x, eta, H: float, *, t_fit: float = PAPER_T_FIT, refine: bool | str = True,
              front_level: float = 0.5, length: float | None = None) -> ShapeFit:
    """Fit the KdV soliton to the sample nearest ``t_fit`` [s] (paper sec. 7.2, Fig. 7).

    Amplitude and peak position come from :func:`track_peak` on that sample;
    the wave number from the amplitude (eq. 4), no free parameter. The misfit
    is the RMS of eta - A sech^2(k (x - x_p)) over the wave's front half-width
    region: the cells ahead of the crest (the wave travels towards -x, so
    x <= x_p) where the KdV profile is at least ``front_level`` * A, i.e.
    x_p - arccosh(front_level^-1/2) / k <= x <= x_p. ``eta`` (nt, nc) [m].
    No fit (RMS NaN, ``reason`` why) where the region holds fewer than MIN_FRONT_CELLS cells or lies
    outside the tank [0, ``length``] [m] (default: the last cell's far edge): a crest reaching the wall.
    """
    time, x = np.asarray(time, dtype=float), np.asarray(x, dtype=float)
    j = int(np.argmin(np.abs(time - t_fit)))
    row = np.asarray(eta, dtype=float)[j]
    x_p, A = (float(v[0]) for v in track_peak(x, row, refine=refine))
    if not (np.isfinite(A) and A > 0):
        return ShapeFit(float(time[j]), x_p, A, float("nan"), float("nan"), float("nan"), 0, (x_p, x_p),
                        "no crest above the still level in the sample", t_fit)
    k = float(kdv_wavenumber(A, H))
    lo = x_p - np.arccosh(1.0 / np.sqrt(front_level)) / k
    cells = (x >= lo) & (x <= x_p) & np.isfinite(row)
    length = x[-1] + 0.5 * (x[-1] - x[-2] if x.size > 1 else 0.0) if length is None else length
    reason = _no_fit_reason(int(cells.sum()), float(lo), x_p, length)
    misfit = row[cells] - kdv_profile(x[cells], A, x_p, H)
    rms = float(np.sqrt(np.mean(misfit**2))) if misfit.size and not reason else float("nan")
    return ShapeFit(float(time[j]), x_p, A, k, rms, rms / A, int(cells.sum()), (float(lo), x_p), reason, t_fit)


def _no_fit_reason(n_cells: int, lo: float, x_p: float, length: float) -> str:
    """Why the front region [lo, x_p] [m] of ``n_cells`` cells makes no fit in the tank [0, length], or ''."""
    if lo < 0.0 or x_p > length:
        return (f"the front region x = [{lo:.3f}, {x_p:.3f}] m reaches past the tank [0, {length:.4g}] m (the crest "
                "within a half-width of a wall: not a free solitary wave)")
    if n_cells < MIN_FRONT_CELLS:
        return f"{n_cells} surface cell{'' if n_cells == 1 else 's'} in the front region, fewer than {MIN_FRONT_CELLS}"
    return ""


class Depression(NamedTuple):
    """The trailing depression behind the crest in one sample (:func:`trailing_depression`); lengths in m."""

    depth: float
    """lowest eta of the depression [m] (negative)"""
    x: float
    """where it lies [m]"""
    behind: float
    """its distance behind the crest, x - x_p [m]"""
    span: tuple
    """(x_lo, x_hi) of the cells of eta < 0 it spans [m]"""


def trailing_depression(x, row, x_p: float, A: float, *, floor: float = 0.05) -> Depression | None:
    """The first run of cells behind the crest (x > x_p: the wave travels towards -x) with eta < 0 whose lowest
    point lies under -``floor`` A; None where the sample has none (paper sec. 7.2: the smaller column's wave
    trails a depression, the KdV soliton none). A cell without surface ends a run. ``row`` eta [m] per cell."""
    x, row = np.asarray(x, dtype=float), np.asarray(row, dtype=float)
    if not (np.isfinite(x_p) and np.isfinite(A) and A > 0):
        return None
    behind = np.nonzero(x > x_p)[0]
    below = np.isfinite(row[behind]) & (row[behind] < 0.0)
    edges = np.diff(np.concatenate(([0], below.astype(np.int8), [0])))
    for start, stop in zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]):
        cells = behind[start:stop]
        i = cells[int(np.argmin(row[cells]))]
        if row[i] < -floor * A:
            return Depression(float(row[i]), float(x[i]), float(x[i] - x_p), (float(x[cells[0]]), float(x[cells[-1]])))
    return None


# --------------------------------------------------------------------------- gauges


def gauge_extremes(time, x_gauges, eta_gauges) -> list[dict]:
    """Per wave gauge of the case (``output.gauges``): its x [m], the highest and lowest elevation [m] of its
    record and the times [s] they occur.

    ``eta_gauges`` (nt, ng) [m] is ``/gauges/height`` less the still level; a gauge that never saw the
    surface (NaN throughout: a dry gauge) gets None for all four figures.
    """
    t, e = np.asarray(time, dtype=float), np.asarray(eta_gauges, dtype=float).reshape(len(time), -1)
    rows = []
    for j, x_g in enumerate(np.asarray(x_gauges, dtype=float)):
        eta = e[:, j]
        if not np.any(np.isfinite(eta)):
            rows.append({"x_m": float(x_g), "eta_max_m": None, "t_max_s": None, "eta_min_m": None, "t_min_s": None})
            continue
        hi, lo = int(np.nanargmax(eta)), int(np.nanargmin(eta))
        rows.append({"x_m": float(x_g), "eta_max_m": float(eta[hi]), "t_max_s": float(t[hi]),
                     "eta_min_m": float(eta[lo]), "t_min_s": float(t[lo])})
    return rows
