"""The figures of ``distsph analyze``: per run (Figs. 6, 7, the gauge at L - 4 m or 0.4 L and all the case's gauges)
and over runs (Figs. 4, 5, amplitude).

Each function takes the measured run (:func:`report.measure_run`) and returns
a matplotlib figure; :func:`run_figures` and :func:`study_figures` save them
as PNG at ``DPI`` and return their file names. Headless (the Agg backend).
Units SI on every axis.

The PNGs are written with 256 colours (:func:`compact_png`): about 40 % of
matplotlib's RGBA file (a Fig. 6 of 105 kB becomes 40 kB), each pixel's
colour within 0.1 of 255 on average. The committed results stay small, and
the tree that travels to the GPU machine with the Warp bundle stays under
its 64 MiB (benchmarks/device/README.md).
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from . import wave
from .settling import own_error

DPI = 100


def gauge_from_right(length: float) -> float:
    """Where the gauge plot sits [m from x = L]: 4 m (the paper's Fig. 8, the stretch's near end), or in a
    tank shorter than the paper's 10 m channel that end of its scaled stretch, 0.4 L (wave.default_stretch),
    so the plot stays where the speeds are measured. At L - 4 m a 2 m tank's plot was clamped to the cell at
    the far wall; in a 7 m tank (cases/soliton_2d.toml) it moved from x = 3 m to 4.2 m, the stretch's end."""
    return wave.default_stretch(length)[1]


def _axes(width: float = 5.0, height: float = 3.5):
    """A fresh Agg figure and its axes (no pyplot state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot()


def compact_png(src, path: Path) -> None:
    """Write the image ``src`` (a file or a file-like PNG) to ``path`` as a 256-colour PNG (median cut, no dither)."""
    from PIL import Image

    with Image.open(src) as im:
        rgb = im.convert("RGB")
    rgb.quantize(256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(path, optimize=True)


def _save(fig, path: Path) -> str:
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, dpi=DPI, format="png")
    buf.seek(0)
    compact_png(buf, path)
    return path.name


def run_figures(run: dict, m: dict, out: Path) -> dict:
    """Fig. 6, Fig. 7, the gauge plot and, where the case has gauges, all of them; returns {kind: file name}."""
    name = run["name"]
    files = {"fig6": _save(_fig6(run, m), out / f"fig6_{name}.png"),
             "fig7": _save(_fig7(run, m), out / f"fig7_{name}.png"),
             "gauge": _save(_gauge(run, m), out / f"gauge_{name}.png")}
    if m["gauge_eta"] is not None:
        files["gauges"] = _save(_gauges(run, m), out / f"gauges_{name}.png")
    return files


def _fig6(run: dict, m: dict):
    """Space-time image of eta [m], x along the abscissa, t up (paper Fig. 6)."""
    fig, ax = _axes(6.0, 4.0)
    x, t, eta = run["x"], run["time"], m["eta"]
    # the 99.5th percentile, so that the collapsing column does not wash out the wave
    lim = float(np.nanpercentile(np.abs(eta), 99.5)) if np.any(np.isfinite(eta)) else 1.0
    lim = lim if lim > 0 else 1.0
    image = ax.imshow(eta, origin="lower", aspect="auto", cmap="RdBu_r", vmin=-lim, vmax=lim,
                      extent=(x[0], x[-1], t[0], t[-1] if t[-1] > t[0] else t[0] + 1.0),
                      interpolation="nearest")
    for edge in m["x_range"]:
        ax.axvline(edge, color="k", lw=0.6, ls=":")
    fig.colorbar(image, ax=ax, label="eta [m]")
    ax.set(xlabel="x [m]", ylabel="t [s]", title=f"{run['name']}: surface elevation")
    return fig


def _fig7(run: dict, m: dict):
    """eta at the fit time against the fitted KdV sech^2 (paper Fig. 7), the trailing depression marked."""
    fig, ax = _axes()
    fit, x, trough = m["shape"], run["x"], m.get("depression")
    j = int(np.argmin(np.abs(run["time"] - fit.t)))
    ax.plot(x, m["eta"][j], "-", lw=1.2, label=(run.get("meta") or {}).get("model", "SPH"))
    fitted = np.isfinite(fit.k) and not getattr(fit, "reason", "")  # a fit the summary calls not made: none drawn
    if fitted:
        ax.plot(x, wave.kdv_profile(x, fit.A, fit.x_p, m["params"]["depth"]), "--", lw=1.0, label="KdV")
        ax.axvspan(*fit.front, color="0.9", label="front region")
        right = fit.x_p + 8.0 / fit.k
        if trough is not None:  # widened to the trough's far end
            right = max(right, trough.span[1] + 1.0 / fit.k)
        ax.set_xlim(max(x[0], fit.x_p - 8.0 / fit.k), min(x[-1], right))
    if trough is not None:
        ax.plot([trough.x], [trough.depth], "v", ms=6, label=f"trailing depression ({-1e3 * trough.depth:.1f} mm)")
    ax.set(xlabel="x [m]", ylabel="eta [m]",
           title=f"{run['name']}: t = {fit.t:.3f} s" + ("" if fitted or not np.isfinite(fit.k) else ", KdV not fitted"))
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi + 0.4 * (hi - lo))  # room above the crest for the legend
    ax.legend(fontsize=8, loc="upper right")
    return fig


def gauge_series(run: dict, m: dict) -> tuple:
    """(t, eta, source) at x = L - :func:`gauge_from_right`: /gauges if one lies within delta, else the
    surface cell."""
    p = m["params"]
    x_g = p["length"] - gauge_from_right(p["length"])
    if m["gauge_eta"] is not None:
        x = run["gauges"]["x"]
        i = int(np.argmin(np.abs(x - x_g)))
        if abs(x[i] - x_g) <= p["delta"]:
            return run["time"], m["gauge_eta"][:, i], f"gauge at x = {x[i]:.3f} m"
    i = int(np.argmin(np.abs(run["x"] - x_g)))
    return run["time"], m["eta"][:, i], f"surface cell at x = {run['x'][i]:.3f} m"


def _gauge(run: dict, m: dict):
    """Elevation at x = L - 4 m (:func:`gauge_from_right`) against time, shifted so that its peak is at t = 0."""
    fig, ax = _axes()
    t, eta, source = gauge_series(run, m)
    if np.any(np.isfinite(eta)):
        ax.plot(t - t[np.nanargmax(eta)], eta, lw=1.0)
    else:
        ax.text(0.5, 0.5, "no surface data at the gauge", ha="center", transform=ax.transAxes)
    ax.set(xlabel="t - t_peak [s]", ylabel="eta [m]", title=f"{run['name']}: {source}")
    return fig


def _gauges(run: dict, m: dict):
    """Elevation [m] at each of the case's gauges (``output.gauges``, run.h5 /gauges) against time [s]."""
    fig, ax = _axes(6.0, 3.5)
    x = run["gauges"]["x"]
    for j, x_g in enumerate(x):
        eta = m["gauge_eta"][:, j]
        dry = "" if np.any(np.isfinite(eta)) else " (no surface)"
        ax.plot(run["time"], eta, lw=0.9, label=f"x = {x_g:.3f} m{dry}")
    ax.set(xlabel="t [s]", ylabel="eta [m]", title=f"{run['name']}: the case's gauges")
    ax.legend(fontsize=7, ncol=1 + (x.size - 1) // 6, loc="upper left")
    return fig


def study_figures(measured: list, summaries: list, out: Path) -> dict:
    """Fig. 4, Fig. 5 and the amplitude history over all runs; returns {kind: file name}."""
    return {"fig4": _save(_fig4(measured, summaries), out / "fig4_speed_amplitude.png"),
            "fig5": _save(_fig5(summaries), out / "fig5_sigma_delta.png"),
            "amplitude": _save(_amplitude(measured, summaries), out / "amplitude_time.png")}


def _is_sph(summary: dict) -> bool:
    return summary.get("model", "SPH") == "SPH"


def _amplitude(measured: list, summaries: list):
    """A/H of the tracked crest against time, a moving average over the speed window, every run."""
    fig, ax = _axes()
    for m, s in zip(measured, summaries):
        if m["A"] is None:  # a summary written before the peak track was kept
            continue
        a_h, t, w = m["A"] / m["params"]["depth"], m["t"], m["window"]
        ok = np.isfinite(a_h)
        if ok.sum() > w:
            smooth = np.convolve(a_h[ok], np.ones(w) / w, mode="valid")
            ax.plot(t[ok][w // 2:w // 2 + smooth.size], smooth, "-" if _is_sph(s) else "k--", lw=1.2,
                    label=s["name"])
    ax.set(xlabel="t [s]", ylabel="A/H", title="crest amplitude (moving average)")
    if ax.lines:
        ax.legend(fontsize=7)
    else:
        ax.text(0.5, 0.5, "no run has a crest track", ha="center", transform=ax.transAxes)
    return fig


def _fig4(measured: list, summaries: list):
    """c/c0 against A/H per run with the c1 (dashed) and c2 (solid) curves (paper Fig. 4).

    Beyond the paper: the exact Euler solitary wave's law (dotted, to A/H = 0.78;
    euler_soliton.py), which c1 and c2 truncate, and where an SGN reference is among the runs its own law
    sqrt(1 + A/H) (grey, dash-dot; wave.c_sgn), the law its crosses are measured against (``rms_soliton``).
    """
    fig, ax = _axes()
    top = 0.6
    for m, s in zip(measured, summaries):
        a_h = m["speeds"].A / m["params"]["depth"]
        ax.plot(a_h, m["speeds"].c / m["c0"], "o" if _is_sph(s) else "x", ms=4, label=s["name"])
        top = max(top, float(np.max(a_h, initial=0.0)) * 1.1)
    a = np.linspace(0.0, top, 200)
    ax.plot(a, wave.c1(a, 1.0), "k--", lw=1.0, label="c1 (KdV)")
    ax.plot(a, wave.c2(a, 1.0), "k-", lw=1.0, label="c2 (2nd order)")
    exact = np.linspace(0.01, min(top, 0.78), 24)
    ax.plot(exact, wave.c_euler(exact, 1.0), "k:", lw=1.2, label="exact Euler solitary wave")
    if any(s.get("model") == "SGN" for s in summaries):
        ax.plot(a, wave.c_sgn(a, 1.0), "-.", color="0.5", lw=1.0, label="SGN solitary wave")
    ax.set(xlabel="A/H", ylabel="c/c0", title="wave speed against amplitude")
    ax.legend(fontsize=7)
    return fig


def _sigma_II(summary: dict):
    return summary["sigma_II"]


def series(summaries: list, value=_sigma_II) -> dict:
    """{label: [(delta [mm], value)]}: one series per column height H' and scheme (``summary["scheme"]``).

    ``value`` (summary -> float or None) defaults to sigma_II.

    Runs that differ in more than delta (the Mach number, the kernel, the
    walls...) are separate series; a label names H' and, where one column
    has several series, the scheme keys that tell them apart. A summary
    written before the scheme was kept joins its column's "scheme not recorded".
    """
    groups = {}  # (H', scheme as JSON) -> (scheme, points)
    for s in summaries:  # grouped as sigma_II is, so that every value's labels match Fig. 5's series
        if s["sigma_II"] is not None and s["delta"] is not None and _is_sph(s):
            h = None if s["column_height"] is None else round(s["column_height"], 4)
            scheme = s.get("scheme")
            key = (h, "" if scheme is None else json.dumps(scheme, sort_keys=True))
            points = groups.setdefault(key, (scheme, []))[1]
            if value(s) is not None:
                points.append((1e3 * s["delta"], value(s)))
    out = {}
    for (h, _), (scheme, points) in sorted(groups.items(), key=lambda kv: (kv[0][0] is None, kv[0][0] or 0.0,
                                                                            kv[0][1])):
        label = "all runs" if len(groups) == 1 else ("H' unknown" if h is None else f"H' = {h:g} m")
        column = [other for (oh, _), (other, _) in groups.items() if oh == h]
        if len(column) > 1 and scheme is None:
            label += ", scheme not recorded"
        elif len(column) > 1:
            peers = [p for p in column if p is not None]
            differ = sorted(k for k in scheme if any(p.get(k) != scheme[k] for p in peers)) or ["physics.mach"]
            label += ", " + ", ".join(f"{k.split('.')[-1]} {scheme.get(k)}" for k in differ)
        if points:
            out[label] = sorted(points)
    return out


def _fig5(summaries: list):
    """sigma_II against delta [mm], one series per column height H' and scheme (paper Fig. 5).

    Beyond the paper, dashed with open markers where runs are paired with their
    SGN reference: the scheme's own error, the RMS of ``vs_sgn`` (settling.py).
    A red cross over a point: its lattice fills another dam break than its
    series' finest run (``acceptance.other_dam_breaks``), so its line joins two
    experiments there.
    """
    from .acceptance import other_dam_breaks  # acceptance reads this module's series
    fig, ax = _axes(6.0, 4.0)
    drawn = series(summaries)
    for label, points in drawn.items():
        d, sig = np.array(points).T
        ax.plot(d, sig, "o-", label=label)
    odd = other_dam_breaks(summaries)
    marked = [(1e3 * s["delta"], s["sigma_II"]) for s in summaries if s["name"] in odd]
    if marked:
        d, sig = np.array(marked).T
        ax.plot(d, sig, "x", color="red", ms=10, ls="none", label="another dam break than the finest run")
    errors = series(summaries, own_error)
    for label, points in errors.items():
        d, err = np.array(points).T
        ax.plot(d, err, "o--", mfc="none", label=f"{label}: own error")
    if not drawn:
        ax.text(0.5, 0.5, "no SPH run has wave speeds in the window", ha="center", transform=ax.transAxes)
    else:
        ax.legend(fontsize=7)
    title = "RMS deviation from c2" + (" (solid), own error vs SGN (dashed)" if errors else "")
    ax.set(xlabel="delta [mm]", ylabel="sigma_II" + (", own error" if errors else ""), title=title)
    return fig
