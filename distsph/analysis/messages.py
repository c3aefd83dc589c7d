"""What a measured run says about its speeds (``distsph analyze``'s messages; SCHEME.md, "Wave analysis").

Why a run has no or few speeds, that its record stops before its ``time.end``, and which speeds the series
left out: the summary's ``message`` and the report's line under its table. Pure functions of a loaded run
(:func:`record.load_run`) and its measurement (:func:`report.measure_run`); lengths in m, times in s.
"""

from __future__ import annotations

import re

import numpy as np

from . import wave
from .record import config_value


def speed_message(run: dict, m: dict) -> str:
    """Why a run has no speeds, or that its record stops before its ``time.end`` (``short_record_of``)."""
    short, back, fast = short_record_of(run, m), reversed_words(m["speeds"]), fast_words(m["speeds"], m["c0"])
    if m["speeds"].t.size:
        return "; ".join(v for v in (back, fast, short) if v)
    return "; ".join(v for v in (no_speed(run, m), back, short) if v)


def reversed_words(speeds) -> str:
    """What the series left out as running towards +x (wave.SpeedSeries.reversed), or ''."""
    n = speeds.reversed
    return (f"{n} speed{'s' if n > 1 else ''} towards +x left out (a wave reflected from x = 0 into the "
            "stretch, or a lost crest track)") if n else ""


FAST_RATIO = 1.5
"""Speeds above FAST_RATIO c0 are flagged: no solitary wave runs faster than 1.29 c0 (A/H 0.83)."""


def fast_count(speeds, c0: float) -> int:
    """How many speeds of the series (wave.SpeedSeries) exceed ``FAST_RATIO`` c0 [m/s]."""
    return int(np.count_nonzero(np.asarray(speeds.c) > FAST_RATIO * c0))


def fast_words(speeds, c0: float) -> str:
    """The flag for speeds faster than any solitary wave (kept in sigma_II, which they dominate), or ''."""
    n = fast_count(speeds, c0)
    if not n:
        return ""
    return (f"{n} speed{'s' if n > 1 else ''} above {FAST_RATIO:g} c0 (c/c0 up to {np.max(speeds.c) / c0:.2f}; "
            "no solitary wave runs faster than 1.29 c0): the crest track jumped between crests, not a wave "
            "speed; sigma_II holds them (analyze --follow M narrows the search, --peak none shows the raw track)")


WALL_FRONT = 2.0
"""How far the crest's front reaches ahead of it, in units of 1/k (the KdV wave number): sech^2(2) = 7 % of A."""


def wall_words(speeds, depth: float, window: int, t_s: float, length: float) -> str:
    """'' unless the last speed of ``speeds`` (wave.SpeedSeries) was measured where the crest's front reached
    the wall x = 0: its smoothed crest x within WALL_FRONT/k of the wall plus the moving average's half-window
    of travel (the ``window`` samples of interval ``t_s`` [s] it averages reach (window + 1) t_s c / 2 ahead of
    it, at its largest speed c), k the KdV wave number of the speeds' mean amplitude over ``depth`` [m].

    Measured: an SGN reference in a 9.13 m tank drifts from its law from x = 0.9 m (2/k = 0.50 m plus 0.40 m),
    +8.8 % at 0.6 m; the paper's 9 m stretch in that tank ended 0.13 m from the wall (its last speed 4.2 %
    above c2). ``length`` [m]: the tank's, for the stretch that keeps clear of it.
    """
    ok = np.isfinite(speeds.x) & np.isfinite(speeds.c) & np.isfinite(speeds.A) & (speeds.A > 0)
    A = float(np.mean(speeds.A[ok])) if ok.any() else 0.0
    if not depth > 0 or A < 1e-3 * depth:  # no wave to speak of
        return ""
    front = WALL_FRONT / float(wave.kdv_wavenumber(A, depth))
    travel = 0.5 * (window + 1) * t_s * max(float(np.max(speeds.c[ok])), 0.0)
    last, reach = float(np.min(speeds.x[ok])), front + travel
    if last >= reach:
        return ""
    return (f"the last speed, at x = {last:.3f} m, is measured within {reach:.3f} m of the wall x = 0 "
            f"(2/k = {front:.3f} m, the KdV front of its mean A = {A:.4g} m, plus the moving "
            f"average's half-window, {travel:.3f} m): it may be the crest's run-up on the wall (a stretch whose "
            f"far end keeps clear of it: --stretch FAR NEAR with FAR at most {length - reach:.3g} m)")


def short_record_of(run: dict, m: dict) -> str:
    """:func:`short_record` of a loaded run and its measurement."""
    return short_record(run["time"], time_end(run), m["params"]["t_s"], m["x_p"], m["window"], m["x_range"],
                        m["speeds"].resample)


def short_record(time, end, t_s: float, x_p, window: int, x_range, resample: str = "filter") -> str:
    """Whether the record (``time`` [s], crest track ``x_p`` [m]) holds all the stretch's speeds, where it may
    not: '' if it does and ran to the config's ``time.end`` ``end`` [s] (None: not known).

    The stretch is ``x_range`` = (lo, hi) [m]; its speeds are all in the record once the smoothed crest (the
    speeds' moving average of ``window`` samples of x_p) has passed its far end x = lo. A record stopped
    before time.end says either way; one that ran to its end (a short time.end: the paper's case to 5.5 s
    kept 2 of its 7 speeds without a word) says so where the crest had not passed lo, with about how many
    speeds are missing (:func:`missing_speeds`; ``resample`` and ``t_s`` [s] set their spacing).
    """
    time = np.asarray(time, dtype=float)
    if not time.size:
        return ""
    t_last, lo = float(time[-1]), x_range[0]
    stopped = isinstance(end, (int, float)) and t_last < end - 1.5 * t_s
    t_m, x_m = wave.moving_average(time, window), wave.moving_average(np.asarray(x_p, dtype=float), window)
    t_m, x_m = t_m[np.isfinite(x_m)], x_m[np.isfinite(x_m)]  # empty for a record shorter than the window
    head = f"the record ends at t = {t_last:.3f} s, before time.end = {end:g} s" if stopped else ""
    if x_m.size and np.min(x_m) < lo:  # passed once: a crest reflected back into the stretch later counts not
        done = f"its stretch is complete: the smoothed crest had passed it (x = {np.min(x_m):.3f} m < {lo:.3f} m)"
        return f"{head}; {done}" if stopped else ""
    if not (stopped or x_m.size):
        return ""  # no smoothed sample at all: no_speed says why
    if not stopped:
        head = (f"the record ends at t = {t_last:.3f} s{' (its time.end)' if end is not None else ''} with the "
                f"smoothed crest at x = {x_m[-1]:.3f} m")
    step = window * t_s if resample == "filter" else t_s
    return (f"{head}; its stretch is cut short: the smoothed crest had not passed x = {lo:.3f} m, so later "
            f"speeds are missing{missing_speeds(t_m, x_m, x_range, step, 0.5 * (window - 1) * t_s)}")


def missing_speeds(t_m, x_m, x_range, step: float, lag: float = 0.0) -> str:
    """How many speeds of the stretch ``x_range`` = (lo, hi) [m] a record whose smoothed crest (``t_m`` [s],
    ``x_m`` [m]) ends before lo lacks, as words (', about N of them ...'; '' where its speed is unknown):
    the grid times (every ``step`` [s]) after its last central difference (t_m[-2]) until the crest, at its
    speed over the last 20 smoothed samples, passes lo, and not before it reaches hi. The smoothed clock
    lags the record by ``lag`` [s] (half the moving average's window), so the time.end said is the pass
    time plus the lag (said alone, the pass time read 7.43 s for a record that ended at 7.49 s)."""
    n = min(x_m.size - 1, 20)
    if n < 2:
        return ""
    c = (x_m[-1 - n] - x_m[-1]) / (t_m[-1] - t_m[-1 - n])
    if not c > 0:  # stalled or running towards +x: no estimate
        return ""
    t_lo = t_m[-1] + (x_m[-1] - x_range[0]) / c
    t_in = max(t_m[-2], t_m[-1] + (x_m[-1] - x_range[1]) / c)
    count = int(np.floor(t_lo / step + 1e-9) - np.floor(t_in / step + 1e-9))
    return (f", about {count} of them (at its last {c:.3f} m/s the smoothed crest would pass x = {x_range[0]:.3f} "
            f"m at t = {t_lo:.2f} s: a time.end of at least {t_lo + lag:.2f} s measures them)") if count > 0 else ""


LEVEL_TOLERANCE = 2e-3
"""How far [fraction of the depth] the still level of a record without particles (an SGN reference) may lie
from its depth: its first sample is its initial still water, exact to 1e-9 m, so more is another depth; 0.2 %
of H moves c0 by 0.1 %, under the 0.17 % sigma_II of the paper's case's SGN reference."""


def level_words(level: float, depth: float, dx, source: str) -> str:
    """'' unless the still level [m] measured on the first sample is not where the ``depth`` [m] that c0 and
    A/H use puts it: an SPH run's (``dx`` [m], its particle spacing: the sampled surface is the top particle
    plus dx) at depth + dx/2 within dx/2, a record without particles (``dx`` None: an SGN reference) at the
    depth within LEVEL_TOLERANCE of it. ``source``: where the depth came from (the summary's depth_source)."""
    expected, tol = (depth + 0.5 * dx, 0.5 * dx) if dx else (depth, LEVEL_TOLERANCE * depth)
    if abs(level - expected) <= tol:
        return ""
    where, hint = ((f"depth + dx/2 = {expected:.5f} m (the depth {depth:.5f} m, {source})", "") if dx else
                   (f"the depth {depth:.5f} m ({source})", "; an SGN reference written before 2026-12-26 "
                    "recorded physics.depth as its depth: make it again with distsph reference"))
    return (f"the still level {level:.5f} m is {1e3 * (level - expected):+.1f} mm from {where}, more than "
            f"{1e3 * tol:.2g} mm: c0, A/H and the theory's speeds rest on a depth that is not this water's{hint}")


def shape_words(fit: dict, t_s: float, time) -> str:
    """What the summary says of its shape fit (``fit``: wave.ShapeFit as a dict; a summary's ``shape_fit``):
    why it was not made, and that its sample is not at the time asked (``t_asked`` [s] outside the record
    ``time`` [s] sampled every ``t_s`` [s]); '' for a fit made where it was asked (or an older summary's)."""
    t, asked, out = fit.get("t"), fit.get("t_asked"), []
    if asked is not None and t is not None and abs(t - asked) > t_s:
        out.append(f"the shape is fitted at t = {t:.3f} s, the record's {'last' if t < asked else 'first'} "
                   f"sample: the fit time {asked:.4g} s lies outside the record (t = {time[0]:.3f} to "
                   f"{time[-1]:.3f} s; --t-fit sets another)")
    if fit.get("reason"):
        out.append(f"no KdV shape fit at t = {t:.3f} s: {fit['reason']}")
    return "; ".join(out)


def time_end(run: dict):
    """The run's ``time.end`` [s] as its config says it, None where the record has none."""
    end = config_value(run["config"], "time", "end")
    return float(end) if isinstance(end, (int, float)) else None


def end_in(message: str | None):
    """time.end [s] as a summary older than its ``time_end_s`` field said it in its message, else None."""
    found = re.search(r"before time\.end = ([0-9.eE+-]+) s", message or "")
    return float(found.group(1)) if found else None


def no_speed(run: dict, m: dict) -> str:
    """Why the measurement ``m`` holds no speed: too few samples, speeds between the filter's grid times, the
    smoothed crest at the window's edge alone, void speeds, or a crest that never reached the window."""
    t, x_p = run["time"], m["x_p"]
    lo, hi = m["x_range"]
    if t.size < m["window"] + 2:
        return (f"no wave speed: {t.size} sample{'' if t.size == 1 else 's'}, fewer than the {m['window']}-sample "
                "moving average needs (+2 for central differences)")
    fine = wave.wave_speed(t, x_p, m["A"], t_s=m["params"]["t_s"], window=m["window"], resample="fine",
                           x_range=(lo, hi))
    if fine.t.size and m["speeds"].resample == "filter":
        step = m["window"] * m["params"]["t_s"]
        return (f"no wave speed: the smoothed speeds in the window x = [{lo:.3f}, {hi:.3f}] m lie at t = "
                f"{fine.t[0]:.3f} to {fine.t[-1]:.3f} s, where the filter's grid (every {step:.3f} s) "
                f"has none; --resample fine keeps every smoothed sample")
    x_m = wave.moving_average(x_p, m["window"])
    inside = np.flatnonzero((x_m >= lo) & (x_m <= hi))
    if inside.size and not np.any((inside > 0) & (inside < x_m.size - 1)):  # only a central difference's ends
        t_m = wave.moving_average(t, m["window"])
        return (f"no wave speed: the smoothed peak lay in the window x = [{lo:.3f}, {hi:.3f}] m only at its "
                f"{'last' if inside[0] else 'first'} smoothed sample (t = {t_m[inside[0]]:.3f} s), where a central "
                "difference needs one more on each side: a record that goes on longer (time.end) measures it")
    if inside.size:
        return (f"no wave speed: the smoothed peak lay in the window x = [{lo:.3f}, {hi:.3f}] m, but every "
                "speed there is void (a NaN crest position or amplitude inside its moving average)")
    last, smooth = x_p[np.isfinite(x_p)], x_m[np.isfinite(x_m)]
    where = f"{last[-1]:.3f} m" if last.size else "nowhere (no surface)"
    if smooth.size:  # the window holds the smoothed peak, which lags the raw one
        where += f", its {m['window']}-sample average at {smooth[-1]:.3f} m"
    return (f"no wave speed: the smoothed peak never lay in the window x = [{lo:.3f}, {hi:.3f}] m "
            f"(record ends at t = {t[-1]:.3f} s with the peak at {where})")
