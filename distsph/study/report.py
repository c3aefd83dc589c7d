"""A study's outputs: the Pareto front, study.csv, study.md and pareto.png."""

from __future__ import annotations

import csv
import logging
from pathlib import Path

import numpy as np

from .spec import COST_COLUMNS, METRICS, StudySpec

log = logging.getLogger(__name__)


def pareto_front(costs, errors) -> list[int]:
    """Indices of the points that no other point dominates (lower is better in both)."""
    pts = list(zip(costs, errors))
    return [i for i, (c, e) in enumerate(pts)
            if not any(c2 <= c and e2 <= e and (c2 < c or e2 < e) for c2, e2 in pts)]


def _pareto_inputs(spec: StudySpec, rows: list[dict]) -> list[tuple[int, float, float]]:
    """(row index, cost, |error|) of the finished rows with a finite |error| (0 included: a mass_drift of
    exactly 0 is the best there is, not a point to drop) and a finite cost > 0 (the cost axis is logarithmic)."""
    out = []
    for i, row in enumerate(rows):
        cost, err = row[COST_COLUMNS[spec.cost]], abs(row[spec.error])
        if row["status"] == "ok" and np.isfinite(cost) and np.isfinite(err) and cost > 0:
            out.append((i, float(cost), float(err)))
    return out


def write_outputs(spec: StudySpec, rows: list[dict]) -> dict:
    """Mark the Pareto front, write study.csv, study.md and pareto.png; return rows, table, front."""
    placed = _pareto_inputs(spec, rows)
    front = [placed[j][0] for j in pareto_front([c for _, c, _ in placed], [e for _, _, e in placed])]
    for i, row in enumerate(rows):
        row["pareto"] = i in front
    write_csv(spec.out / "study.csv", rows)
    table = markdown_table(spec, rows)
    (spec.out / "study.md").write_text(study_markdown(spec, rows, table))
    plot_pareto(spec, rows, placed, front, spec.out / "pareto.png")
    log.info("wrote %s, %s and %s", spec.out / "study.csv", spec.out / "study.md", spec.out / "pareto.png")
    return {"rows": rows, "table": table, "front": [rows[i]["point"] for i in front]}


def write_csv(path: Path, rows: list[dict]) -> None:
    """One row per point; floats written exactly (repr), NaN as ``nan``."""
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _short_names(keys: list[str]) -> dict:
    """Axis key -> column title: its last part unless two axes share it."""
    last = [k.rsplit(".", 1)[-1] for k in keys]
    return {k: (s if last.count(s) == 1 else k) for k, s in zip(keys, last)}


def _fmt(value, spec: str = ".3g") -> str:
    if isinstance(value, str):
        return value or "-"
    return "-" if value is None or not np.isfinite(value) else format(value, spec)


def _metric_format(value) -> str:
    """A count (n_speeds) as a whole number, a measured error to 4 significant digits (n_speeds 7 read 7.000e+00)."""
    return "d" if isinstance(value, (int, np.integer)) and not isinstance(value, bool) else ".3e"


def markdown_table(spec: StudySpec, rows: list[dict]) -> str:
    """The study as a Markdown table, one row per point; * marks the Pareto front."""
    names = _short_names(list(spec.axes))
    metrics = METRICS[spec.metric]
    head = (["point"] + list(names.values()) + ["status", "particles", "particle-steps", "run wall [s]",
                                                 "p-steps/s", "peak mem [MiB]"] + list(metrics) + ["Pareto"])
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for r in rows:
        cells = ([str(r["point"])] + [str(r[k]) for k in names] + [r["status"], _fmt(r["n_particles"], ".0f"),
                 _fmt(r["particle_steps"]), _fmt(r["run_wall_s"], ".3g"), _fmt(r["psteps_per_s"]),
                 _fmt(r["peak_mem_mib"], ".0f")] + [_fmt(r[m], _metric_format(r[m])) for m in metrics]
                 + ["*" if r["pareto"] else ""])
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def study_markdown(spec: StudySpec, rows: list[dict], table: str) -> str:
    """study.md: what was varied, the table, failure messages and the Pareto plot."""
    lines = [f"# Study {spec.name}", "",
             f"Case `{spec.case}`, {spec.ranks} rank(s), device {spec.device}, mode {spec.mode}, "
             f"metric {spec.metric}; Pareto front (*) of |{spec.error}| against {COST_COLUMNS[spec.cost]}.",
             "Common overrides: " + (", ".join(f"`{s}`" for s in spec.common) or "none") + ".", "", table, ""]
    lines += [f"- point {r['point']}: {r['message']}" for r in rows if r["message"]]
    lines += ["", "![Pareto front](pareto.png)", ""]
    return "\n".join(lines)


def _label(spec: StudySpec, row: dict) -> str:
    """"3: cfl=0.2, precision=float32": the point and its value of each axis that varies (short names)."""
    varied = [k for k, v in spec.axes.items() if len(v) > 1]
    names = _short_names(varied)
    values = ", ".join(f"{names[k]}={row[k]}" for k in varied)
    return f"{row['point']}: {values}" if values else str(row["point"])


def _drawn(placed) -> tuple[dict, float | None]:
    """({row index: (cost, y)}, floor) of the placed points on the plot: an |error| of exactly 0, which a log axis
    cannot show, is drawn at the floor, a tenth of the smallest |error| above 0 (floor None: no error is 0, or
    every one is, and the error axis is then linear)."""
    positive = [e for _, _, e in placed if e > 0]
    if not positive or len(positive) == len(placed):
        return {i: (c, e) for i, c, e in placed}, None
    floor = min(positive) / 10
    return {i: (c, e if e > 0 else floor) for i, c, e in placed}, floor


def plot_pareto(spec: StudySpec, rows: list[dict], placed, front: list[int], path: Path) -> None:
    """Error against cost on log axes (an error of 0 at the axis' floor, marked; all 0: a linear error axis);
    the front joined, marked and labelled with its settings (the other points with their number)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.5, 4.5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    xy, floor = _drawn(placed)
    if xy:
        ax.plot([c for c, _ in xy.values()], [e for _, e in xy.values()], "o", color="0.6", label="points")
        line = sorted((xy[i] for i in front))
        ax.plot(*zip(*line), "s-", color="C3", label="Pareto front")
        if floor is not None:
            zero = [xy[i] for i, _, e in placed if e == 0]
            ax.plot(*zip(*zero), "v", color="C0", label=f"|{spec.error}| = 0, drawn at {floor:.2g}")
        _annotate(ax, spec, rows, xy, front)
        ax.set_xscale("log")
        ax.set_yscale("log" if any(e > 0 for _, e in xy.values()) else "linear")
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no finished point with a finite error", ha="center", transform=ax.transAxes)
    unit = " [s]" if spec.cost == "wall_time" else ""
    ax.set(xlabel=f"{COST_COLUMNS[spec.cost]}{unit}", ylabel=f"|{spec.error}|", title=f"study {spec.name}")
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def _annotate(ax, spec: StudySpec, rows: list[dict], xy: dict, front: list[int]) -> None:
    """Label each point, to the left of it in the right third of the cost range (a label to the right of the
    costliest point ran off the figure)."""
    logs = {i: np.log10(c) for i, (c, _) in xy.items()}
    lo, hi = min(logs.values()), max(logs.values())
    for i in xy:
        on, left = i in front, hi > lo and logs[i] > lo + (hi - lo) * 2 / 3
        ax.annotate(_label(spec, rows[i]) if on else str(rows[i]["point"]), xy[i], textcoords="offset points",
                    xytext=(-5 if left else 5, 4), ha="right" if left else "left", fontsize=7,
                    color="k" if on else "0.5")
