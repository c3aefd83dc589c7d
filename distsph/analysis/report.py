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
This module measures a run and writes its JSON, figures and the report;
earlier summaries are read back and re-measured by :mod:`summaries`, the
summary's fields common to both are built by :mod:`fields`;
a run's record is read by :mod:`record`, the figures are drawn by
:mod:`figures`, the Markdown by :mod:`markdown`, what a run says of its
speeds (the summary's message) by :mod:`messages`.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from ..io.layout import folder_problem, make_folder
from . import wave
from .fields import back_wall_gap, check_column_side, clean, speed_fields, stretch_interval, unique_name
from .record import load_run, run_parameters
from .figures import run_figures, study_figures
from .markdown import report_markdown
from .messages import fast_words, level_words, shape_words, speed_message, time_end, wall_words
from .settling import pair_with_sgn
from .summaries import from_summary, load_summary

log = logging.getLogger(__name__)

COST_FIELDS = ("particle_steps", "wall_time_s", "n_particles", "devices", "cards", "n_ranks", "commit")


def figure_text(value) -> str:
    """A figure said on the terminal, to 4 significant digits (report.md and the summaries keep them all);
    "n/a" where a record gave none (its message says why)."""
    return "n/a" if value is None else f"{value:.4g}"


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
    message adds to the speeds' (a still level off the depth, a shape fit moved or not made, a stretch that
    ends near the wall x = 0) is ``notes``.
    """
    p = run_parameters(run)
    check_column_side(run["name"], p["column_x"], p["length"])
    level = _still_level(run, p)
    notes = [level_words(level, p["depth"], p["dx"], p["depth_source"])]
    eta = run["height"] - level
    g = run["gauges"]
    gauge_eta = g["height"] - level if g is not None and g["x"].size else None  # (nt, ng) [m]
    follow = follow_distance(follow, p["t_s"])
    x_p, A = wave.track_peak(run["x"], eta, refine=refine, follow=follow)
    x_range = stretch_interval(p["length"], stretch)
    speeds = wave.wave_speed(run["time"], x_p, A, t_s=p["t_s"], window=window, resample=resample,
                             x_range=x_range)
    c0 = wave.c0(p["g"], p["depth"])
    t_fit = wave.default_t_fit(p["length"]) if t_fit is None else t_fit
    shape = wave.shape_fit(run["time"], run["x"], eta, p["depth"], t_fit=t_fit, refine=refine, length=p["length"])
    notes.append(shape_words(shape._asdict(), p["t_s"], run["time"]))
    notes.append(wall_words(speeds, p["depth"], window, p["t_s"], p["length"]))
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


def summarize(run: dict, m: dict) -> dict:
    """The JSON summary of one run (plain floats, NaN as None), with its peak track (``track``)."""
    p, c0 = m["params"], m["c0"]
    model = run["meta"].get("model", "SPH")
    out = {"name": run["name"], "run_dir": run["dir"], **speed_fields(m["speeds"], p["depth"], c0, model),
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
    return clean(out)


def _gauge_rows(run: dict, m: dict) -> list:
    """wave.gauge_extremes of the run's gauges against its still level; [] for a run without gauges."""
    if m["gauge_eta"] is None:
        return []
    return wave.gauge_extremes(run["time"], run["gauges"]["x"], m["gauge_eta"])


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


# --------------------------------------------------------------------------- the driver


def analyze_runs(run_dirs, out_dir=None, *, window: int = 20, resample: str = "filter",
                 t_fit: float | None = None, refine: bool | str = PEAK_DEFAULT,
                 follow: float | str | None = FOLLOW_DEFAULT,
                 stretch: tuple[float, float] | None = None) -> list[dict]:
    """Analyse runs and write figures, ``summary_<name>.json`` and ``report.md``.

    ``run_dirs``: one run directory or a list; an entry ending in ``.json``
    is an earlier analysis' summary (:func:`summaries.load_summary`). ``out_dir`` defaults to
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
            summary, m = from_summary(load_summary(d), taken, window=window, resample=resample, stretch=stretch)
        else:
            run = load_run(d)
            run["name"] = unique_name(run["name"], taken)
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

