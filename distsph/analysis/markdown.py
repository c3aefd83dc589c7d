"""The Markdown report of ``distsph analyze``: one table row per run, the per-sample speeds, the shape, the figures.

Reads only the plain summaries :mod:`report` writes (and the figure names of
:mod:`figures`; the series checks of :mod:`acceptance`); it measures nothing.
"""

from __future__ import annotations

from ..provenance import distinct_cards
from . import acceptance


def _fmt(value, spec: str = ".4g") -> str:
    return "-" if value is None else format(value, spec)


def _times(value, factor: float):
    return None if value is None else factor * value


def _devices(s: dict) -> str:
    """The table's devices cell: "cuda:0 (NVIDIA H100 80GB HBM3)"; the cards once each, where the run kept them."""
    devices, cards = s.get("devices") or "-", s.get("cards")
    return f"{devices} ({', '.join(distinct_cards(cards))})" if cards else devices


def _peak_words(summaries: list) -> str:
    kinds = {(s.get("peak_tracking") or {}).get("refine") for s in summaries}
    follows = {(s.get("peak_tracking") or {}).get("follow_m") for s in summaries}
    follow = ", ".join("global maximum" if f is None else f"within {f:.3g} m of the previous peak" for f in follows)
    return f"sub-cell estimate {', '.join(map(str, kinds))}, {follow}"


def _stretch_words(summaries: list) -> str:
    spans = sorted({(s["length"] - s["x_range_m"][0], s["length"] - s["x_range_m"][1]) for s in summaries
                    if s.get("length") is not None})
    return ", ".join(f"{far:g} to {near:g} m from x = L" for far, near in spans) or "the stretch"


def _per_sample_lines(summaries: list) -> list:
    """One line per run with speeds: the sample times, (c - c2)/c2 and (c - c_s)/c_s [%] at each."""
    rows = [s for s in summaries if s["n_speeds"]]
    if not rows:
        return []
    lines = ["", "Per-sample speeds against c2 (the samples sigma_II pools), (c - c2)/c2 [%], and against "
             "the solitary-wave law of the run's own equations (Euler for SPH, SGN for SGN), (c - c_s)/c_s [%]:",
             ""]
    for s in rows:
        sp = s["speeds"]
        times = ", ".join(f"{t:.2f}" for t in sp["t_s"])
        line = (f"- **{s['name']}**: t = {times} s: {_percents(sp['c_minus_c2_over_c2'])}; "
                f"against {s['soliton_law']}: {_percents(sp['c_minus_cs_over_cs'])}")
        paired = s.get("vs_sgn")
        if paired:
            shared = paired.get("t_s", sp["t_s"])
            at = ("" if len(shared) == len(sp["t_s"])
                  else f" at the {len(shared)} times they share, to {shared[-1]:.2f} s")
            line += (f"; less the settling of its SGN reference {paired['reference']}{at} (the scheme's own "
                     f"error, settling.py): {_percents(paired['per_sample'])}, RMS "
                     + ("-" if paired["rms"] is None else f"{100 * paired['rms']:.3f} %"))
        lines.append(line)
    return lines


def _shape_lines(summaries: list) -> list:
    """One line per run: the KdV fit at its time and the trailing depression behind the crest (Fig. 7)."""
    lines = ["", "The shape (Fig. 7): the KdV fit over the front half-width, and the trailing depression (the "
             "first stretch of eta < 0 behind the crest deeper than 5 % of A, wave.trailing_depression):", ""]
    for s in summaries:
        fit, trough = s["shape_fit"], s.get("trailing_depression", "unknown")
        rms = (f"not fitted ({fit['reason']})" if fit.get("reason") else
               f"shape RMS {_fmt(_times(fit['rms_over_A'], 100), '.1f')} % of A over {fit.get('n_cells', '?')} cells")
        words = (f"at t = {_fmt(fit['t'], '.2f')} s: crest at x = {_fmt(fit['x_p'], '.3f')} m, A = "
                 f"{_fmt(_times(fit['A'], 1e3), '.1f')} mm, {rms}; ")
        if trough == "unknown":
            words += "trailing depression not in this summary (analysed before it was measured)"
        elif trough is None:
            words += "no trailing depression in the sample"
        else:
            words += (f"trailing depression {-1e3 * trough['depth']:.1f} mm deep at x = {trough['x']:.2f} m, "
                      f"{trough['behind']:.2f} m behind the crest (eta < 0 from {trough['span'][0]:.2f} to "
                      f"{trough['span'][1]:.2f} m)")
        lines.append(f"- **{s['name']}** {words}")
    return lines


def _gauge_lines(s: dict) -> list:
    """The table of the run's gauges (summary ``gauges``: wave.gauge_extremes); none for a run without."""
    rows = s.get("gauges") or []
    if not rows:
        return []
    lines = ["The case's gauges (elevation against the still level):", "",
             "| x [m] | highest eta [mm] | at t [s] | lowest eta [mm] | at t [s] |", "| --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['x_m']:.3f} | {_fmt(_times(r['eta_max_m'], 1e3), '.2f')} | {_fmt(r['t_max_s'], '.3f')} "
                     f"| {_fmt(_times(r['eta_min_m'], 1e3), '.2f')} | {_fmt(r['t_min_s'], '.3f')} |")
    return lines + [""]


def _percents(values) -> str:
    return ", ".join("-" if d is None else f"{100 * d:+.2f}" for d in values)


def report_markdown(summaries: list, study: dict) -> str:
    """The Markdown report: one table row per run, messages, then the figures."""
    lines = ["# Solitary-wave analysis", "",
             "SCHEME.md, wave analysis (Toth 2017 sec. 7). eta = surface height - still level; "
             f"c0 = sqrt(g H) with the depth H listed; speeds from peaks inside {_stretch_words(summaries)}; "
             f"peak tracking: {_peak_words(summaries)}.", "",
             "| run | delta [mm] | H' [m] | depth H [m] (source) | still level [m] | n speeds (resample) "
             "| mean A/H | c/c0 range | sigma_II | rms vs c1 | rms vs own soliton (law) | mean abs(c1-c2)/c0 "
             "| shape rms/A | particle-steps | wall [s] | devices (cards) | commit |",
             "|" + " --- |" * 17]
    for s in summaries:
        delta = None if s["delta"] is None else 1e3 * s["delta"]
        lo, hi = s["c_over_c0_range"]
        lines.append(
            f"| {s['name']} | {_fmt(delta)} | {_fmt(s['column_height'])} | {_fmt(s['depth_used_m'], '.5f')} "
            f"({s['depth_source']}) | {_fmt(s['still_level_m'], '.5f')} | {s['n_speeds']} ({s['resample']}) "
            f"| {_fmt(s['mean_A_over_H'], '.3f')} | {_fmt(lo, '.4f')} to {_fmt(hi, '.4f')} "
            f"| {_fmt(s['sigma_II'], '.3e')} | {_fmt(s['rms_c1'], '.3e')} "
            f"| {_fmt(s['rms_soliton'], '.3e')} ({s['soliton_law']}) "
            f"| {_fmt(s['mean_abs_c1_minus_c2_over_c0'], '.3e')} | {_fmt(s['shape_fit']['rms_over_A'], '.3f')} "
            f"| {_fmt(s['particle_steps'], '.3g')} | {_fmt(s['wall_time_s'], '.4g')} | {_devices(s)} "
            f"| {s.get('commit') or '-'} |")
    lines += [""] + [f"- **{s['name']}**: {s['message']}" for s in summaries if s["message"]]
    lines += [f"- **{s['name']}**: from `{s['summary_file']}` (an earlier analysis), "
              + ("its speeds re-measured from its peak track" if s.get("track") else "as it was measured")
              for s in summaries if s.get("summary_file")]
    lines += acceptance.markdown_lines(summaries)
    lines += _per_sample_lines(summaries)
    lines += _shape_lines(summaries)
    lines += ["", "## Figures", "", f"![Fig. 4]({study['fig4']})", "", f"![Fig. 5]({study['fig5']})", "",
              f"![crest amplitude]({study['amplitude']})", ""]
    for s in summaries:
        f = s["figures"]
        if f is None:
            src, drawn = s["summary_file"], s.get("figures_from") or s["summary_file"]
            where = "there" if drawn == src else f"beside `{drawn}`"
            lines += [f"### {s['name']}", "", f"From the earlier analysis `{src}`: its Fig. 6, Fig. 7 "
                      f"and gauge plots are drawn {where}.", ""] + _gauge_lines(s)
            continue
        lines += [f"### {s['name']}", "", f"![Fig. 6]({f['fig6']})", "", f"![Fig. 7]({f['fig7']})", "",
                  f"![gauge]({f['gauge']})", ""] + _gauge_lines(s)
        lines += [f"![the case's gauges]({f['gauges']})", ""] if f.get("gauges") else []
    return "\n".join(lines)
