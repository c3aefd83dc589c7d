"""Peak tracking on the sampled surface (SCHEME.md, "Wave analysis"; Toth 2017 sec. 7): pure numpy.

The crest position x_p [m] and amplitude A [m] of each surface sample: the highest cell (the paper's, or
within ``follow`` of the previous sample's peak), its centre or a sub-cell estimate (a parabola through
three cells or over the whole crest). :func:`track_peak` is what wave.py's speeds and shape fit are
measured from. Units SI (m).
"""

from __future__ import annotations

import numpy as np


def track_peak(x, eta, *, refine: bool | str = True, follow: float | None = None):
    """Peak position x_p [m] and amplitude A = max eta [m] of each sample (SCHEME.md).

    ``x`` (nc,) uniformly spaced cell centres [m]; ``eta`` (nt, nc) or (nc,)
    elevation [m], NaN cells (no particle) ignored. Returns two (nt,) arrays,
    NaN for an all-NaN sample.

    ``follow`` [m]: when given, the peak of each sample is searched only within
    ``follow`` of the previous sample's peak (the first sample: everywhere), so
    the track stays on the leading crest when a trailing wave or the collapsing
    column momentarily stands higher (the paper takes the global maximum,
    ``follow=None``). The wave moves c t_s (about 4 cm at t_s = 0.033 s) per
    sample; a quarter of a metre follows it with room to spare (``distsph
    analyze`` widens it for coarser sampling: report.follow_distance). Where
    the highest cell in the window is not a local maximum (the window's edge
    on a slope), its centre is kept: no sub-cell estimate.

    The paper's zeroth-order interpolation (its Fig. 3) puts x_p at the centre
    of the highest cell, quantised to the cell width delta; its moving average
    then smooths that staircase. ``refine`` chooses the sub-cell estimate:

    - ``False`` (or ``"none"``): the plain centre of the highest cell.
    - ``True`` (or ``"parabola"``, the default): the vertex of the parabola
      through the highest cell and its two neighbours.
    - ``"crest"``: the vertex of the least-squares parabola through every
      cell of the crest (the contiguous cells around the highest one that stand
      at least ``CREST_FRACTION`` of its height, at most ``CREST_CELLS`` a
      side; at least three). A solitary-wave crest is broad (its half-width
      1.3 / k is tens of cells), so the highest cell wanders by several cells
      with the particles' noise; the fit averages that noise over the crest.
    - ``"cellmax"``: the same three cells read as cell *maxima* of a parabolic
      crest: a cell beside the crest holds the height at its edge nearest the
      peak, so the crest is displaced from the centre of the top cell by
      s = (delta/2) (sqrt(d_l) - sqrt(d_r)) / (sqrt(d_l) + sqrt(d_r)), with
      d_l, d_r the drops to the left and right cells. The plain parabola
      ignores that flat top and overshoots the offset up to twice near the
      cell centre.

    A is always the highest cell value (the paper's max eta): a cell maximum
    already sits within dx/2 of the crest, so a vertex value would overshoot.
    """
    mode = _refine_mode(refine)
    x = np.asarray(x, dtype=float)
    eta = np.atleast_2d(np.asarray(eta, dtype=float))
    filled = np.where(np.isfinite(eta), eta, -np.inf)
    rows = np.arange(eta.shape[0])
    i = np.argmax(filled, axis=1) if follow is None else _followed_argmax(x, filled, follow)
    top = filled[rows, i]
    valid = np.isfinite(top)
    x_p = np.where(valid, x[i], np.nan)
    A = np.where(valid, top, np.nan)
    if mode == "crest" and x.size >= 3:
        x_p = np.where(valid, x_p + _crest_offset(filled, i) * (x[1] - x[0]), np.nan)
    elif mode != "none" and x.size >= 3:
        x_p = np.where(valid, x_p + _subcell_offset(filled, i, mode) * (x[1] - x[0]), np.nan)
    return x_p, A


CREST_FRACTION = 0.5
"""Cells of the crest fit (refine="crest"): eta >= this fraction of the highest cell."""
CREST_CELLS = 100
"""At most this many cells each side of the highest one in the crest fit."""


def _followed_argmax(x, filled, follow: float):
    """Index of the highest cell within ``follow`` [m] of the previous sample's peak, (nt,)."""
    out = np.argmax(filled, axis=1)
    prev = None
    for j in range(filled.shape[0]):
        if prev is not None:
            near = np.abs(x - x[prev]) <= follow
            row = np.where(near, filled[j], -np.inf)
            if np.isfinite(row.max()):
                out[j] = int(np.argmax(row))
        if np.isfinite(filled[j, out[j]]):
            prev = out[j]
    return out


def _crest_offset(filled, i):
    """Vertex of the least-squares parabola over each sample's crest, in cells from i, (nt,)."""
    off = np.zeros(filled.shape[0])
    nc = filled.shape[1]
    for j, c in enumerate(i):
        top = filled[j, c]
        if not np.isfinite(top) or top <= 0:
            continue
        lo, hi = c, c
        while lo > 0 and c - lo < CREST_CELLS and filled[j, lo - 1] >= CREST_FRACTION * top:
            lo -= 1
        while hi < nc - 1 and hi - c < CREST_CELLS and filled[j, hi + 1] >= CREST_FRACTION * top:
            hi += 1
        if hi - lo < 2:
            lo, hi = max(c - 1, 0), min(c + 1, nc - 1)
        u = np.arange(lo, hi + 1) - c
        v = filled[j, lo:hi + 1]
        if hi - lo < 2 or not np.all(np.isfinite(v)):
            continue
        a, b, _ = np.polyfit(u, v, 2)
        if a < 0:  # a crest; anything else keeps the highest cell's centre
            off[j] = float(np.clip(-b / (2 * a), u[0], u[-1]))
    return off


def _refine_mode(refine) -> str:
    modes = {False: "none", True: "parabola", "none": "none", "parabola": "parabola", "cellmax": "cellmax",
             "crest": "crest"}
    if refine not in modes:
        raise ValueError(f"track_peak: refine must be one of False, True, 'parabola', 'cellmax', 'crest' "
                         f"(got {refine!r})")
    return modes[refine]


def _subcell_offset(filled, i, mode: str):
    """Offset of the crest from the highest cell centre, in cells, (nt,) (see track_peak)."""
    nt, nc = filled.shape
    rows = np.arange(nt)
    top = filled[rows, i]
    with np.errstate(invalid="ignore"):  # an all-NaN sample: -inf - -inf
        drop_l = top - filled[rows, np.clip(i - 1, 0, nc - 1)]
        drop_r = top - filled[rows, np.clip(i + 1, 0, nc - 1)]
    # a local maximum only: a followed search (track_peak's follow) may stop on a slope at its window's edge,
    # where a drop is negative (cellmax's square root NaN, the parabola's vertex beyond the three cells)
    ok = (i > 0) & (i < nc - 1) & np.isfinite(drop_l) & np.isfinite(drop_r) & (drop_l >= 0) & (drop_r >= 0) \
        & (drop_l + drop_r > 0)
    drop_l, drop_r = np.where(ok, drop_l, 1.0), np.where(ok, drop_r, 1.0)
    if mode == "parabola":
        off = 0.5 * (drop_l - drop_r) / (drop_l + drop_r)
    else:
        root_l, root_r = np.sqrt(drop_l), np.sqrt(drop_r)
        off = 0.5 * (root_l - root_r) / (root_l + root_r)
    return np.where(ok, off, 0.0)
