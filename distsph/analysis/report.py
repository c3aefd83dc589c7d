"""Read run directories, measure the solitary wave, write figures and a report.

Reads ``RUN_DIR/run.h5`` (docs/run_layout.md) and reproduces the paper's
analysis (SCHEME.md, "Wave analysis"; Toth 2017 sec. 7): Fig. 4 (c/c0
against A/H with the c1 and c2 curves, and the exact Euler law they
truncate), Fig. 5 (sigma_II against delta),
Fig. 6 (space-time surface), Fig. 7 (shape against KdV at t = 6.6 s, 6.6 s L / 10 in a tank under
10 m), a gauge record at x = L - 4 m (0.4 L from x = L in a tank shorter than the paper's 10 m channel),
a JSON summary per run and ``report.md``. Units SI.
The case's own gauges (``output.gauges``) are drawn together and tabulated
(highest and lowest elevation, and when: ``gauges`` of the summary).
Beyond the paper, each summary also measures the speeds against the
solitary-wave law of the run's own equations (``rms_soliton``: the exact
Euler wave for SPH, euler_soliton.py; sqrt(g (H + A)) for an SGN record),
which separates a wave still settling from the truncation of c2; with the
SGN reference of the same dam break among the runs, an SPH summary's
``vs_sgn`` is its deviation less the SGN's, the scheme's own error (settling.py).
This module measures and writes the JSON, and reads earlier summaries back;
a run's record is read by :mod:`record`, the figures are drawn by
:mod:`figures`, the Markdown by :mod:`markdown`, what a run says of its
speeds (the summary's message) by :mod:`messages`.
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from ..geometry import end_gap
from ..io.layout import folder_problem, make_folder
from . import wave
from .record import load_run, run_parameters
from .figures import run_figures, study_figures
from .markdown import report_markdown
from .messages import (end_in, fast_count, fast_words, level_words, no_speed, reversed_words, shape_words,
                       short_record, speed_message, time_end)
from .settling import pair_with_sgn

log = logging.getLogger(__name__)

COST_FIELDS = ("particle_steps", "wall_time_s", "n_particles", "devices", "cards", "n_ranks", "commit")


def figure_text(value) -> str:
    """A figure said on the terminal, to 4 significant digits (report.md and the summaries keep them all);
    "n/a" where a record gave none (its message says why)."""
    return "n/a" if value is None else f"{value:.4g}"


# --------------------------------------------------------------------------- earlier summaries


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
        sp["c_minus_c2_over_c2"] = _clean(wave.deviation_from_c2(c, A, depth, c0).tolist())
    if "c_minus_cs_over_cs" not in sp or "mean_abs_cs_minus_c2_over_c0" not in s:  # ... before the laws, or
        # before their distance from c2 (2026-12-23): the same speeds, so the same rms_soliton
        fields, per_sample = _clean(_law_fields(c, A, depth, c0, s.get("model")))
        s.update(fields)
        sp["c_minus_cs_over_cs"] = per_sample
    if "back_wall_gap_dx" not in s:  # written before 2026-12-23
        s["back_wall_gap_dx"] = back_wall_gap(s)
    # where its Fig. 6, Fig. 7 and gauge plot are: beside it, or (a summary re-written by an analysis of
    # an earlier one, figures None) where that one said they were
    drawn = str(path) if s.get("figures") else s.get("figures_from") or s.get("summary_file") or str(path)
    return dict(s, figures=None, summary_file=str(path), figures_from=drawn)


def _from_summary(s: dict, taken: list, *, window: int, resample: str, stretch) -> tuple[dict, dict]:
    """(summary, measured) of a loaded summary: re-measured from its track if it has one, else as it is."""
    s["name"] = _unique(s["name"], taken)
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


# --------------------------------------------------------------------------- measuring


PEAK_DEFAULT = "crest"
"""Sub-cell peak estimate of ``distsph analyze`` (wave.track_peak; the paper's is "none")."""
FOLLOW_DEFAULT = "auto"
"""Search half-width around the previous peak (wave.track_peak; the paper's is the global max): metres, or
"auto" for :func:`follow_distance` of the run's sample interval."""
FOLLOW_M = 0.25
"""The auto search half-width [m] at t_s <= 0.033 s: about six times the wave's travel per sample."""
FOLLOW_SPEED = 7.5
"""[m/s]: the auto half-width grows as FOLLOW_SPEED t_s beyond t_s = 0.033 s, so a coarsely sampled crest
stays inside it."""


def follow_distance(follow, t_s: float) -> float | None:
    """The search half-width [m] for ``follow`` (metres, None: the global maximum, "auto") at interval t_s [s]."""
    return max(FOLLOW_M, FOLLOW_SPEED * t_s) if follow == "auto" else follow


def measure_run(run: dict, *, window: int = 20, resample: str = "filter", t_fit: float | None = None,
                refine: bool | str = PEAK_DEFAULT, follow: float | str | None = FOLLOW_DEFAULT,
                stretch: tuple[float, float] | None = None) -> dict:
    """Still level, elevation, peak track, speeds and shape fit of one run (SCHEME.md).

    ``refine`` and ``follow`` [m] choose the peak tracking (wave.track_peak); the
    defaults fit a parabola over the crest and follow the leading crest, which
    cut sigma_II by 2 to 4 times on the H100 runs of docs/results/ against the
    paper's highest-cell track (``refine="none", follow=None``). ``stretch``
    (far, near) [m from the right-hand end]: where speeds are measured (None: the paper's 9 to 4 m, or
    its proportions of a tank shorter than its 10 m channel, wave.default_stretch). ``t_fit`` [s]: the
    shape fit's time (None: the paper's 6.6 s, scaled alike, wave.default_t_fit). What the summary's
    message adds to the speeds' (a still level off the depth, a shape fit moved or not made) is ``notes``.
    """
    p = run_parameters(run)
    _check_column_side(run["name"], p["column_x"], p["length"])
    level = _still_level(run, p)
    notes = [level_words(level, p["depth"], p["dx"], p["depth_source"])]
    eta = run["height"] - level
    g = run["gauges"]
    gauge_eta = g["height"] - level if g is not None and g["x"].size else None  # (nt, ng) [m]
    follow = follow_distance(follow, p["t_s"])
    x_p, A = wave.track_peak(run["x"], eta, refine=refine, follow=follow)
    x_range = _x_range(p["length"], stretch)
    speeds = wave.wave_speed(run["time"], x_p, A, t_s=p["t_s"], window=window, resample=resample,
                             x_range=x_range)
    c0 = wave.c0(p["g"], p["depth"])
    t_fit = wave.default_t_fit(p["length"]) if t_fit is None else t_fit
    shape = wave.shape_fit(run["time"], run["x"], eta, p["depth"], t_fit=t_fit, refine=refine, length=p["length"])
    notes.append(shape_words(shape._asdict(), p["t_s"], run["time"]))
    for note in [fast_words(speeds, c0)] + notes:
        if note:
            log.warning("%s: %s", run.get("name", "run"), note)
    j = int(np.argmin(np.abs(run["time"] - shape.t)))  # the shape fit's sample
    trough = wave.trailing_depression(run["x"], eta[j], shape.x_p, shape.A)
    return {"params": p, "level": level, "eta": eta, "gauge_eta": gauge_eta, "x_p": x_p, "A": A, "t": run["time"],
            "speeds": speeds, "x_range": x_range, "window": window, "shape": shape, "depression": trough,
            "c0": c0, "peak": {"refine": str(refine), "follow_m": follow}, "notes": [n for n in notes if n]}


def _still_level(run: dict, p: dict) -> float:
    """wave.still_level of the run's first sample [m] (a ConfigError where it has no surface to measure it
    on); a run without a depth (``p["depth"]`` None) takes it as that level less dx/2."""
    try:
        level = wave.still_level(run["x"], run["height"][0], length=p["length"], column_width=p["column_width"])
    except ValueError as exc:  # a first sample with no surface away from the walls and the column
        from ..schema import ConfigError

        raise ConfigError(f"analyze {run['name']}: no still level to measure the wave from ({exc}; "
                          f"tank L = {p['length']:g} m, the column from x = {p['length'] - p['column_width']:g} m: "
                          "the still water left of it is the ambient level)") from None
    if p["depth"] is None:
        p["depth"], p["depth_source"] = level - 0.5 * (p["dx"] or 0.0), "still level - dx/2"
    return level


def _check_column_side(name: str, span, length: float) -> None:
    """A ConfigError unless the dam-break column's x range ``span`` [m] (None: no column) stands in the
    right-hand half of the ``length`` [m] tank.

    Every measure here follows a wave travelling towards -x from a column at x = L (cases/solitary_base.toml):
    the still level leaves out the cells beside x = L, the stretch is counted from x = L and speeds towards
    -x are the positive ones. A column at x = 0 sends its wave towards +x, which would be measured as noise
    with a warning, so it is refused by name, with the mirrored case that analyze can measure.
    """
    if span is None or sum(span) >= length:  # its middle in the right-hand half
        return
    from ..schema import ConfigError

    raise ConfigError(f"analyze {name}: its dam-break column (the tallest [[fluid]] block, x = [{span[0]:g}, "
                      f"{span[1]:g}] m) stands in the left-hand half of the {length:g} m tank; analyze measures "
                      "a wave that runs towards x = 0 from a column at the right-hand end x = L, as in "
                      "cases/solitary_base.toml: mirror the case (each block's x = [a, b] becomes "
                      "[L - b, L - a], each gauge x becomes L - x) and run it again")


def _check_summary_side(s: dict, t, x_p) -> None:
    """_check_column_side of a summary: from its ``column_x_m``, or where it has none (written before
    2026-12-25) from its crest track, a ConfigError where the first quarter of it runs towards +x (a left-hand
    column's wave; a quarter, so that a wave reflected at x = 0 later in a long record does not count)."""
    if "column_x_m" in s:
        return _check_column_side(s["name"], s["column_x_m"], s["length"])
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


def _x_range(length: float, stretch) -> tuple[float, float]:
    """The stretch (far, near) [m from x = L] as an x interval [m], checked against the tank; None: the
    paper's in a tank at least its 10 m channel's length, else its proportions (wave.default_stretch), said
    in the log."""
    if stretch is None:
        stretch = wave.default_stretch(length)
        if stretch != wave.PAPER_STRETCH:
            log.info("the %g m tank is shorter than the paper's %g m channel: measuring its stretch (%g to %g m "
                     "from x = L) in proportion, %.4g to %.4g m (--stretch sets another)", length,
                     wave.PAPER_CHANNEL, *wave.PAPER_STRETCH, *stretch)
    far, near = (float(v) for v in stretch)
    if not 0.0 <= near < far <= length:
        from ..schema import ConfigError

        raise ConfigError(f"--stretch {far:g} {near:g} (FAR NEAR, metres from the right-hand end): need "
                          f"0 <= NEAR < FAR <= L = {length:g} m, this run's tank length (this tank's default, "
                          "the paper's 9 and 4 m of its 10 m channel or their proportions in a shorter tank: "
                          "--stretch {:.4g} {:.4g})".format(*wave.default_stretch(length)))
    return (length - far, length - near)


def summarize(run: dict, m: dict) -> dict:
    """The JSON summary of one run (plain floats, NaN as None), with its peak track (``track``)."""
    p, c0 = m["params"], m["c0"]
    model = run["meta"].get("model", "SPH")
    out = {"name": run["name"], "run_dir": run["dir"], **_speed_fields(m["speeds"], p["depth"], c0, model),
           "window_samples": m["window"], "x_range_m": list(m["x_range"]),
           "depth_used_m": p["depth"], "depth_source": p["depth_source"], "still_level_m": m["level"],
           "level_minus_depth_m": m["level"] - p["depth"], "c0_m_s": c0,
           "shape_fit": m["shape"]._asdict(),
           "trailing_depression": None if m["depression"] is None else m["depression"]._asdict(),
           "t_end_s": float(run["time"][-1]) if run["time"].size else None, "time_end_s": time_end(run),
           "track": {"t_s": m["t"].tolist(), "x_p_m": m["x_p"].tolist(), "A_m": m["A"].tolist()},
           "peak_tracking": m["peak"],
           "message": "; ".join(v for v in [speed_message(run, m), *m.get("notes", [])] if v),
           "model": model, "scheme": scheme_of(run["config"]), "gauges": _gauge_rows(run, m)}
    out.update({k: p[k] for k in ("delta", "dx", "length", "t_s", "depth_nominal", "depth_filled",
                                  "column_height", "column_filled", "column_width_filled")})
    out["column_x_m"] = None if p["column_x"] is None else list(p["column_x"])
    out.update({k: run["meta"].get(k) for k in COST_FIELDS})
    out["back_wall_gap_dx"] = back_wall_gap(out)
    return _clean(out)


def _gauge_rows(run: dict, m: dict) -> list:
    """wave.gauge_extremes of the run's gauges against its still level; [] for a run without gauges."""
    if m["gauge_eta"] is None:
        return []
    return wave.gauge_extremes(run["time"], run["gauges"]["x"], m["gauge_eta"])


def back_wall_gap(s: dict) -> float | None:
    """How far [dx] the run's last lattice column sits from the wall x = L (None without length and dx).

    Computed from the summary's ``length`` and ``dx`` (geometry.end_gap), so older summaries have it too:
    the column's, where it stands at the right-hand end, as in every solitary case (solitary_base.toml).
    One dam break keeps it (acceptance.GAP_TOL; docs/results/wide_kernel/ section 24).
    """
    length, dx = s.get("length"), s.get("dx")
    return None if not length or not dx else float(end_gap(length, dx))


SCHEME_KEYS = {"physics": None, "walls": None, "resolution": ("neighbours", "support"),
               "time": ("cfl", "closing_softening", "dt_min_ratio"), "domain": ("dimension",),
               "numerics": ("precision", "fast_math")}
"""What a resolution series holds fixed: these config sections (None: all of the section's keys)."""
SCHEME_OMITTED_AT = {"numerics.fast_math": False}
"""Keys newer than most runs: left out of a scheme at these values, so a run made before the key existed and
one made with its default are one scheme."""


def scheme_of(config: dict) -> dict | None:
    """The run's SCHEME_KEYS as flat {"physics.mach": 0.025, ...}; None for a run without a config."""
    if not config:
        return None
    out = {}
    for section, keys in SCHEME_KEYS.items():
        table = config.get(section, {})
        for key in keys or sorted(table):
            name = f"{section}.{key}"
            at_omitted = name in SCHEME_OMITTED_AT and table.get(key) == SCHEME_OMITTED_AT[name]
            if key in table and not at_omitted:
                out[name] = table[key]
    return out


def _speed_fields(s, depth: float, c0: float, model: str | None) -> dict:
    """The summary's fields that come from a speed series ``s`` (wave.SpeedSeries).

    ``depth`` [m], ``c0`` [m/s]; ``model`` (SPH, SGN) picks the solitary-wave law
    of ``rms_soliton`` (wave.soliton_law).
    """
    a_h = s.A / depth
    law, per_sample = _law_fields(s.c, s.A, depth, c0, model)
    return {"n_speeds": int(s.t.size), "n_speeds_reversed": s.reversed, "n_speeds_fast": fast_count(s, c0),
            "resample": s.resample,
            "sigma_II": wave.sigma_II(s.c, s.A, depth, c0), "rms_c1": wave.rms_c1(s.c, s.A, depth, c0), **law,
            "mean_A_over_H": _mean(a_h), "A_over_H_range": _range(a_h),
            "speed_range_m_s": _range(s.c), "c_over_c0_range": _range(s.c / c0),
            "mean_abs_c1_minus_c2_over_c0": _mean(np.abs(wave.c1(a_h, c0) - wave.c2(a_h, c0)) / c0),
            "speeds": {"t_s": s.t.tolist(), "c_m_s": s.c.tolist(), "A_m": s.A.tolist(),
                       "c_minus_c2_over_c2": wave.deviation_from_c2(s.c, s.A, depth, c0).tolist(),
                       "c_minus_cs_over_cs": per_sample}}


def _law_fields(c, A, depth: float, c0: float, model: str | None) -> tuple[dict, list]:
    """({soliton_law, rms_soliton, mean_abs_cs_minus_c2_over_c0}, per-sample (c - c_s)/c_s) against
    ``model``'s own solitary-wave law c_s; the mean is the law's own distance from c2 over the amplitudes."""
    name, law = wave.soliton_law(model)
    a_h = np.asarray(A, dtype=float) / depth
    return ({"soliton_law": name, "rms_soliton": wave.rms_soliton(c, A, depth, c0, model),
             "mean_abs_cs_minus_c2_over_c0": _mean(np.abs(law(a_h, c0) - wave.c2(a_h, c0)) / c0)},
            wave.deviation_from_soliton(c, A, depth, c0, model).tolist())


def remeasure_summary(s: dict, *, window: int, resample: str, stretch) -> tuple[dict, dict]:
    """(summary, measured) of an earlier summary's peak track, its speeds measured with these options
    (a left-hand column's summary refused, _check_summary_side).

    The track is the one the summary's ``peak_tracking`` made, and its shape fit
    is kept; ``window``, ``resample`` and ``stretch`` as in :func:`measure_run`.
    """
    t, x_p, A = (np.asarray(s["track"][k], float) for k in ("t_s", "x_p_m", "A_m"))
    _check_summary_side(s, t, x_p)
    x_range = _x_range(s["length"], stretch)
    sp = wave.wave_speed(t, x_p, A, t_s=s["t_s"], window=window, resample=resample, x_range=x_range)
    short = short_record(t, s.get("time_end_s", end_in(s.get("message"))), s["t_s"], x_p, window, x_range,
                         resample)
    none = "" if sp.t.size else no_speed({"time": t}, {"x_p": x_p, "A": A, "x_range": x_range, "window": window,
                                                       "params": {"t_s": s["t_s"]}, "speeds": sp})
    level = level_words(s["still_level_m"], s["depth_used_m"], s.get("dx"), s["depth_source"])
    shape = shape_words(s["shape_fit"], s["t_s"], t)  # the fit is kept: what it said, said again
    message = "; ".join(v for v in (none, reversed_words(sp), fast_words(sp, s["c0_m_s"]), short, level, shape)
                        if v)
    out = dict(s, **_clean(_speed_fields(sp, s["depth_used_m"], s["c0_m_s"], s.get("model"))), window_samples=window,
               x_range_m=list(x_range), message=message)
    return out, _summary_view(s, sp, t, A, window)


def _mean(v) -> float:
    return float(np.mean(v)) if np.size(v) else float("nan")


def _range(v) -> list:
    return [float(np.min(v)), float(np.max(v))] if np.size(v) else [None, None]


def _clean(value):
    """NaN/inf to None, numpy scalars and tuples to plain JSON types."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, (np.generic,)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


# --------------------------------------------------------------------------- the driver


def analyze_runs(run_dirs, out_dir=None, *, window: int = 20, resample: str = "filter",
                 t_fit: float | None = None, refine: bool | str = PEAK_DEFAULT,
                 follow: float | str | None = FOLLOW_DEFAULT,
                 stretch: tuple[float, float] | None = None) -> list[dict]:
    """Analyse runs and write figures, ``summary_<name>.json`` and ``report.md``.

    ``run_dirs``: one run directory or a list; an entry ending in ``.json``
    is an earlier analysis' summary (:func:`load_summary`). ``out_dir`` defaults to
    ``RUN_DIR/analysis/`` for one run, else ``analysis/`` beside the first run.
    Returns the per-run summaries (the JSON contents). ``window``,
    ``resample``, ``refine`` and ``follow`` [m] as in :func:`wave.wave_speed` and :func:`wave.track_peak`;
    ``t_fit`` [s] and ``stretch`` as in :func:`measure_run`.
    """
    dirs = _once([Path(run_dirs)] if isinstance(run_dirs, (str, Path)) else [Path(d) for d in run_dirs])
    alone = len(dirs) == 1 and dirs[0].suffix != ".json"
    out = Path(out_dir) if out_dir else (dirs[0] / "analysis" if alone else dirs[0].parent / "analysis")
    if out_dir and (problem := folder_problem(out)):  # a given --out: before the measuring, not after it
        from ..schema import ConfigError

        raise ConfigError(f"analyze --out {out}: {problem}")
    measured, summaries, drawn = [], [], []
    for d in dirs:  # every run measured (a bad --stretch refused) before anything is written
        taken = [s["name"] for s in summaries]
        if d.suffix == ".json":  # an earlier analysis' summary joins the cross-run figures
            summary, m = _from_summary(load_summary(d), taken, window=window, resample=resample, stretch=stretch)
        else:
            run = load_run(d)
            run["name"] = _unique(run["name"], taken)
            m = measure_run(run, window=window, resample=resample, t_fit=t_fit, refine=refine, follow=follow,
                            stretch=stretch)
            summary = summarize(run, m)
            drawn.append((run, m, summary))
        log.info("%s: sigma_II = %s over %d speeds (%s)", summary["name"], figure_text(summary["sigma_II"]),
                 summary["n_speeds"], summary["resample"])
        measured.append(m)
        summaries.append(summary)
    make_folder(out, "analyze")
    for run, m, summary in drawn:
        summary["figures"] = run_figures(run, m, out)
    pair_with_sgn(summaries)
    for summary, m in zip(summaries, measured):
        target = out / f"summary_{summary['name']}.json"
        if m["A"] is not None and not _is_source(summary, target):  # a track-less summary is only quoted
            target.write_text(json.dumps(summary, indent=2))
    study = study_figures(measured, summaries, out)
    (out / "report.md").write_text(report_markdown(summaries, study))
    log.info("report: %s (figures and summaries beside it)", out / "report.md")
    return summaries


def _once(dirs: list) -> list:
    """``dirs`` with each run directory or summary kept once, a warning naming any given again: the same run
    twice was renamed NAME_2 and joined the series as a second run (its delta twice: check 2 'n/a')."""
    kept, seen = [], {}
    for d in dirs:
        key = d.resolve()
        if key in seen:
            log.warning("analyze: %s given twice (as %s): measured once", d, seen[key])
            continue
        seen[key] = d
        kept.append(d)
    return kept


def _is_source(summary: dict, target: Path) -> bool:
    """Whether ``target`` is the earlier analysis' file this summary was read from: it is kept as written,
    with its figure links (the re-measure is in the report)."""
    source = summary.get("summary_file")
    return source is not None and Path(source).resolve() == target.resolve()


def _unique(name: str, taken: list) -> str:
    n, candidate = 2, name
    while candidate in taken:
        candidate, n = f"{name}_{n}", n + 1
    return candidate
