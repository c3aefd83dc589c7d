"""Do a resolution series' speeds separate c1 from c2? The three checks of the study, per series.

Toth 2017 sec. 7 (Fig. 5) argues from sigma_II, the RMS of (c - c2)/c0 over the
stretch (SCHEME.md, wave analysis). A series is the SPH runs of one column height
and one scheme, as Fig. 5 draws them (:func:`figures.series`). For each:

1. every run's sigma_II is under its RMS against c1 (the speeds lie nearer c2);
2. sigma_II falls at every step to a smaller delta (the error converges);
3. at the series' smallest delta, sigma_II is under half the mean |c1 - c2| / c0
   over that run's amplitudes (the data tell the two theories apart).

Beyond the three, the report asks the same of c2 and the exact solitary wave of
the run's own equations (Euler for SPH, ``wave.soliton_law``): at the smallest
delta, is the RMS against that law (``rms_soliton``) under half the law's mean
distance from c2 (``mean_abs_cs_minus_c2_over_c0``)? c2 is the law's truncation,
0.06 % of c0 under it at A/H 0.24 and 0.33 % at 0.50, so a scheme whose speeds
separate c1 from c2 need not separate c2 from the law (docs/results/wide_kernel/
section 26). It is not one of the study's checks.

A lattice rounds each block to whole layers (``geometry.py``), so at some deltas
the still water it fills is not the asked depth, or the column not the asked
height: another dam break, whose sigma_II need not follow the series' trend
(docs/results/wide_kernel/ section 9: 1 % more depth, 23 % more sigma_II;
section 17: a column 0.35 % lower, 3 % more sigma_II in its SGN reference).
Each row keeps its runs' filled depths and column heights and widths, and the
report names a series whose depths or columns differ by more than ``FILL_TOL``
(check 2 then compares experiments as well as deltas). Such a series is then
split into its dam breaks, the runs that fill every extent alike, and check 2 is
judged again on each of them with two runs or more (``experiments``).

The lattice also leaves the column's last lattice column anywhere from 0 to 1 dx
from its back wall x = L (``back_wall_gap_dx``; 0.5 dx where it fits): a column
0.90 dx from the wall instead of 0.43 or 0.52 dx made a wave 2.8 and 1.4 % lower
and changed sigma_II by +10 and -20 % (docs/results/wide_kernel/ section 24). Runs
whose gaps differ by more than ``GAP_TOL`` dx are other dam breaks too; a summary
without the gap (no length or dx) is compared on the extents alone.

A record cut short (a run stopped before ``time.end``, its stretch incomplete) has
fewer speeds than the others, so its sigma_II pools other samples. Where the runs'
sample times differ, each row also gives sigma_II over the times every run shares
(``shared``: eq. 22 on the summaries' own speeds and amplitudes) and check 2 on them;
the study's check 2 stays the one on each run's whole stretch.

Where every run of a series is paired with an SGN reference of its dam break
(settling.py), each row also asks check 2 of the scheme's own error, the RMS of
the speeds' settling less the reference's (``own``, ``own_falls``): sigma_II
pools that error with the forming wave's settling, which no finer lattice
removes, so sigma_II can stop falling while the scheme still converges
(docs/results/wide_kernel/ section 28). Not one of the study's checks.

With no reference at all, each row also gives the speeds' own convergence
(``steps``): the RMS relative difference of the per-sample speeds of each pair
of successive lattices, at the sample times they share, coarse to fine, and
whether it falls (``steps_fall``, a Cauchy test of the lattices' speeds). On
series B-fit it falls 0.081 to 0.032 % while sigma_II rises 2.9 %
(docs/results/wide_kernel/ section 30). Not one of the study's checks.

Reads only the summaries (:mod:`report`); it measures nothing.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import FILL_TOL  # relative spread of a filled extent [-] past which a series is not one experiment
from . import wave
from .figures import series
from .settling import common_samples, own_error

# What a lattice fills of the asked geometry, as the summaries record it [m], and the report's words for it.
FILLED = (("depth_filled", "still-water depths"), ("column_filled", "column heights"),
          ("column_width_filled", "column widths"))
GAP = ("back_wall_gap_dx", "gaps between their last lattice column and the wall x = L")
GAP_TOL = 0.1  # [dx]: the spread of back-wall gaps past which two lattices are two experiments
KEYS = FILLED + (GAP,)  # what one dam break keeps


def _agree(values: list, key: str = ""):
    """Whether the recorded values agree (None with fewer than two recorded): extents [m] within
    ``FILL_TOL`` of each other, the back-wall gaps (``key`` GAP's) [dx] within ``GAP_TOL``."""
    known = [v for v in values if v is not None]
    if len(known) < 2:
        return None
    if key == GAP[0]:
        return max(known) - min(known) <= GAP_TOL
    return max(known) <= min(known) * (1.0 + FILL_TOL)


def checks(summaries: list) -> list[dict]:
    """[{series, runs, sigma_II, nearer_c1, falls, separates, half_gap, law, tells_law, filled, agree,
    experiments}] per series.

    ``runs``: the names from the largest delta to the smallest, ``sigma_II`` theirs;
    ``nearer_c1``: the names whose sigma_II is not under their RMS against c1 (empty:
    check 1 holds); ``falls``: check 2 (None with fewer than two deltas, or a delta
    run twice); ``separates``: check 3, against ``half_gap`` (None without amplitudes);
    ``law``: the finest run's (name, rms_soliton, half its law's mean distance from c2),
    ``tells_law`` whether the RMS is under that half (None without either);
    ``filled``: for each key of ``FILLED``, each run's value [m] (None where not recorded);
    ``agree``: for each key, whether the recorded ones agree within ``FILL_TOL`` (None
    with fewer than two). A series is one dam break where none is False; where one is,
    ``experiments`` lists its dam breaks of two runs or more (:func:`_experiments`),
    each as {runs, sigma_II, falls}, and is empty otherwise. ``shared``: :func:`_shared_samples`;
    ``own``, ``own_falls``: :func:`_own_error`; ``steps``, ``steps_fall``: :func:`_successive`.
    """
    by_name = {s["name"]: s for s in summaries}  # analyze gives every run its own name
    out = []
    for label, points in series(summaries, lambda s: s["name"]).items():
        deltas = [d for d, _ in points][::-1]  # coarse to fine
        runs = [by_name[name] for _, name in points][::-1]
        sig = [r["sigma_II"] for r in runs]
        gap = runs[-1]["mean_abs_c1_minus_c2_over_c0"]
        filled = {key: [r.get(key) for r in runs] for key, _ in KEYS}
        agree = {key: _agree(values, key) for key, values in filled.items()}
        out.append({
            "series": label,
            "runs": [r["name"] for r in runs],
            "sigma_II": sig,
            "nearer_c1": [r["name"] for r in runs if r["rms_c1"] is None or not r["sigma_II"] < r["rms_c1"]],
            "falls": _falls(deltas, sig),
            "separates": None if gap is None else sig[-1] < 0.5 * gap,
            "half_gap": None if gap is None else 0.5 * gap,
            **_law_check(runs[-1]),
            "filled": filled,
            "agree": agree,
            "experiments": _experiments(runs) if False in agree.values() else [],
            "shared": _shared_samples(runs, deltas),
            **_own_error(runs, deltas),
            **_successive(runs, deltas),
        })
    return out


def _successive(runs: list, deltas: list) -> dict:
    """{steps, steps_fall}: for each pair of successive runs (coarse to fine), the RMS of (c_fine -
    c_coarse) / c_fine [-] over the sample times the pair shares (None where either records no speeds or
    they share none), and whether those differences fall at every step (None with fewer than two, an
    unknown one, or a delta run twice)."""
    steps = []
    for a, b in zip(runs, runs[1:]):
        ta, tb = _sample_times(a), _sample_times(b)
        if ta is None or tb is None:
            steps.append(None)
            continue
        ia, ib = common_samples(ta, tb)
        ca, cb = np.asarray(a["speeds"]["c_m_s"], float)[ia], np.asarray(b["speeds"]["c_m_s"], float)[ib]
        steps.append(float(np.sqrt(np.mean(((cb - ca) / cb) ** 2))) if len(ia) else None)
    known = len(steps) >= 2 and None not in steps and len(set(deltas)) == len(deltas)
    return {"steps": steps, "steps_fall": all(b < a for a, b in zip(steps, steps[1:])) if known else None}


def _own_error(runs: list, deltas: list) -> dict:
    """{own, own_falls}: each run's own error (``vs_sgn``'s RMS [-], None unpaired), coarse to fine, and
    whether it falls at every step (None where a run is unpaired or a check 2 cannot be judged)."""
    own = [own_error(r) for r in runs]
    return {"own": own, "own_falls": None if None in own else _falls(deltas, own)}


def _sample_times(run: dict):
    """A summary's speed sample times [s] as an array, or None where it records no speeds."""
    t = (run.get("speeds") or {}).get("t_s")
    return None if not t else np.asarray(t, dtype=float)


def _shared_samples(runs: list, deltas: list):
    """{t, sigma_II, falls} over the sample times every run of a series has, where their times differ.

    None where every run has the same times, or a run records no speeds (older or made-up summaries);
    ``t`` [s] is empty and ``sigma_II`` None where the runs share no sample. ``sigma_II`` per run is
    eq. 22 (:func:`wave.sigma_II`) on the shared samples' speeds and amplitudes, with the run's depth
    and c0; ``falls`` is check 2 on them.
    """
    times = [_sample_times(r) for r in runs]
    if len(runs) < 2 or any(t is None for t in times):
        return None
    shared = times[0]
    for t in times[1:]:
        shared = shared[common_samples(shared, t)[0]]
    if all(len(t) == len(shared) for t in times):  # every run has the shared times and no other
        return None
    if not len(shared):
        return {"t": [], "sigma_II": None, "falls": None}
    sig = []
    for run, t in zip(runs, times):
        keep = common_samples(t, shared)[0]
        sp = run["speeds"]
        sig.append(wave.sigma_II(np.asarray(sp["c_m_s"], float)[keep], np.asarray(sp["A_m"], float)[keep],
                                 run["depth_used_m"], run["c0_m_s"]))
    return {"t": [float(v) for v in shared], "sigma_II": sig, "falls": _falls(deltas, sig)}


def _law_check(finest: dict) -> dict:
    """{law, tells_law} of a series' finest run: its RMS against its own solitary-wave law under half
    that law's mean distance from c2 (None where the summary lacks either, or it is NaN: no speeds)."""
    rms, dist = finest.get("rms_soliton"), finest.get("mean_abs_cs_minus_c2_over_c0")
    if rms is None or dist is None or not math.isfinite(rms) or not math.isfinite(dist):
        return {"law": None, "tells_law": None}
    return {"law": (finest.get("soliton_law") or "Euler", rms, 0.5 * dist), "tells_law": rms < 0.5 * dist}


def other_dam_breaks(summaries: list) -> set:
    """Names of the SPH runs whose lattice fills another dam break than their series' finest run.

    A run differs where an extent of ``FILLED`` is recorded for both and they disagree
    beyond ``FILL_TOL``; one not recorded is not counted. Fig. 5 marks these points.
    """
    by_name = {s["name"]: s for s in summaries}
    odd = set()
    for points in series(summaries, lambda s: s["name"]).values():  # sorted by delta: the finest first
        finest = by_name[points[0][1]]
        odd |= {name for _, name in points
                if any(_agree([by_name[name].get(k), finest.get(k)], k) is False for k, _ in KEYS)}
    return odd


def _falls(deltas: list, sig: list):
    """Check 2 on values ordered coarse to fine: None with fewer than two deltas, or a delta twice."""
    if len(deltas) < 2 or len(set(deltas)) < len(deltas):
        return None
    return all(b < a for a, b in zip(sig, sig[1:]))


def _same_fill(a: dict, b: dict) -> bool:
    """Whether two runs record every extent of ``FILLED`` and fill each alike within ``FILL_TOL``, and do
    not differ in the back-wall gap by more than ``GAP_TOL``."""
    return (all(_agree([a.get(k), b.get(k)]) is True for k, _ in FILLED)
            and _agree([a.get(GAP[0]), b.get(GAP[0])], GAP[0]) is not False)


def _experiments(runs: list) -> list[dict]:
    """The dam breaks of two runs or more among ``runs`` (coarse to fine), as {runs, sigma_II, falls}.

    A run joins the first group whose first run it fills alike (:func:`_same_fill`);
    a run that lacks an extent joins none, since it cannot be placed.
    """
    groups = []
    for run in runs:
        home = next((g for g in groups if _same_fill(g[0], run)), None)
        if home is not None:
            home.append(run)
        elif all(run.get(k) is not None for k, _ in FILLED):
            groups.append([run])
    return [{"runs": [r["name"] for r in g], "sigma_II": [r["sigma_II"] for r in g],
             "falls": _falls([r["delta"] for r in g], [r["sigma_II"] for r in g])}
            for g in groups if len(g) > 1]


def _yes(value) -> str:
    return "n/a" if value is None else ("yes" if value else "**no**")


def markdown_lines(summaries: list) -> list:
    """The report's section: one row per series."""
    rows = checks(summaries)
    if not rows:
        return []
    lines = ["", "## Do the speeds separate c1 from c2?", "",
             "Per series (one column height and scheme, as Fig. 5): (1) sigma_II under the RMS against c1 in "
             "every run, (2) sigma_II falling at each smaller delta, (3) at the smallest delta, sigma_II under "
             "half the mean abs(c1 - c2)/c0 of its amplitudes.", "",
             "| series | runs, coarse to fine | sigma_II | (1) nearer c2 in every run | (2) falls with delta "
             "| (3) finest under half the gap |", "|" + " --- |" * 6]
    for r in rows:
        sig = ", ".join(_distinct(r["sigma_II"]))
        one = "yes" if not r["nearer_c1"] else "**no**: " + ", ".join(r["nearer_c1"])
        half = "" if r["half_gap"] is None else " ({} against {})".format(*_distinct([r["sigma_II"][-1], r["half_gap"]]))
        lines.append(f"| {r['series']} | {', '.join(r['runs'])} | {sig} | {one} | {_yes(r['falls'])} "
                     f"| {_yes(r['separates'])}{half} |")
    lines += [_shared_note(r) for r in rows if r["shared"] is not None]
    lines += [_fill_note(r) for r in rows if False in r["agree"].values()]
    lines += [_law_note(r) for r in rows if r["law"] is not None]
    lines += [_own_note(r) for r in rows if r["own_falls"] is not None]
    lines += [_steps_note(r) for r in rows if any(v is not None for v in r["steps"])]
    return lines


def _distinct(values: list) -> list:
    """``values`` at 2 significant digits, or as many more (up to 5) as neighbours that differ need to read
    differently (0.0206 against 0.0206 hid why check 3 failed); None is "-"."""
    for digits in range(2, 6):
        text = ["-" if v is None else f"{v:.{digits}g}" for v in values]
        if all(a != b or u == w for a, b, u, w in zip(text, text[1:], values, values[1:])):
            break
    return text


def _steps_note(row: dict) -> str:
    """A line under the table: how much the speeds of successive lattices differ, and whether that falls."""
    pairs = ", ".join(f"{a} to {b} {'-' if v is None else f'{100 * v:.2g}'}"
                      for a, b, v in zip(row["runs"], row["runs"][1:], row["steps"]))
    judged = "" if row["steps_fall"] is None else f": falls with delta: {_yes(row['steps_fall'])}"
    return (f"\n{row['series']}, beyond the three checks: the per-sample speeds of successive lattices, at "
            f"the times each pair shares, differ by (RMS, %) {pairs}{judged}.")


def _own_note(row: dict) -> str:
    """A line under the table: does the scheme's own error (less the SGN reference's settling) fall?"""
    own = ", ".join(f"{100 * v:.3g}" for v in row["own"])
    return (f"\n{row['series']}, beyond the three checks: the scheme's own error (the speeds' settling less "
            f"their SGN reference's, RMS) is {own} % from the largest delta to the smallest: falls with delta: "
            f"{_yes(row['own_falls'])}.")


def _shared_note(row: dict) -> str:
    """A line under the table: the series whose runs' speeds come at other sample times (a record cut
    short), with sigma_II and check 2 over the times they all share."""
    sh = row["shared"]
    if not sh["t"]:
        return f"\n{row['series']}: the runs' speeds share no sample time, so their sigma_II pool other samples."
    t = ", ".join(f"{v:.2f}" for v in sh["t"])
    sig = ", ".join(f"{v:.3g}" for v in sh["sigma_II"])
    return (f"\n{row['series']}: the runs' speeds come at other sample times (a record cut short, or another "
            f"sampling), so their sigma_II pool other samples; over the {len(sh['t'])} they all share "
            f"(t = {t} s), sigma_II is {sig}: (2) {_yes(sh['falls'])}.")


def _law_note(row: dict) -> str:
    """A line under the table: does the series' finest run also tell c2 from its own equations' exact law?"""
    name, rms, half = row["law"]
    rms, half = _distinct([rms, half])
    return (f"\n{row['series']}, beyond the three checks: at the smallest delta, the RMS against the exact "
            f"{name} solitary-wave law is {rms} against half the law's mean distance from c2, {half}: "
            f"the speeds tell c2 from the {name} law: {_yes(row['tells_law'])}.")


def _fill_note(row: dict) -> str:
    """A line under the table: the series whose lattices fill different depths or columns, or leave their
    columns at different gaps from the back wall."""
    def listed(key, unit, digits):
        pairs = zip(row["runs"], row["filled"][key])
        return ", ".join(f"{n} {v:.{digits}f} {unit}" for n, v in pairs if v is not None)

    differ = [f"{what} ({listed(key, 'm', 4)})" for key, what in FILLED if row["agree"][key] is False]
    said = [f"fill different {' and '.join(differ)}"] if differ else []
    if row["agree"][GAP[0]] is False:
        said.append(f"leave different {GAP[1]} ({listed(GAP[0], 'dx', 2)})")
    note = (f"\n{row['series']}: the lattices {' and '.join(said)}, so these runs are "
            f"not one dam break and check 2 compares experiments as well as deltas; pick deltas at which the "
            f"depth and the column fill whole layers, and the domain.length that fits each lattice "
            f"(`distsph info`).")
    for e in row["experiments"]:
        sig = ", ".join(f"{v:.4g}" for v in e["sigma_II"])
        note += f" Of one dam break, {', '.join(e['runs'])} (sigma_II {sig}): (2) {_yes(e['falls'])}."
    unplaced = [n for i, n in enumerate(row["runs"]) if any(row["filled"][k][i] is None for k, _ in FILLED)]
    if unplaced:
        note += (f" In no dam break, since its summary lacks a filled extent (written before 2026-12-18): "
                 f"{', '.join(unplaced)}.")
    return note
