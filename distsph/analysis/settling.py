"""The scheme's own speed error: an SPH run's settling set beside the SGN reference of its experiment.

A dam-break wave is still forming in the paper's stretch: even a converged
solution's speeds lie under the steady solitary wave's law, by 0.5 % at the
stretch's start in the smaller column (docs/results/wide_kernel/, section
10). sigma_II against c2 pools that settling with c2's truncation and with
the scheme's error, so it stops falling with delta once the scheme's error
is the smallest of the three. This module takes the other two out:

    e_k = (c_k - c_E(A_k)) / c_E(A_k)  -  (c'_k - c_SGN(A'_k)) / c_SGN(A'_k)

per sample k, where c_E is the exact Euler law (the SPH run's own
equations, euler_soliton.py) and the primed record is the SGN reference of
the same dam break (``distsph reference CASE --lattice``: the levels the
SPH lattice fills) against its own law sqrt(g (H + A)). What the two
records share, the wave's approach to its steady form, cancels as far as
the SGN equations settle like the Euler ones; e_k is what the SPH scheme
adds. Its RMS falls as dx falls (0.071, 0.051, 0.033 % at dx 3.96, 2.97,
1.98 mm in the smaller column, M = 0.025): the convergence that sigma_II
hides. Pure: plain summaries (dicts) in and out.
"""

from __future__ import annotations

import numpy as np

DEPTH_TOL = 1e-4
"""Largest relative difference of the depths H of the two records: the same lattice level (lattices
that fill H = 0.103 m in whole layers differ by 3.5e-4: 0.103046 m at dx 3.96 mm, 0.103010 m at 2.78 mm)."""
COLUMN_TOL = 0.01
"""Largest relative difference of their columns' heights H' and widths: the filled ones where a summary
records them (``column_filled``), else the nominal H' (a nominal 0.17 m beside a filled 0.1704 m). At
dx 7.93 mm the lattice fills 0.1665 m, 2 % under the nominal: only the filled heights pair it."""
MIN_SHARED = 4
"""Fewest sample times two records must share to pair where neither record's times hold the other's."""
T_MATCH = 1e-6
"""[s]: sample times closer than this are one sample (the summaries' t_s carry float64 rounding)."""


def pair_with_sgn(summaries: list) -> None:
    """Set ``vs_sgn`` on each SPH summary that has an SGN reference of its experiment among ``summaries``.

    The reference is the SGN summary whose depth and column (as filled, where
    recorded) agree within DEPTH_TOL and COLUMN_TOL and whose sample times hold
    the run's, are held in them, or share enough of them (:func:`_shared`), the
    nearest in depth.
    ``vs_sgn`` = {reference, mean, rms, per_sample, t_s} (fractions, over the
    shared sample times t_s [s]; None where unpaired). Changes the summaries in
    place.
    """
    references = [s for s in summaries if s.get("model") == "SGN" and s["n_speeds"]]
    for s in summaries:
        if s.get("model", "SPH") != "SGN":  # a summary read back may carry an earlier pairing: replaced
            s["vs_sgn"] = _paired(s, references)


def _paired(s: dict, references: list) -> dict | None:
    """``vs_sgn`` of one run against the nearest reference of its experiment (None: none, or no speeds)."""
    match = [r for r in references if s["n_speeds"] and _same_experiment(s, r)]
    if not match:
        return None
    ref = min(match, key=lambda r: abs(r["depth_used_m"] / s["depth_used_m"] - 1.0))
    mine, theirs = _shared(s["speeds"]["t_s"], ref["speeds"]["t_s"])
    diff = (np.asarray(s["speeds"]["c_minus_cs_over_cs"], float)[mine]  # None (past A/H 0.79) -> NaN
            - np.asarray(ref["speeds"]["c_minus_cs_over_cs"], float)[theirs])
    return {"reference": ref["name"], "mean": _finite(np.mean(diff)), "rms": _finite(np.sqrt(np.mean(diff**2))),
            "per_sample": [_finite(d) for d in diff], "t_s": [float(t) for t in np.asarray(s["speeds"]["t_s"])[mine]]}


def _shared(t: list, t_ref: list):
    """Indices into t and t_ref [s] of their common sample times (within 1 us), or None.

    A run whose crest stays one sample longer in the stretch than its
    reference's (q07h24_2d: 7 samples, to 7.26 s, against 6) pairs on the 6.
    Where neither holds the other, the records pair on what they share if that
    is at least MIN_SHARED times and two thirds of the shorter record: in the
    long channel the SGN crest, 3 % faster, is in the stretch from 7.26 to
    10.56 s and the SPH crest from 7.92 to 11.22 s (5 of 6 shared). Records
    sampled at other times, or sharing less, do not pair.
    """
    mine, theirs = common_samples(t, t_ref)
    shorter = min(len(t), len(t_ref))
    held = mine.size == shorter
    enough = mine.size >= MIN_SHARED and 3 * mine.size >= 2 * shorter
    return (mine, theirs) if mine.size and (held or enough) else None


def common_samples(t, t_ref) -> tuple:
    """(indices into t, indices into t_ref) of the sample times [s] the two share (within T_MATCH)."""
    t, t_ref = np.asarray(t, float), np.asarray(t_ref, float)
    return np.nonzero(np.abs(t[:, None] - t_ref[None, :]) <= T_MATCH)


def own_error(summary: dict) -> float | None:
    """The scheme's own error of a summary, the RMS of its ``vs_sgn`` [-] (None: not paired)."""
    return (summary.get("vs_sgn") or {}).get("rms")


def _finite(value) -> float | None:
    """A plain float, None where not finite (the summaries' JSON has no NaN)."""
    return float(value) if np.isfinite(value) else None


def _same_experiment(s: dict, ref: dict) -> bool:
    """Shared sample times, the same depth and column (height; width where both know it) within the tolerances."""
    if _shared(s["speeds"]["t_s"], ref["speeds"]["t_s"]) is None:
        return False
    (height, width), (height_ref, width_ref) = _column(s), _column(ref)
    if None in (height, height_ref):
        return False
    same_width = None in (width, width_ref) or abs(width_ref / width - 1.0) <= COLUMN_TOL
    return (abs(ref["depth_used_m"] / s["depth_used_m"] - 1.0) <= DEPTH_TOL
            and abs(height_ref / height - 1.0) <= COLUMN_TOL and same_width)


def _column(summary: dict) -> tuple:
    """(H', width) [m]: as the lattice filled it (``column_filled``, since 2026-12-18), else H' as asked."""
    if summary.get("column_filled"):
        return summary["column_filled"], summary.get("column_width_filled")
    return summary.get("column_height"), None
