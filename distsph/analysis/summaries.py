"""Earlier analyses' summaries read back (``distsph analyze ... summary_<name>.json``) and re-measured.

A summary with a peak track (``track``, written since 2026-12-17) has its speeds measured again with this
analysis' window, resampling and stretch (:func:`remeasure_summary`); an older one joins as it was
measured. Either joins Fig. 4, Fig. 5 and the report's table beside the runs measured from their records
(:mod:`report`), whose field builders (:mod:`fields`) it shares. Units SI.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from . import wave
from .fields import back_wall_gap, check_column_side, clean, law_fields, speed_fields, stretch_interval, unique_name
from .messages import (end_in, fast_words, level_words, no_speed, reversed_words, shape_words, short_record,
                       wall_words)


def load_summary(path) -> dict:
    """An earlier analysis' ``summary_<name>.json`` as a summary of this one.

    Its figures stay where they were drawn (``figures`` becomes None,
    ``summary_file`` names the file and ``figures_from`` the summary beside
    which they lie, through any re-written copies); its speeds join Fig. 4, Fig. 5 and the
    report's table. A summary with a peak track (``track``, written since
    2026-12-17) has them re-measured with this analysis' window, resampling
    and stretch (:func:`remeasure_summary`); an older one as it was measured
    (``x_range_m``, ``window_samples``).
    """
    from ..schema import ConfigError  # a wrong argument: exit 2 from the CLI

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such summary file")
    try:
        s = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path}: not a readable summary JSON ({exc})") from exc
    need = ("name", "sigma_II", "delta", "column_height", "speeds", "c0_m_s", "depth_used_m", "shape_fit")
    missing = [k for k in need if not isinstance(s, dict) or k not in s]
    if missing:
        raise ConfigError(f"{path}: not a distsph analysis summary (no {', '.join(missing)})")
    sp = s["speeds"]
    c, A, depth, c0 = np.asarray(sp["c_m_s"], float), np.asarray(sp["A_m"], float), s["depth_used_m"], s["c0_m_s"]
    if "c_minus_c2_over_c2" not in sp:  # summaries written before the per-sample deviations
        sp["c_minus_c2_over_c2"] = clean(wave.deviation_from_c2(c, A, depth, c0).tolist())
    if "c_minus_cs_over_cs" not in sp or "mean_abs_cs_minus_c2_over_c0" not in s:  # ... before the laws, or
        # before their distance from c2 (2026-12-23): the same speeds, so the same rms_soliton
        fields, per_sample = clean(law_fields(c, A, depth, c0, s.get("model")))
        s.update(fields)
        sp["c_minus_cs_over_cs"] = per_sample
    if "back_wall_gap_dx" not in s:  # written before 2026-12-23
        s["back_wall_gap_dx"] = back_wall_gap(s)
    # where its Fig. 6, Fig. 7 and gauge plot are: beside it, or (a summary re-written by an analysis of
    # an earlier one, figures None) where that one said they were
    drawn = str(path) if s.get("figures") else s.get("figures_from") or s.get("summary_file") or str(path)
    return dict(s, figures=None, summary_file=str(path), figures_from=drawn)


def from_summary(s: dict, taken: list, *, window: int, resample: str, stretch) -> tuple[dict, dict]:
    """(summary, measured) of a loaded summary: re-measured from its track if it has one, else as it is."""
    s["name"] = unique_name(s["name"], taken)
    if s.get("track"):
        return remeasure_summary(s, window=window, resample=resample, stretch=stretch)
    sp = s["speeds"]
    speeds = SimpleNamespace(t=np.asarray(sp["t_s"], float), c=np.asarray(sp["c_m_s"], float),
                             A=np.asarray(sp["A_m"], float))
    return s, _summary_view(s, speeds)


def _summary_view(s: dict, speeds, t=None, A=None, window=None) -> dict:
    """What the cross-run figures read of a summary's run; ``A`` None: no crest track (Fig. 4 and 5 only)."""
    return {"params": {"depth": s["depth_used_m"]}, "c0": s["c0_m_s"], "speeds": speeds, "A": A, "t": t,
            "window": window}


def _check_summary_side(s: dict, t, x_p) -> None:
    """fields.check_column_side of a summary: from its ``column_x_m``, or where it has none (written before
    2026-12-25) from its crest track, a ConfigError where the first quarter of it runs towards +x (a left-hand
    column's wave; a quarter, so that a wave reflected at x = 0 later in a long record does not count)."""
    if "column_x_m" in s:
        return check_column_side(s["name"], s["column_x_m"], s["length"])
    finite = np.flatnonzero(np.isfinite(x_p))
    if finite.size < 4:
        return
    i, j = finite[0], finite[finite.size // 4]
    if x_p[j] <= x_p[i]:
        return
    from ..schema import ConfigError

    raise ConfigError(f"analyze {s['name']}: its summary's crest runs towards +x (x = {x_p[i]:.3f} m at "
                      f"t = {t[i]:.3f} s to {x_p[j]:.3f} m at t = {t[j]:.3f} s); analyze measures a wave that runs "
                      "towards x = 0, from a column at the right-hand end x = L")


def remeasure_summary(s: dict, *, window: int, resample: str, stretch) -> tuple[dict, dict]:
    """(summary, measured) of an earlier summary's peak track, its speeds measured with these options
    (a left-hand column's summary refused, _check_summary_side).

    The track is the one the summary's ``peak_tracking`` made, and its shape fit
    is kept; ``window``, ``resample`` and ``stretch`` as in :func:`report.measure_run`.
    """
    t, x_p, A = (np.asarray(s["track"][k], float) for k in ("t_s", "x_p_m", "A_m"))
    _check_summary_side(s, t, x_p)
    x_range = stretch_interval(s["length"], stretch)
    sp = wave.wave_speed(t, x_p, A, t_s=s["t_s"], window=window, resample=resample, x_range=x_range)
    short = short_record(t, s.get("time_end_s", end_in(s.get("message"))), s["t_s"], x_p, window, x_range,
                         resample)
    none = "" if sp.t.size else no_speed({"time": t}, {"x_p": x_p, "A": A, "x_range": x_range, "window": window,
                                                       "params": {"t_s": s["t_s"]}, "speeds": sp})
    level = level_words(s["still_level_m"], s["depth_used_m"], s.get("dx"), s["depth_source"])
    shape = shape_words(s["shape_fit"], s["t_s"], t)  # the fit is kept: what it said, said again
    wall = wall_words(sp, s["depth_used_m"], window, s["t_s"], s["length"])
    message = "; ".join(v for v in (none, reversed_words(sp), fast_words(sp, s["c0_m_s"]), short, level, shape,
                                    wall) if v)
    out = dict(s, **clean(speed_fields(sp, s["depth_used_m"], s["c0_m_s"], s.get("model"))), window_samples=window,
               x_range_m=list(x_range), message=message)
    return out, _summary_view(s, sp, t, A, window)
