"""The column's back-wall gap against the wave far from the wall (section 24 of ../README.md).

    python docs/results/wide_kernel/wall_gap/compare_gaps.py [--at T] BASE_RUN RUN [RUN ...]

Each RUN is a run directory (run.h5 with its config) on the same lattice as BASE_RUN, the wall x = L and
the column's block end moved by a fraction of dx; positions are absolute (the particles start where
BASE_RUN's do). Printed per run: the gap (geometry.x_wall_gaps); the surface's difference from BASE_RUN
[mm], largest over the record within 1 m of the wall and beyond it, and its RMS over x < L - 1 m at t = T
(default 6.6 s); the leading crest's x at T against BASE_RUN's. Where the record reaches past the paper's
stretch, also the analysis' sigma_II, mean A/H and per-sample (c - c2)/c2 (report.measure_run, the
defaults of distsph analyze).
"""
import argparse

import numpy as np

from distsph.analysis import report, wave
from distsph.config import config_from_dict
from distsph.geometry import x_wall_gaps


def measured(run_dir):
    """The run, its analysis (None where the record ends before the stretch does) and its x_max gap [dx]."""
    run = report.load_run(run_dir)
    gap = [g for _, name, _, g in x_wall_gaps(config_from_dict(run["config"])) if name == "x_max"][0]
    try:
        m = report.measure_run(run)
    except ValueError:
        m = None
    return run, m, gap


def crest_x(run, t):
    """The leading crest's x [m] at the sample nearest t (the analysis' peak track on the record)."""
    p = report.run_parameters(run)
    level = wave.still_level(run["x"], run["height"][0], length=p["length"], column_width=p["column_width"])
    k = int(np.argmin(np.abs(run["time"] - t)))
    x_p, _ = wave.track_peak(run["x"], run["height"][: k + 1] - level, refine=report.PEAK_DEFAULT,
                            follow=report.FOLLOW_DEFAULT)
    return x_p[k]


def speed_cells(m) -> str:
    if m is None or m["speeds"].c.size == 0:
        return "| | | "
    s, p = m["speeds"], m["params"]
    dev = wave.deviation_from_c2(s.c, s.A, p["depth"], m["c0"]) * 100.0
    return (f"| {wave.sigma_II(s.c, s.A, p['depth'], m['c0']):.5f} | {np.mean(s.A) / p['depth']:.4f} "
            f"| {', '.join(f'{v:+.2f}' for v in dev)} ")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--at", type=float, default=6.6, help="the time of the crest and RMS comparison [s]")
    ap.add_argument("runs", nargs="+")
    a = ap.parse_args(argv)
    base_run, _, _ = measured(a.runs[0])
    L = report.run_parameters(base_run)["length"]
    near, far = base_run["x"] > L - 1.0, base_run["x"] < L - 1.0
    x_b = crest_x(base_run, a.at)
    print(f"| run | L [m] | gap [dx] | surface - base: max within 1 m of the wall, max beyond, RMS beyond at {a.at} s"
          f" [mm] | crest x - base at {a.at} s [mm] | sigma_II | mean A/H | (c - c2)/c2 per sample [%] |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for path in a.runs:
        run, m, gap = measured(path)
        n = min(run["height"].shape[0], base_run["height"].shape[0])
        d = (run["height"][:n] - base_run["height"][:n]) * 1e3
        k = int(np.argmin(np.abs(run["time"][:n] - a.at)))
        rms = float(np.sqrt(np.mean(d[k, far] ** 2)))
        print(f"| {run['name']} | {report.run_parameters(run)['length']:.5f} | {gap:.2f} "
              f"| {np.abs(d[:, near]).max():.2f}, {np.abs(d[:, far]).max():.2f}, {rms:.3f} "
              f"| {(crest_x(run, a.at) - x_b) * 1e3:+.1f} {speed_cells(m)}|")


if __name__ == "__main__":
    main()
