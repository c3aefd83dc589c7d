"""Tests of distsph.analysis: theory, peak tracking, wave speed, sigma_II, reports.

The synthetic records mimic the paper's case e (delta = 5 mm, dx = 1.9555 mm,
H = 0.103 m, L = 10.13 m, t_s = 0.033 s) with A/H decaying from 0.44 to 0.30.
"""

from __future__ import annotations

import json
import logging
import re
from pathlib import Path

import numpy as np
import pytest

from distsph.analysis import (acceptance, fields, figures, markdown, messages, report, settling, summaries, synthetic,
                              wave)
from distsph.schema import ConfigError

H, L, DELTA, DX, T_S, G = 0.103, 10.13, 0.005, 0.0019555, 0.033, 9.81
C0 = np.sqrt(G * H)
WINDOW = (L - 9.0, L - 4.0)


@pytest.fixture(scope="module")
def record_c2():
    return synthetic.soliton_record(amplitude=0.045, amplitude_end=0.031, speed="c2")


@pytest.fixture(scope="module")
def record_c1():
    return synthetic.soliton_record(amplitude=0.045, amplitude_end=0.031, speed="c1")


def _speeds(rec, resample="filter", refine=True):
    eta = rec["height"] - rec["level"]
    x_p, A = wave.track_peak(rec["x"], eta, refine=refine)
    return wave.wave_speed(rec["time"], x_p, A, t_s=T_S, resample=resample, x_range=WINDOW)


# --------------------------------------------------------------------------- theory


def test_theory_speeds():
    assert wave.c0(G, H) == pytest.approx(1.0052015, rel=1e-7)
    assert wave.c1(0.4, 2.0) == pytest.approx(2.0 * 1.2)
    assert wave.c2(0.4, 2.0) == pytest.approx(2.0 * (1.2 - 0.024))
    a = np.linspace(0.01, 0.6, 7)
    np.testing.assert_allclose(wave.c1(a, C0) - wave.c2(a, C0), C0 * 3 * a**2 / 20, rtol=1e-9)


def test_kdv_profile_shape():
    A, x_p = 0.04, 3.0
    k = np.sqrt(3 * A / (4 * H**3))
    half = np.arccosh(np.sqrt(2.0)) / k
    assert wave.kdv_profile(x_p, A, x_p, H) == pytest.approx(A, rel=1e-14)
    np.testing.assert_allclose(wave.kdv_profile(np.array([x_p - half, x_p + half]), A, x_p, H), A / 2, rtol=1e-12)
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        assert wave.kdv_profile(1e4, A, x_p, H) == 0.0


def test_kdv_profile_travels_at_c1_under_kdv():
    """A sech^2(k (x - c1 t)) with k of eq. 4 solves the KdV equation (paper eq. 2) exactly."""
    A = 0.02
    x = np.linspace(-1.5, 1.5, 6001)
    h = x[1] - x[0]
    eta = wave.kdv_profile(x, A, 0.0, H)
    d1 = np.gradient(eta, h)
    d3 = np.gradient(np.gradient(d1, h), h)
    eta_t = -wave.c1(A / H, C0) * d1
    residual = (eta_t + C0 * (d1 + H**2 / 6 * d3 + 1.5 * eta / H * d1))[5:-5]
    assert np.max(np.abs(residual)) < 1e-4 * np.max(np.abs(eta_t))


# --------------------------------------------------------------------------- peak tracking


def test_track_peak_parabola_nan_and_plain():
    x = 0.005 * (np.arange(40) + 0.5)
    vertex = x[17] + 0.3 * 0.005
    eta = np.vstack([0.03 - 50.0 * (x - vertex) ** 2, np.full(40, np.nan)])
    eta[0, 30] = np.nan
    x_p, A = wave.track_peak(x, eta)
    assert x_p[0] == pytest.approx(vertex, abs=1e-12)
    assert A[0] == pytest.approx(np.nanmax(eta[0]))
    assert np.isnan(x_p[1]) and np.isnan(A[1])
    plain, _ = wave.track_peak(x, eta, refine=False)
    assert plain[0] == x[17]
    with pytest.raises(ValueError):
        wave.track_peak(x, eta, refine="spline")


def test_track_peak_on_sampled_soliton(record_c2):
    truth = record_c2["true"]["x_p"]
    inside = (truth > WINDOW[0]) & (truth < WINDOW[1])
    eta = record_c2["height"] - record_c2["level"]
    err = {r: (wave.track_peak(record_c2["x"], eta, refine=r)[0] - truth)[inside] for r in (False, True)}
    assert np.max(np.abs(err[False])) <= DELTA / 2 + DX
    assert np.sqrt(np.mean(err[True] ** 2)) < 0.4 * np.sqrt(np.mean(err[False] ** 2))
    A = wave.track_peak(record_c2["x"], eta)[1][inside]
    np.testing.assert_allclose(A, record_c2["true"]["A"][inside], rtol=1e-4)


def test_track_peak_cellmax_is_exact_for_continuous_cell_maxima():
    rec = synthetic.soliton_record(amplitude=0.04, speed="c2", dx=4e-5, duration=2.0, length=3.0,
                                   x_start=2.8)
    eta = rec["height"] - rec["level"]
    inside = slice(5, 55)
    err = {r: (wave.track_peak(rec["x"], eta, refine=r)[0] - rec["true"]["x_p"])[inside]
           for r in (True, "cellmax")}
    assert np.max(np.abs(err["cellmax"])) < 2e-5
    assert np.max(np.abs(err[True])) > 5 * np.max(np.abs(err["cellmax"]))


def test_crest_fit_beats_three_cell_parabola_on_noisy_surface(record_c2):
    """Particle noise (0.4 mm, about dx/5) on a broad crest: the crest fit averages it out."""
    truth = record_c2["true"]["x_p"]
    inside = (truth > WINDOW[0]) & (truth < WINDOW[1])
    rng = np.random.default_rng(7)
    eta = record_c2["height"] - record_c2["level"] + rng.normal(0.0, 4e-4, record_c2["height"].shape)
    rms = {r: np.sqrt(np.mean((wave.track_peak(record_c2["x"], eta, refine=r)[0] - truth)[inside] ** 2))
           for r in ("parabola", "crest")}
    assert rms["crest"] < 0.25 * rms["parabola"], rms
    assert rms["crest"] < DELTA, rms


def test_follow_keeps_the_leading_crest():
    """A higher hump behind the wave (the collapsing column) takes the global max, not the followed one."""
    rec = synthetic.soliton_record(amplitude=0.03, speed="c2", duration=3.0)
    eta = rec["height"] - rec["level"]
    x = rec["x"]
    late = rec["time"] > 1.0
    eta[late] += 0.05 * np.exp(-(((x - 9.9) / 0.05) ** 2))  # appears 1 s in, far behind the crest
    free = wave.track_peak(x, eta, refine="crest")[0]
    kept = wave.track_peak(x, eta, refine="crest", follow=0.25)[0]
    assert np.all(np.abs(free[late] - 9.9) < 0.05)  # the global maximum jumps back to the hump
    assert np.max(np.abs(kept - rec["true"]["x_p"])) < DELTA


def test_wave_speed_with_crest_tracking_recovers_c2(record_c2):
    s = _speeds(record_c2, refine="crest")
    c2 = wave.c2(s.A / H, C0)
    assert np.max(np.abs(s.c / c2 - 1)) < 2e-3
    assert wave.sigma_II(s.c, s.A, H, C0) < 1e-3


# --------------------------------------------------------------------------- wave speed and sigma_II


@pytest.mark.parametrize("resample", ["filter", "fine"])
def test_wave_speed_recovers_c2(record_c2, resample):
    s = _speeds(record_c2, resample)
    assert s.resample == resample
    assert s.t.size >= (5 if resample == "filter" else 100)
    c_true = np.interp(s.t, record_c2["time"], record_c2["true"]["c"])
    assert np.max(np.abs(s.c / c_true - 1.0)) < 2e-3
    assert np.all((s.x >= WINDOW[0]) & (s.x <= WINDOW[1]))
    assert wave.sigma_II(s.c, s.A, H, C0) < 2e-3
    assert np.max(np.abs(wave.deviation_from_c2(s.c, s.A, H, C0))) < 2e-3
    assert 0.25 < np.min(s.A / H) and np.max(s.A / H) < 0.45


def test_a_soliton_decaying_as_fast_as_the_paper_scheme_s_at_5_mm_stays_on_c2():
    """docs/results/h100_5mm: d05h24's crest falls from A/H 0.42 to 0.29 in 4 s and its speed
    drifts to 1.1 % above c2; a c2 soliton decaying that fast comes back on c2 to 0.2 %."""
    rec = synthetic.soliton_record(amplitude=0.0555, amplitude_end=0.0195, speed="c2")
    s = _speeds(rec, refine="crest")
    assert np.ptp(s.A / H) > 0.1  # it decays through the window
    assert np.max(np.abs(wave.deviation_from_c2(s.c, s.A, H, C0))) < 2e-3
    assert wave.sigma_II(s.c, s.A, H, C0) < 1e-3


def test_wave_speed_filter_grid(record_c2):
    s = _speeds(record_c2, "filter")
    steps = s.t / (20 * T_S)
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    np.testing.assert_allclose(np.diff(s.t), 20 * T_S, rtol=1e-9)


def test_sigma_II_of_a_c1_wave_is_the_c1_c2_offset(record_c1):
    s = _speeds(record_c1)
    offset = np.mean(np.abs(wave.c1(s.A / H, C0) - wave.c2(s.A / H, C0))) / C0
    assert offset > 0.01
    assert wave.sigma_II(s.c, s.A, H, C0) == pytest.approx(offset, rel=0.10)
    assert wave.rms_c1(s.c, s.A, H, C0) < 2e-3
    c1, c2 = wave.c1(s.A / H, C0), wave.c2(s.A / H, C0)
    np.testing.assert_allclose(wave.deviation_from_c2(s.c, s.A, H, C0), (c1 - c2) / c2, atol=2e-3)
    assert np.all(wave.deviation_from_c2(s.c, s.A, H, C0) > 0.005)


def test_wave_speed_short_record_and_bad_options():
    t = T_S * np.arange(15)
    s = wave.wave_speed(t, 9.0 - t, np.full(15, 0.04), t_s=T_S)
    assert s.t.size == 0 and s.c.size == 0
    assert np.isnan(wave.sigma_II(s.c, s.A, H, C0))
    with pytest.raises(ValueError):
        wave.wave_speed(t, 9.0 - t, np.full(15, 0.04), t_s=T_S, resample="spline")


def test_wave_speed_nan_samples_are_dropped():
    t = T_S * np.arange(200)
    x_p = 9.0 - 1.2 * t
    x_p[100] = np.nan
    s = wave.wave_speed(t, x_p, np.full(200, 0.04), t_s=T_S, resample="fine")
    # 181 smoothed samples, 20 of them touch the NaN; a central difference needs
    # both neighbours: 179 - 22 speeds remain.
    assert np.all(np.isfinite(s.c)) and s.t.size == 157
    np.testing.assert_allclose(s.c, 1.2, rtol=1e-9)


# --------------------------------------------------------------------------- still level, shape, synthetic


def test_still_level_ignores_the_column_and_empty_cells(record_c2):
    x, h = record_c2["x"], record_c2["height"][0].copy()
    h[x > L - 0.13] = 0.17 + DX / 2
    h[::7] = np.nan
    level = wave.still_level(x, h, length=L)
    assert level == pytest.approx(H + DX / 2, abs=1e-12)
    with pytest.raises(ValueError):
        wave.still_level(x, np.full_like(h, np.nan), length=L)
    short = np.arange(0.01, 0.4, 0.02)  # a 0.4 m still tank: 0.25 m from each end left no cell
    flat = np.where(short < 0.3, 0.11, np.nan)  # its cells past x = 0.3 m empty
    assert wave.still_level(short, flat, length=0.4) == 0.11  # cells in [0.05, 0.22] m (margin L/8)
    with pytest.raises(ValueError, match=r"no finite surface cell in \[0.25, 0.02\] m"):
        wave.still_level(short, flat, length=0.4, margin=0.25)


def test_a_run_without_surface_samples_is_a_clear_error(tmp_path):
    """analyze of a run made with output.sample_interval = 0 (cases/still_water.toml): exit 2 naming the
    setting, not a ValueError traceback; a run that stopped before its first sample says that."""
    import h5py

    from distsph import cli

    for interval, said in ((0.0, r"its config.toml sets output.sample_interval = 0, sampling off: run the case "
                                 r"with output.sample_interval > 0"),
                           (0.033, r"the run stopped before its first sample")):
        run = tmp_path / f"unsampled_{interval}"
        run.mkdir()
        (run / "config.toml").write_text(f"[output]\nsample_interval = {interval}\n")
        with h5py.File(run / "run.h5", "w") as f:
            f.create_group("meta")
            if interval:
                s = f.create_group("surface")
                s["x"], s["time"], s["height"] = np.arange(3.0), np.zeros(0), np.zeros((0, 3))
        with pytest.raises(ConfigError, match=r"run\.h5: no (/surface group|surface samples to analyse) \(" + said):
            report.load_run(run)
        assert cli.main(["analyze", str(run), "--out", str(tmp_path / "out")]) == 2


def test_a_run_with_no_still_level_is_a_clear_error(tmp_path):
    """analyze of a record whose first sample has no surface away from the walls and the column: exit 2 naming
    the run, the tank and the column, not a traceback."""
    from distsph import cli

    rec = synthetic.soliton_record(amplitude=0.045, amplitude_end=0.031, delta=0.01, dx=0.0039)
    rec["height"][0, :] = np.nan
    _write_run(tmp_path / "dry", rec, meta=True)
    with pytest.raises(ConfigError, match=r"analyze dry: no still level to measure the wave from \(still_level: "
                       r"no finite surface cell in .*; tank L = 10.13 m, the column from x = 10 m: "):
        report.analyze_runs(tmp_path / "dry", tmp_path / "out")
    assert cli.main(["analyze", str(tmp_path / "dry"), "--out", str(tmp_path / "out")]) == 2


def test_a_column_at_the_left_hand_end_is_refused_by_name(tmp_path):
    """A dam break from a column at x = 0 (its wave runs towards +x): exit 2 naming the run, the column and the
    mirrored case, not speeds measured the wrong way round."""
    from distsph import cli

    rec = synthetic.soliton_record(amplitude=0.045, amplitude_end=0.031, delta=0.01, dx=0.0039)
    rec["height"] = rec["height"][:, ::-1].copy()  # the same wave, mirrored: from x = 0 towards x = L
    left = '[[fluid]]\nx = [0.0, 10.13]\nz = [0.0, 0.103]\n[[fluid]]\nx = [0.0, 0.13]\nz = [0.0, 0.17]\n'
    _write_run(tmp_path / "left", rec, meta=True, fluid=left)
    with pytest.raises(ConfigError, match=r"analyze left: its dam-break column \(the tallest \[\[fluid\]\] block, "
                       r"x = \[0, 0.13\] m\) stands in the left-hand half of the 10.13 m tank; .* mirror the case"):
        report.analyze_runs(tmp_path / "left", tmp_path / "out")
    assert cli.main(["analyze", str(tmp_path / "left"), "--out", str(tmp_path / "out")]) == 2
    assert not (tmp_path / "out").exists()
    _write_run(tmp_path / "right", synthetic.soliton_record(amplitude=0.045, amplitude_end=0.031, delta=0.01,
                                                            dx=0.0039), meta=True)
    assert report.analyze_runs(tmp_path / "right", tmp_path / "out")[0]["n_speeds"] >= 5  # the right-hand column
    new = json.loads((tmp_path / "out" / "summary_right.json").read_text())
    assert new["column_x_m"] == [10.0, 10.13]
    new["column_x_m"] = [0.0, 0.13]  # a summary that names its column: refused by it
    (tmp_path / "summary_left.json").write_text(json.dumps(new))
    with pytest.raises(ConfigError, match=r"analyze right: its dam-break column .* x = \[0, 0.13\] m\) stands in"):
        report.analyze_runs(tmp_path / "summary_left.json", tmp_path / "out2")
    del new["column_x_m"]  # one written before the check: its track, mirrored, runs towards +x
    new["track"]["x_p_m"] = [None if x is None else L - x for x in new["track"]["x_p_m"]]
    (tmp_path / "summary_mirrored.json").write_text(json.dumps(new))
    with pytest.raises(ConfigError, match=r"analyze right: its summary's crest runs towards \+x \(x = .* m at t = "
                       r".* s to .* m at t = .* s\); analyze measures a wave that runs towards x = 0"):
        report.analyze_runs(tmp_path / "summary_mirrored.json", tmp_path / "out2")


def test_shape_fit_matches_kdv_and_detects_a_wrong_shape():
    rec = synthetic.soliton_record(amplitude=0.04, speed="c2", duration=7.0)
    eta = rec["height"] - rec["level"]
    fit = wave.shape_fit(rec["time"], rec["x"], eta, H)
    j = int(np.argmin(np.abs(rec["time"] - 6.6)))
    assert fit.t == pytest.approx(6.6, abs=T_S / 2)
    assert fit.x_p == pytest.approx(rec["true"]["x_p"][j], abs=DELTA / 4)
    assert fit.A == pytest.approx(0.04, rel=1e-4)
    assert fit.rms_over_A < 0.01 and fit.n_cells > 10
    half = np.arccosh(np.sqrt(2.0)) / fit.k
    assert fit.front == pytest.approx((fit.x_p - half, fit.x_p), abs=1e-12)
    assert fit.n_cells == pytest.approx(half / DELTA, abs=1.01)
    wide = synthetic.soliton_record(amplitude=0.04, speed="c2", duration=7.0, depth=1.3 * H)
    wrong = wave.shape_fit(wide["time"], wide["x"], wide["height"] - wide["level"], H)
    assert wrong.rms_over_A > 5 * fit.rms_over_A


def test_the_trailing_depression_is_the_first_dip_behind_the_crest_deeper_than_five_percent_of_A():
    """KdV alone has none; a 5 mm trough 2 m behind the crest is found (x, depth, span), a shallower ripple nearer
    the crest (under 5 % of A) and a dip ahead of it are not; a cell without surface splits a trough."""
    x = np.arange(0.0, 8.0, 0.005)
    A, x_p = 0.025, 2.8
    kdv = wave.kdv_profile(x, A, x_p, H)
    assert wave.trailing_depression(x, kdv, x_p, A) is None
    row = (kdv - 0.005 * np.exp(-((x - x_p - 2.0) / 0.3) ** 2) - 0.0005 * np.exp(-((x - x_p - 0.8) / 0.05) ** 2)
           - 0.01 * np.exp(-((x - 1.0) / 0.1) ** 2))
    ripple = wave.trailing_depression(x, row, x_p, A, floor=0.01)
    assert ripple.behind == pytest.approx(0.8, abs=0.01) and -0.05 * A < ripple.depth < 0.0
    trough = wave.trailing_depression(x, row, x_p, A)
    assert trough.x == pytest.approx(x_p + 2.0, abs=0.01) and trough.behind == pytest.approx(2.0, abs=0.01)
    assert trough.depth == pytest.approx(-0.005, rel=0.02)
    assert x_p + 1.0 < trough.span[0] < x_p + 2.0 < trough.span[1]
    cut = row.copy()
    cut[np.argmin(np.abs(x - x_p - 2.0))] = np.nan
    assert wave.trailing_depression(x, cut, x_p, A).span[1] < x_p + 2.0
    assert wave.trailing_depression(x, row, x_p, A, floor=0.5) is None  # none deeper than half of A
    assert wave.trailing_depression(x, row, x_p, float("nan")) is None


def test_fig7_marks_the_trailing_depression_and_shows_it():
    x = np.arange(0.0, 8.0, 0.005)
    A, x_p = 0.025, 2.8
    row = wave.kdv_profile(x, A, x_p, H) - 0.005 * np.exp(-((x - x_p - 2.4) / 0.3) ** 2)
    time = np.array([6.6])
    fit = wave.shape_fit(time, x, row[None, :], H)
    m = {"shape": fit, "eta": row[None, :], "params": {"depth": H},
         "depression": wave.trailing_depression(x, row, fit.x_p, fit.A)}
    ax = figures._fig7({"x": x, "time": time, "name": "dip"}, m).axes[0]
    (mark,) = [ln for ln in ax.lines if ln.get_label().startswith("trailing depression (5.0 mm)")]
    assert mark.get_xdata()[0] == pytest.approx(x_p + 2.4, abs=0.01)
    assert ax.get_xlim()[1] > m["depression"].span[1] > x_p + 8.0 / fit.k  # widened to show all of it
    plain = figures._fig7({"x": x, "time": time, "name": "kdv"}, dict(m, depression=None)).axes[0]
    assert not [ln for ln in plain.lines if ln.get_label().startswith("trailing")]
    assert plain.get_xlim()[1] == pytest.approx(fit.x_p + 8.0 / fit.k)
    assert [ln for ln in plain.lines if ln.get_label() == "KdV"]
    at_wall = wave.shape_fit(time, x - 2.7, row[None, :], H)  # the crest 0.1 m from x = 0: its front past the wall
    assert at_wall.reason and np.isfinite(at_wall.k)
    drawn = figures._fig7({"x": x - 2.7, "time": time, "name": "wall"}, dict(m, shape=at_wall, depression=None))
    ax = drawn.axes[0]
    assert not [ln for ln in ax.lines if ln.get_label() == "KdV"] and ax.get_title().endswith("KdV not fitted")


def test_synthetic_record_sampling():
    rec = synthetic.soliton_record(amplitude=0.04, duration=1.0, quantise=True)
    layers = (rec["height"] - rec["level"]) / DX
    np.testing.assert_allclose(layers, np.round(layers), atol=1e-9)
    assert np.max(layers) == pytest.approx(np.floor(0.04 / DX))
    assert rec["level"] == pytest.approx(H + DX / 2)
    assert np.median(rec["height"][0]) == pytest.approx(rec["level"], abs=1e-12)
    assert rec["height"].shape == (rec["time"].size, 2026)
    smooth = synthetic.soliton_record(amplitude=0.04, duration=1.0)
    assert np.nanmax(smooth["height"][0]) - rec["level"] == pytest.approx(0.04, rel=1e-4)


# --------------------------------------------------------------------------- report


COLUMN_RIGHT = '[[fluid]]\nx = [0.0, 10.13]\nz = [0.0, 0.103]\n[[fluid]]\nx = [10.0, 10.13]\nz = [0.0, 0.17]\n'
"""The [[fluid]] blocks of _write_run's config: the solitary cases' column at the right-hand end."""


def _write_run(run_dir: Path, rec: dict, *, meta: bool, t_max: float | None = None, model: str | None = None,
               time_end: float | None = None, fluid: str = COLUMN_RIGHT, gauge_cells: list | None = None):
    import h5py

    keep = slice(None) if t_max is None else rec["time"] <= t_max
    run_dir.mkdir(parents=True)
    with h5py.File(run_dir / "run.h5", "w") as f:
        s = f.create_group("surface")
        s["x"], s["time"], s["height"] = rec["x"], rec["time"][keep], rec["height"][keep]
        for key, value in rec["attrs"].items():
            s.attrs[key] = value
        if meta:
            m = f.create_group("meta")
            m.attrs["config_toml"] = ((f"[time]\nend = {time_end}\n" if time_end else "") +
                                      '[resolution]\ndelta = 0.01\n[physics]\nmach = 0.05\n' + fluid)
            m.attrs["particle_steps"], m.attrs["wall_time_s"] = 1.5e9, 12.5
            m.attrs["n_particles"], m.attrs["devices"] = 12345, "cuda:0"
            m.attrs["cards"], m.attrs["commit"] = "NVIDIA H100 80GB HBM3, then NVIDIA H200", "abc1234"
            if model:
                m.attrs["model"] = model
            cells = gauge_cells if gauge_cells is not None else [int(np.argmin(np.abs(rec["x"] - (L - 4.0))))]
            f["gauges/x"] = rec["x"][cells]
            f["gauges/height"] = rec["height"][keep][:, cells]


def test_the_cases_gauges_are_plotted_and_tabulated(tmp_path):
    """Every gauge of output.gauges: its highest and lowest elevation and their times in the summary and the
    report, all of them in one figure; a dry gauge has no figures; a run without gauges has neither."""
    rec = synthetic.soliton_record(amplitude=0.045, amplitude_end=0.031, delta=0.01, dx=0.0039)
    x = rec["x"]
    cells = [int(np.argmin(np.abs(x - x_g))) for x_g in (7.0, 5.0, 2.0)]
    rec["height"][:, cells[2]] = np.nan  # a gauge that never saw the surface
    _write_run(tmp_path / "g", rec, meta=True, gauge_cells=cells)
    _write_run(tmp_path / "none", rec, meta=True, gauge_cells=[])
    out = tmp_path / "out"
    by_name = {s["name"]: s for s in report.analyze_runs([tmp_path / "g", tmp_path / "none"], out)}
    rows, true = by_name["g"]["gauges"], rec["true"]
    assert [r["x_m"] for r in rows] == pytest.approx(x[cells].tolist())
    for r, i in zip(rows[:2], cells[:2]):
        k = int(np.argmin(np.abs(true["x_p"] - x[i])))  # the sample at which the crest passes the gauge
        assert r["t_max_s"] == pytest.approx(rec["time"][k], abs=2 * T_S)
        assert r["eta_max_m"] == pytest.approx(true["A"][k], rel=0.02)
        assert -0.1 * true["A"][k] < r["eta_min_m"] < 0.01 * true["A"][k]  # the still water ahead of the wave
    assert rows[2] == {"x_m": pytest.approx(x[cells[2]]), "eta_max_m": None, "t_max_s": None, "eta_min_m": None,
                       "t_min_s": None}
    assert by_name["none"]["gauges"] == []
    assert (out / "gauges_g.png").stat().st_size > 0 and not (out / "gauges_none.png").exists()
    text = (out / "report.md").read_text()
    first = rows[0]
    assert (f"| {first['x_m']:.3f} | {1e3 * first['eta_max_m']:.2f} | {first['t_max_s']:.3f} "
            f"| {1e3 * first['eta_min_m']:.2f} | {first['t_min_s']:.3f} |") in text
    assert f"| {rows[2]['x_m']:.3f} | - | - | - | - |" in text and "![the case's gauges](gauges_g.png)" in text
    assert text.count("The case's gauges (elevation") == 1


def test_analyze_runs_writes_figures_json_and_report(tmp_path):
    rec = synthetic.soliton_record(amplitude=0.045, amplitude_end=0.031, delta=0.01, dx=0.0039)
    _write_run(tmp_path / "full", rec, meta=True)
    _write_run(tmp_path / "short", rec, meta=False, t_max=1.0)
    summaries = report.analyze_runs([tmp_path / "full", tmp_path / "short"])
    out = tmp_path / "analysis"
    names = ["fig4_speed_amplitude.png", "fig5_sigma_delta.png", "amplitude_time.png", "report.md"] + [
        f"{kind}_{run}.png" for kind in ("fig6", "fig7", "gauge") for run in ("full", "short")]
    for name in names:
        assert (out / name).stat().st_size > 0, name
    full = json.loads((out / "summary_full.json").read_text())
    assert full["n_speeds"] >= 5 and full["resample"] == "filter"
    assert full["sigma_II"] < 5e-3 and full["particle_steps"] == 1.5e9 and full["devices"] == "cuda:0"
    assert full["column_height"] == pytest.approx(0.17)
    assert full["column_filled"] is None  # the record's config is a fragment: no lattice to fill
    assert full["still_level_m"] == pytest.approx(H + 0.0039 / 2, abs=1e-9)
    assert full["depth_used_m"] == H and full["depth_source"] == "depth_filled"
    devs = np.array(full["speeds"]["c_minus_c2_over_c2"])
    assert devs.size == full["n_speeds"] and np.max(np.abs(devs)) < 5e-3
    c0 = full["c0_m_s"]
    c2k = wave.c2(np.array(full["speeds"]["A_m"]) / H, c0)
    assert np.sqrt(np.mean((devs * c2k) ** 2)) / c0 == pytest.approx(full["sigma_II"], rel=1e-9)
    short = json.loads((out / "summary_short.json").read_text())
    assert short["n_speeds"] == 0 and short["sigma_II"] is None and "no wave speed" in short["message"]
    text = (out / "report.md").read_text()
    assert "| full |" in text and "no wave speed" in text and "fig7_full.png" in text
    assert full["cards"] == "NVIDIA H100 80GB HBM3, then NVIDIA H200" and full["commit"] == "abc1234"
    assert "| cuda:0 (NVIDIA H100 80GB HBM3, NVIDIA H200) | abc1234 |" in text
    assert short["cards"] is None and short["commit"] is None
    assert "(c - c2)/c2 [%]" in text and "- **full**: t = " in text and "- **short**: t =" not in text
    assert "speeds from peaks inside 9 to 4 m from x = L" in text and "amplitude_time.png" in text
    assert [s["name"] for s in summaries] == ["full", "short"]
    assert full["trailing_depression"] is None  # a KdV soliton trails none
    assert f"- **full** at t = {full['shape_fit']['t']:.2f} s: crest at x = " in text
    assert "no trailing depression in the sample" in text


def test_an_earlier_summary_joins_the_cross_run_figures(tmp_path):
    rec = synthetic.soliton_record(amplitude=0.045, amplitude_end=0.031, delta=0.01, dx=0.0039)
    _write_run(tmp_path / "old", rec, meta=True)
    (old,) = report.analyze_runs(tmp_path / "old", tmp_path / "first")
    assert len(old["track"]["t_s"]) == rec["time"].size and old["scheme"] == {"physics.mach": 0.05}
    slow = synthetic.soliton_record(amplitude=0.045, amplitude_end=0.031, delta=0.01, dx=0.0039, speed="c1")
    _write_run(tmp_path / "new", slow, meta=True)
    summary_file = tmp_path / "first" / "summary_old.json"
    both = report.analyze_runs([tmp_path / "new", summary_file], tmp_path / "second")
    assert [s["name"] for s in both] == ["new", "old"]
    assert both[1]["sigma_II"] == pytest.approx(old["sigma_II"], rel=1e-12) and both[1]["figures"] is None
    assert both[0]["sigma_II"] > 3 * old["sigma_II"]  # the c1 record, measured anew
    out = tmp_path / "second"
    assert json.loads((out / "summary_old.json").read_text())["summary_file"] == str(summary_file)
    for name in ("fig4_speed_amplitude.png", "fig5_sigma_delta.png", "amplitude_time.png", "fig7_new.png"):
        assert (out / name).stat().st_size > 0, name
    text = (out / "report.md").read_text()
    assert "| old |" in text and "| new |" in text and "- **old**: t = " in text
    assert f"from `{summary_file}` (an earlier analysis), its speeds re-measured" in text
    assert "fig7_old.png" not in text
    # analysed into the folder it came from, the earlier summary is kept as written, figure links and all
    written = summary_file.read_bytes()
    report.analyze_runs([tmp_path / "new", summary_file], tmp_path / "first")
    assert summary_file.read_bytes() == written and json.loads(written)["figures"] is not None
    # another stretch re-measures the track; a summary without one is taken as it was measured
    (near,) = report.analyze_runs([summary_file], tmp_path / "third", stretch=(6.0, 4.0))
    assert 0 < near["n_speeds"] < old["n_speeds"] and near["x_range_m"] == pytest.approx([4.13, 6.13])
    # that re-written copy holds no figures: an analysis of it points to where they were drawn
    report.analyze_runs([tmp_path / "third" / "summary_old.json"], tmp_path / "third_again")
    assert (f"its Fig. 6, Fig. 7 and gauge plots are drawn beside `{summary_file}`"
            in (tmp_path / "third_again" / "report.md").read_text())
    bare = dict(old)
    del bare["track"], bare["trailing_depression"]  # as a summary written before either was kept
    (tmp_path / "bare.json").write_text(json.dumps(bare))
    (kept,) = report.analyze_runs([tmp_path / "bare.json"], tmp_path / "fourth", stretch=(6.0, 4.0))
    assert kept["n_speeds"] == old["n_speeds"] and not (tmp_path / "fourth" / "summary_old.json").exists()
    assert "as it was measured" in (tmp_path / "fourth" / "report.md").read_text()
    assert "trailing depression not in this summary" in (tmp_path / "fourth" / "report.md").read_text()
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"name": "x", "sigma_II": 0.1}))
    with pytest.raises(ValueError, match="bad.json: not a distsph analysis summary .no delta, column_height"):
        report.analyze_runs([tmp_path / "new", bad], tmp_path / "fifth")


def test_analyze_prints_its_figures_to_four_digits(tmp_path, capsys):
    """The line analyze prints per run rounds sigma_II and the RMS against c1 (the summary keeps every digit)."""
    from distsph import cli

    _write_run(tmp_path / "run", synthetic.soliton_record(amplitude=0.045, amplitude_end=0.031, delta=0.01,
                                                          dx=0.0039), meta=True)
    assert cli.main(["analyze", str(tmp_path / "run"), "--out", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    s = json.loads((tmp_path / "a" / "summary_run.json").read_text())
    assert f"run: sigma_II = {s['sigma_II']:.4g}, rms vs c1 = {s['rms_c1']:.4g}, speeds = {s['n_speeds']}\n" in out
    assert s["n_speeds"] >= 5 and repr(s["sigma_II"]) not in out and repr(s["rms_c1"]) not in out, out


def test_analyze_out_where_no_folder_can_be_made_is_exit_2(tmp_path, capsys):
    """An existing file as --out is refused before the measuring; a folder that cannot be made, where the
    figures go, is one line and exit 2 (both were mkdir's traceback, exit 1)."""
    from distsph import cli

    _write_run(tmp_path / "run", synthetic.soliton_record(amplitude=0.045, amplitude_end=0.031, delta=0.01,
                                                          dx=0.0039), meta=True)
    (tmp_path / "case.toml").write_text("x")
    assert cli.main(["analyze", str(tmp_path / "run"), "--out", str(tmp_path / "case.toml")]) == 2
    err = capsys.readouterr().err
    assert f"analyze --out {tmp_path / 'case.toml'}: {tmp_path / 'case.toml'} is a file, not a folder" in err
    assert cli.main(["analyze", str(tmp_path / "run"), "--out", "/proc/distsph_nowhere"]) == 2
    assert "analyze --out /proc/distsph_nowhere" in capsys.readouterr().err


def test_the_back_wall_gap_is_recorded_and_recovered_for_an_older_summary(tmp_path):
    """The summary's back_wall_gap_dx is geometry.end_gap of its length and dx, the gap x_wall_gaps finds in
    the config (series C's r05h24_2d_long: 0.90 dx); a summary written without it gets it on loading."""
    from distsph.config import load_case
    from distsph.geometry import end_gap, x_wall_gaps

    rec = synthetic.soliton_record(amplitude=0.045, amplitude_end=0.031, delta=0.01, dx=0.0039)
    _write_run(tmp_path / "run", rec, meta=True)
    (s,) = report.analyze_runs(tmp_path / "run", tmp_path / "out")
    assert s["back_wall_gap_dx"] == pytest.approx(end_gap(s["length"], s["dx"]), rel=1e-12)
    assert 0.0 < s["back_wall_gap_dx"] <= 1.0
    old = {k: v for k, v in s.items() if k != "back_wall_gap_dx"}
    (tmp_path / "summary_old.json").write_text(json.dumps(old))
    assert summaries.load_summary(tmp_path / "summary_old.json")["back_wall_gap_dx"] == s["back_wall_gap_dx"]
    assert fields.back_wall_gap({"length": 10.13}) is None
    cfg = load_case(Path(__file__).parents[1] / "cases" / "solitary_f_2d_soft_long.toml",
                    ["resolution.delta=0.00833706"])
    (config_gap,) = [g for _, name, _, g in x_wall_gaps(cfg) if name == "x_max"]
    assert end_gap(cfg.domain.length, cfg.dx) == config_gap == pytest.approx(0.90, abs=0.005)


def test_fig5_draws_one_series_per_column_and_scheme():
    """Runs that differ in more than delta are not joined into one line of Fig. 5."""
    def run(name, delta, sigma, mach=None, h=0.17):
        scheme = None if mach is None else {"physics.mach": mach, "resolution.neighbours": 60}
        return {"name": name, "delta": delta, "sigma_II": sigma, "column_height": h, "scheme": scheme}

    runs = [run("a", 0.017, 0.0030, 0.05), run("b", 0.0087, 0.0029, 0.05), run("c", 0.017, 0.0026, 0.025),
            run("d", 0.013, 0.0032, None), run("e", 0.017, 0.006, 0.05, h=0.24)]
    series = figures.series(runs)
    assert series == {"H' = 0.17 m, mach 0.025": [(17.0, 0.0026)],
                      "H' = 0.17 m, mach 0.05": [(8.7, 0.0029), (17.0, 0.0030)],
                      "H' = 0.17 m, scheme not recorded": [(13.0, 0.0032)],
                      "H' = 0.24 m": [(17.0, 0.006)]}
    assert list(figures.series(runs[:2])) == ["all runs"]
    assert len(figures._fig5(runs).axes[0].lines) == 4
    runs[0]["vs_sgn"], runs[1]["vs_sgn"] = {"rms": 0.0007}, {"rms": 0.0003}  # paired with an SGN reference
    assert figures.series(runs, settling.own_error) == {"H' = 0.17 m, mach 0.05": [(8.7, 0.0003), (17.0, 0.0007)]}
    ax = figures._fig5(runs).axes[0]
    assert len(ax.lines) == 5 and ax.lines[-1].get_linestyle() == "--"


def test_fast_math_off_is_the_scheme_of_a_run_made_before_the_key_and_on_is_another():
    """numerics.fast_math joins the scheme (a series holds it fixed) only where it is on: a run made before the
    key existed and one made with its default are one series."""
    old = {"physics": {"mach": 0.025}, "numerics": {"precision": "float32"}}
    default = {"physics": {"mach": 0.025}, "numerics": {"precision": "float32", "fast_math": False}}
    fast = {"physics": {"mach": 0.025}, "numerics": {"precision": "float32", "fast_math": True}}
    assert report.scheme_of(old) == report.scheme_of(default) == {"physics.mach": 0.025,
                                                                  "numerics.precision": "float32"}
    assert report.scheme_of(fast) == {**report.scheme_of(old), "numerics.fast_math": True}
    runs = [{"name": n, "delta": d, "sigma_II": 0.003, "column_height": 0.17, "scheme": report.scheme_of(c)}
            for n, d, c in (("a", 0.017, old), ("b", 0.0087, default), ("c", 0.0087, fast))]
    assert sorted(len(v) for v in figures.series(runs).values()) == [1, 2]


def test_analyze_one_run_defaults_to_its_analysis_folder(tmp_path):
    rec = synthetic.soliton_record(amplitude=0.04, delta=0.01, dx=0.0039, duration=1.5)
    _write_run(tmp_path / "one", rec, meta=False)
    (summary,) = report.analyze_runs(tmp_path / "one")
    assert (tmp_path / "one" / "analysis" / "summary_one.json").is_file()
    assert summary["n_speeds"] == 0 and summary["particle_steps"] is None


def test_a_record_at_the_euler_speed_has_no_soliton_error_and_sigma_II_of_its_offset(tmp_path):
    """A KdV-shaped record moving at c_E(A), A/H = 0.49: rms_soliton near zero, sigma_II the c_E - c2 gap.

    The gap is 0.31 % of c0; the analysis measures each speed to about 0.03 %.
    """
    H, A = 0.103, 0.05
    c0 = wave.c0(wave.GRAVITY, H)
    c_e = float(wave.c_euler(A / H, c0))
    _write_run(tmp_path / "run", synthetic.soliton_record(amplitude=A, speed=c_e, depth=H), meta=False)
    run = report.load_run(tmp_path / "run")
    s = report.summarize(run, report.measure_run(run))
    gap = (c_e - float(wave.c2(A / H, c0))) / c0
    assert s["soliton_law"] == "Euler" and s["n_speeds"] >= 5
    assert s["rms_soliton"] < 0.2 * gap
    assert s["sigma_II"] == pytest.approx(gap, rel=0.05)
    assert max(abs(d) for d in s["speeds"]["c_minus_cs_over_cs"]) < 0.25 * gap
    assert s["mean_abs_cs_minus_c2_over_c0"] == pytest.approx(gap, rel=0.05)  # the law's own distance from c2
    sgn = report.summarize(dict(run, meta={"model": "SGN"}), report.measure_run(run))
    assert sgn["soliton_law"] == "SGN" and sgn["rms_soliton"] > 2 * gap  # SGN's law is faster still
    (tmp_path / "summary_old.json").write_text(json.dumps({k: v for k, v in s.items()
                                                           if k != "mean_abs_cs_minus_c2_over_c0"}))
    old = summaries.load_summary(tmp_path / "summary_old.json")  # written before the distance: computed on loading
    assert old["mean_abs_cs_minus_c2_over_c0"] == pytest.approx(s["mean_abs_cs_minus_c2_over_c0"], rel=1e-12)
    assert old["rms_soliton"] == pytest.approx(s["rms_soliton"], rel=1e-12)


def test_a_run_and_its_sgn_reference_settling_alike_leave_no_scheme_error(tmp_path):
    """Both 0.2 % under their own laws (Euler, SGN): each rms_soliton shows it, vs_sgn cancels it."""
    H, A = 0.103, 0.05
    c0 = wave.c0(wave.GRAVITY, H)
    for name, model, law in (("sph", None, wave.c_euler), ("sgn", "SGN", wave.c_sgn)):
        speed = 0.998 * float(law(A / H, c0))
        _write_run(tmp_path / name, synthetic.soliton_record(amplitude=A, speed=speed, depth=H), meta=True,
                   model=model)
    sph, sgn = report.analyze_runs([tmp_path / "sph", tmp_path / "sgn"], tmp_path / "out")
    assert (sph["soliton_law"], sgn["soliton_law"]) == ("Euler", "SGN")
    assert sph["rms_soliton"] > 0.0015 and sgn["rms_soliton"] > 0.0015
    assert sph["vs_sgn"]["reference"] == "sgn" and sph["vs_sgn"]["rms"] < 0.0006
    assert "less the settling of its SGN reference sgn" in (tmp_path / "out" / "report.md").read_text()


def test_a_record_stopped_before_time_end_says_whether_its_stretch_is_complete(tmp_path):
    """The crest passes 9 m from x = L at about 7.3 s: a record to 8.5 s keeps every speed of the full one and
    says so; one to 6 s says that later speeds are missing; the full record says nothing."""
    rec = synthetic.soliton_record(amplitude=0.045, amplitude_end=0.031, delta=0.01, dx=0.0039)
    for name, t_max in (("full", None), ("late", 8.5), ("early", 6.0)):
        _write_run(tmp_path / name, rec, meta=True, t_max=t_max, time_end=10.0)
    full, late, early = report.analyze_runs([tmp_path / n for n in ("full", "late", "early")])
    assert full["message"] == "" and full["t_end_s"] == pytest.approx(10.0, abs=0.04)
    assert "the record ends at t = 8.481 s, before time.end = 10 s; its stretch is complete" in late["message"]
    assert late["sigma_II"] == full["sigma_II"] and late["n_speeds"] == full["n_speeds"]
    assert "its stretch is cut short" in early["message"] and 0 < early["n_speeds"] < full["n_speeds"]
    assert "its stretch is complete" in (tmp_path / "analysis" / "report.md").read_text()
    assert late["time_end_s"] == 10.0
    # re-analysed from their summaries, the records say it again; from a summary written before
    # time_end_s was kept, time.end comes from its message; a nearer stretch the early record holds whole
    files = [tmp_path / "analysis" / f"summary_{n}.json" for n in ("late", "early")]
    old = json.loads(files[0].read_text())
    del old["time_end_s"]
    files.append(tmp_path / "old.json")
    files[-1].write_text(json.dumps(dict(old, name="old")))
    again = report.analyze_runs(files, tmp_path / "again")
    assert [s["message"] for s in again] == [late["message"], early["message"], late["message"]]
    (near,) = report.analyze_runs([files[1]], tmp_path / "near", stretch=(6.0, 4.0))
    assert "before time.end = 10 s; its stretch is complete" in near["message"]


def test_a_record_that_ends_at_its_time_end_inside_the_stretch_says_how_many_speeds_it_lacks(tmp_path):
    """A record cut by a short time.end (not a max_steps stop) measured part of the stretch without a word
    (the paper's case to 5.5 s: 2 of its 7 speeds, sigma_II 0.0028 for 0.0017); now it says its stretch is
    cut short and about how many speeds are missing; a record run on until its crest has passed says nothing."""
    rec = synthetic.soliton_record(amplitude=0.045, amplitude_end=0.031, delta=0.01, dx=0.0039)
    _write_run(tmp_path / "full", rec, meta=True, time_end=10.0)
    _write_run(tmp_path / "ended", rec, meta=True, t_max=6.0, time_end=6.0)
    full, ended = (report.summarize(run, report.measure_run(run))
                   for run in (report.load_run(tmp_path / n) for n in ("full", "ended")))
    assert full["message"] == "" and 0 < ended["n_speeds"] < full["n_speeds"]
    assert ("the record ends at t = 5.973 s (its time.end) with the smoothed crest at x = " in ended["message"]
            and "its stretch is cut short: the smoothed crest had not passed x = 1.130 m, so later speeds are "
            f"missing, about {full['n_speeds'] - ended['n_speeds']} of them" in ended["message"])
    passing, need = (float(v) for v in re.search(r"pass x = 1.130 m at t = (\S+) s: a time.end of at least (\S+) s",
                                                  ended["message"]).groups())
    assert need == pytest.approx(passing + 0.5 * 19 * 0.033, abs=0.011) and need > 5.973  # the smoothed clock lags (2 decimals each)


def test_the_analysis_stretch_is_chosen_and_checked(tmp_path):
    rec = synthetic.soliton_record(amplitude=0.045, amplitude_end=0.031, delta=0.01, dx=0.0039)
    _write_run(tmp_path / "run", rec, meta=False)
    run = report.load_run(tmp_path / "run")
    paper = report.measure_run(run)
    near = report.measure_run(run, stretch=(6.0, 4.0))
    assert paper["x_range"] == pytest.approx((L - 9.0, L - 4.0))
    assert near["x_range"] == pytest.approx((L - 6.0, L - 4.0))
    assert 0 < near["speeds"].t.size < paper["speeds"].t.size
    assert near["speeds"].t.max() < paper["speeds"].t.max() - 1.5  # at 6 m from x = L 2.6 s before 9 m
    for bad in ((4.0, 9.0), (9.0, -1.0), (L + 1.0, 4.0)):
        with pytest.raises(ConfigError, match="--stretch .*this run's tank length"):  # exit 2 from the CLI
            report.measure_run(run, stretch=bad)
    short = synthetic.soliton_record(amplitude=0.045, length=5.0, x_start=4.5, duration=3.0)
    _write_run(tmp_path / "short", short, meta=False)  # a 5 m tank: the paper's 9 m stretch does not fit
    with pytest.raises(ConfigError, match=r"L = 5 m.*shorter tank: --stretch 4.5 2\)"):
        report.analyze_runs([tmp_path / "run", tmp_path / "short"], tmp_path / "both", stretch=wave.PAPER_STRETCH)
    assert not (tmp_path / "both").exists()  # the first run's figures are not written before the refusal


def test_a_tank_shorter_than_the_papers_stretch_is_measured_in_its_proportions(tmp_path, caplog):
    """No --stretch: the paper's 9 to 4 m where the tank holds them, else 0.9 L to 0.4 L, said in the log (the
    default case's 2 m tank was exit 2 with the README's own analyze command)."""
    from distsph import cli

    caplog.set_level(logging.INFO, logger="distsph.analysis")
    _write_run(tmp_path / "long", synthetic.soliton_record(amplitude=0.045, delta=0.01, dx=0.0039), meta=False)
    short = synthetic.soliton_record(amplitude=0.045, length=5.0, x_start=4.5, duration=3.0)
    _write_run(tmp_path / "short", short, meta=False)
    long, short = report.analyze_runs([tmp_path / "long", tmp_path / "short"], tmp_path / "both")
    assert long["x_range_m"] == pytest.approx([L - 9.0, L - 4.0])
    assert short["x_range_m"] == pytest.approx([0.5, 3.0]) and short["n_speeds"] >= 2
    assert short["sigma_II"] < 5e-3  # a c2 record: measured as the long one is
    assert caplog.text.count("the 5 m tank is shorter than the paper's 10 m channel: measuring its stretch (9 "
                             "to 4 m from x = L) in proportion, 4.5 to 2 m") == 1
    assert cli.main(["analyze", str(tmp_path / "short"), "--out", str(tmp_path / "cli")]) == 0


def test_the_default_stretch_is_the_papers_from_a_10_m_tank_and_its_proportions_below():
    """The paper's 9 to 4 m were kept in any tank at least 9 m long, so in a 9.13 m tank the stretch ended
    0.13 m from the wall x = 0 and its last speed was the crest's run-up (sigma_II 0.0178 against the 10.13 m
    tank's 0.0017); now 0.9 L to 0.4 L below 10 m, which meets the paper's there. The gauge plot and the
    --stretch refusal's suggestion follow it (a 20 m tank's refusal suggested 18 8, its default is 9 4)."""
    from distsph.analysis import figures

    assert wave.default_stretch(9.13) == pytest.approx((8.217, 3.652))
    assert wave.default_stretch(9.0) == pytest.approx((8.1, 3.6))
    assert wave.default_stretch(10.0 - 1e-9) == pytest.approx((9.0, 4.0)) == wave.default_stretch(10.0)
    assert wave.default_stretch(10.13) == wave.default_stretch(20.13) == (9.0, 4.0)
    assert wave.default_stretch(2.0) == pytest.approx((1.8, 0.8))
    assert figures.gauge_from_right(9.13) == pytest.approx(3.652)
    assert fields.stretch_interval(9.13, None) == pytest.approx((0.913, 5.478))
    with pytest.raises(ConfigError, match=r"L = 20.13 m.*: --stretch 9 4\)"):
        fields.stretch_interval(20.13, (21.0, 4.0))


def test_a_shape_fit_at_a_wall_or_on_too_few_cells_is_not_fitted_and_a_moved_fit_is_said(tmp_path):
    """The 3 m tank's fit at 6.6 s fell on its last sample, the crest in the first cell at the wall x = 0:
    one front cell, its front region outside the tank, reported as 'shape RMS 0.1 % of A' and the moved time
    only in the log. Now such a fit is not fitted with its reason (summary and report), a moved fit time is
    in the message, and the default fit time is scaled as the stretch is (6.6 s L / 10 below 10 m)."""
    assert wave.default_t_fit(10.13) == wave.default_t_fit(20.0) == 6.6
    assert wave.default_t_fit(3.0) == pytest.approx(1.98)
    rec = synthetic.soliton_record(amplitude=0.045, length=5.0, x_start=4.5, duration=4.0)
    eta = rec["height"] - rec["level"]
    t_wall = float(rec["time"][np.argmin(np.abs(rec["true"]["x_p"] - 0.05))])  # the crest 5 cm from x = 0
    wall = wave.shape_fit(rec["time"], rec["x"], eta, H, t_fit=t_wall, length=5.0)
    assert "reaches past the tank [0, 5] m" in wall.reason and np.isnan(wall.rms_over_A)
    coarse = synthetic.soliton_record(amplitude=0.045, delta=0.1, duration=3.0)  # 0.16 m front: 1 or 2 cells
    few = wave.shape_fit(coarse["time"], coarse["x"], coarse["height"] - coarse["level"], H, t_fit=2.0)
    assert few.n_cells < wave.MIN_FRONT_CELLS and "fewer than 3" in few.reason and np.isnan(few.rms)
    fine = wave.shape_fit(rec["time"], rec["x"], eta, H, t_fit=2.0, length=5.0)
    assert fine.reason == "" and fine.n_cells > 20 and fine.rms_over_A < 0.01
    _write_run(tmp_path / "short", rec, meta=False)
    run = report.load_run(tmp_path / "short")
    s = report.summarize(run, report.measure_run(run))
    assert s["shape_fit"]["t"] == pytest.approx(3.3, abs=T_S) and "shape" not in s["message"]
    s = report.summarize(run, report.measure_run(run, t_fit=t_wall))
    assert s["shape_fit"]["rms_over_A"] is None and "no KdV shape fit at t = " in s["message"]
    assert "not fitted (the front region" in "\n".join(markdown._shape_lines([s]))
    s = report.summarize(run, report.measure_run(run, t_fit=20.0))
    assert ("the shape is fitted at t = 3.993 s, the record's last sample: the fit time 20 s lies outside the "
            "record (t = 0.000 to 3.993 s") in s["message"]


def test_the_still_level_of_a_reservoir_wider_than_half_the_tank_is_the_ambient_waters(tmp_path):
    """A 4 m tank with 0.103 m of water to x = 1.8 m and a 0.13 m reservoir beyond: the reservoir, wider than
    half the tank, was taken as a 0.13 m column, so the still level was the median over mostly the reservoir
    (0.1308 m against 0.103 m; a speed of 1.94 c0, sigma_II 0.98). It is taken left of the column's edge."""
    rec = synthetic.soliton_record(amplitude=0.045, length=4.0, x_start=3.5, duration=1.0)
    rec["height"][0, rec["x"] > 1.8] += 0.027  # the first sample: the reservoir stands 27 mm higher
    reservoir = '[[fluid]]\nx = [0.0, 1.8]\nz = [0.0, 0.103]\n[[fluid]]\nx = [1.8, 4.0]\nz = [0.0, 0.13]\n'
    _write_run(tmp_path / "res", rec, meta=True, fluid=reservoir)
    run = report.load_run(tmp_path / "res")
    assert report.run_parameters(run)["column_width"] == pytest.approx(2.2)
    assert report.measure_run(run)["level"] == pytest.approx(rec["level"], abs=1e-4)
    narrow = '[[fluid]]\nx = [0.0, 0.4]\nz = [0.0, 0.103]\n[[fluid]]\nx = [0.4, 4.0]\nz = [0.0, 0.13]\n'
    _write_run(tmp_path / "narrow", rec, meta=True, fluid=narrow)  # no ambient water left of the margins
    with pytest.raises(ConfigError, match="no still level .*the column from x = 0.4 m"):
        report.measure_run(report.load_run(tmp_path / "narrow"))


def test_a_run_given_twice_is_measured_once_with_a_warning(tmp_path, caplog):
    """analyze RUN RUN renamed the second RUN_2 and put it in the series as another run."""
    _write_run(tmp_path / "run", synthetic.soliton_record(amplitude=0.045, duration=3.0), meta=False)
    summaries = report.analyze_runs([tmp_path / "run", tmp_path / ".." / tmp_path.name / "run"], tmp_path / "out")
    assert [s["name"] for s in summaries] == ["run"]
    assert f"analyze: {tmp_path / '..' / tmp_path.name / 'run'} given twice (as {tmp_path / 'run'})" in caplog.text


def test_a_run_records_the_column_its_lattice_fills():
    """The analysis takes H' and the column's width as the run's lattice fills them (what pairs it
    with its SGN reference, settling.py): at dx 7.93 mm the long channel's 0.17 m by 0.13 m column
    fills 0.1665 m by 0.1268 m (distsph info); an SGN record's blocks are taken as they are."""
    import tomllib

    from distsph.config import load_case
    case = Path(__file__).resolve().parents[1] / "cases" / "solitary_e_2d_wide_long.toml"
    cfg = tomllib.loads(load_case(case, ["resolution.delta=0.034641"]).to_toml())
    run = {"surface_attrs": {}, "config": cfg, "x": np.linspace(0.0, 20.0, 11), "time": np.arange(3) * 0.033,
           "meta": {}}
    p = report.run_parameters(run)
    assert p["column_height"] == pytest.approx(0.17)
    assert p["column_filled"] == pytest.approx(0.16646, abs=1e-5)
    assert p["column_width_filled"] == pytest.approx(0.12683, abs=1e-5)
    run["meta"]["model"] = "SGN"
    p = report.run_parameters(run)
    assert (p["column_filled"], p["column_width_filled"]) == pytest.approx((0.17, 0.13))


def test_fig5_marks_a_run_of_another_dam_break():
    """At dx 2.78 mm the 0.17 m column fills 0.1698 m, the finest run's 0.1704 m: its point gets a cross."""
    def run(name, delta, sigma, column):
        return {"name": name, "delta": delta, "sigma_II": sigma, "column_height": 0.17, "column_filled": column,
                "scheme": {"physics.mach": 0.025}}

    runs = [run("q10", 0.0173, 0.00262, 0.17044), run("q07", 0.0122, 0.00274, 0.16981),
            run("q05", 0.0087, 0.00255, 0.17044)]
    assert acceptance.other_dam_breaks(runs) == {"q07"}
    cross = figures._fig5(runs).axes[0].lines[-1]
    assert cross.get_marker() == "x" and list(cross.get_xdata()) == pytest.approx([12.2])
    runs[1]["column_filled"] = None  # not recorded: not marked
    assert acceptance.other_dam_breaks(runs) == set() and len(figures._fig5(runs).axes[0].lines) == 1


def test_speeds_towards_plus_x_are_left_out_and_counted():
    """A crest reflected from x = 0 back into the stretch runs towards +x: its speeds are not the wave's, so
    they are left out of sigma_II and counted in the summary's message (pooled, one made sigma_II 1.77)."""
    t = np.arange(90) * T_S
    x_p = np.abs(1.5 - 1.2 * t)  # towards x = 0 at 1.2 m/s, reflected at t = 1.25 s
    A = np.full(90, 0.02)
    sp = wave.wave_speed(t, x_p, A, t_s=T_S, x_range=(0.0, 1.5), resample="fine")
    assert sp.reversed > 0 and sp.t.size > 0 and np.all(sp.c > 0)
    assert np.allclose(sp.c[sp.t < 0.8], 1.2)
    said = messages.reversed_words(sp)
    assert said == (f"{sp.reversed} speeds towards +x left out (a wave reflected from x = 0 into the stretch, "
                    "or a lost crest track)")
    assert messages.reversed_words(wave.wave_speed(t[:30], x_p[:30], A[:30], t_s=T_S, x_range=(0.0, 1.5))) == ""


def test_a_record_between_the_filters_grid_times_is_told_to_resample_fine():
    """A 1 s record (30 samples): its 9 smoothed speeds lie between t = 0.347 and 0.611 s, none on the filter's
    grid (every 20 t_s = 0.66 s), so the report names the times of those in the window and --resample fine;
    a record whose speeds are all void says so; one whose crest never reaches the window says that."""
    t = np.arange(30) * T_S
    x_p = 2.0 - 1.2 * t  # the crest runs from 2 m to 0.84 m at 1.2 m/s
    A = np.full(30, 0.02)
    m = {"x_p": x_p, "A": A, "window": 20, "x_range": (0.5, 1.5), "params": {"t_s": T_S},
         "speeds": wave.wave_speed(t, x_p, A, t_s=T_S, x_range=(0.5, 1.5))}
    assert m["speeds"].t.size == 0
    message = messages.no_speed({"time": t}, m)
    assert "the smoothed speeds in the window x = [0.500, 1.500] m lie at t = 0.446 to 0.611 s" in message
    assert "every 0.660 s" in message and "--resample fine" in message
    fine = wave.wave_speed(t, x_p, A, t_s=T_S, x_range=(0.5, 1.5), resample="fine")
    assert fine.t.size == 6 and np.allclose(fine.c, 1.2)  # what the remedy gives: t = 0.446 to 0.611 s
    m["A"] = np.full(30, np.nan)  # no amplitude anywhere: every speed void, fine or not
    assert "every speed there is void" in messages.no_speed({"time": t}, m)
    m["x_range"] = (0.1, 0.4)  # the crest never reaches it
    assert "never lay in the window" in messages.no_speed({"time": t}, m)
    assert "with the peak at 0.852 m, its 20-sample average at 1.228 m)" in messages.no_speed({"time": t}, m)
    m["A"], m["x_range"] = np.full(30, 0.02), (0.0, 1.23)  # reached at the last smoothed sample alone (1.2278 m)
    assert wave.wave_speed(t, x_p, m["A"], t_s=T_S, x_range=m["x_range"], resample="fine").t.size == 0
    said = messages.no_speed({"time": t}, m)  # the default case's 1 s record (2 m tank): not called void
    assert ("the smoothed peak lay in the window x = [0.000, 1.230] m only at its last smoothed sample "
            "(t = 0.643 s), where a central difference needs one more on each side: a record that goes on longer "
            "(time.end) measures it") in said


def test_analyze_prints_why_a_run_has_no_speed_and_where_the_report_is(tmp_path, capsys, caplog):
    """The summary's message (here: a 0.5 s SGN record, too short for the moving average) is printed, not
    only written into report.md, and the report's path is logged."""
    import logging

    from distsph import cli

    case = str(Path(__file__).resolve().parents[1] / "cases" / "default.toml")
    assert cli.main(["reference", case, "--lattice", "--set", "time.end=0.5", "--cell", "0.01",
                     "--out", str(tmp_path / "ref")]) == 0
    capsys.readouterr()
    caplog.set_level(logging.INFO, logger="distsph.analysis")
    assert cli.main(["analyze", str(tmp_path / "ref"), "--stretch", "1.5", "0.3", "--out", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert "ref: sigma_II = n/a, rms vs c1 = n/a, speeds = 0\n  no wave speed: 16 samples, fewer than" in out
    assert f"report: {tmp_path / 'a' / 'report.md'}" in caplog.text and (tmp_path / "a" / "report.md").is_file()
    moved = ("the shape is fitted at t = 0.495 s, the record's last sample: the fit time 1.322 s lies outside the "
             "record (t = 0.000 to 0.495 s")  # the default fit time, 6.6 s L / 10, beyond a 0.5 s record
    assert moved in caplog.text and moved in out
    for option, value in (("--t-fit", "-1"), ("--follow", "-2"), ("--t-fit", "nan")):
        assert cli.main(["analyze", str(tmp_path / "ref"), "--stretch", "1.5", "0.3", option, value]) == 2
        assert f"analyze {option} " in capsys.readouterr().err


@pytest.mark.parametrize("refine", ["parabola", "cellmax", "crest", "none"])
def test_a_followed_peak_on_a_slope_keeps_a_finite_cell_centre(refine):
    """The crest moved 0.35 m between samples, beyond follow = 0.25 m: the window's highest cell is its edge, on
    the flank, not a crest. cellmax took the square root of a negative drop (NaN, and the speeds it touched
    were lost); the parabola's vertex left the three cells. The edge cell's centre is kept."""
    x = 0.01 * (np.arange(1000) + 0.5)
    eta = np.stack([0.03 / np.cosh((x - xp) / 0.3) ** 2 for xp in (5.0, 4.65)])  # the edge on its upper flank
    x_p, A = wave.track_peak(x, eta, refine=refine, follow=0.25)
    assert np.all(np.isfinite(x_p)) and abs(x_p[0] - 5.0) < 0.006
    edge = x[np.abs(x - x[np.argmax(eta[0])]) <= 0.25][0]  # the window is about the first peak's cell
    if refine != "crest":  # the crest fit may follow the flank out of the window; it stays finite
        assert x_p[1] == pytest.approx(edge, abs=1e-12)


def test_speeds_faster_than_any_solitary_wave_are_flagged(tmp_path, caplog):
    """A crest track that jumps between crests gives speeds no wave has: the summary counts those above
    1.5 c0 (n_speeds_fast) and says what they are; a wave at c2 has none."""
    fast = synthetic.soliton_record(amplitude=0.03, speed=2.0, delta=0.01, dx=0.0039)  # c0 = 1.005 m/s
    _write_run(tmp_path / "fast", fast, meta=True)
    with caplog.at_level(logging.WARNING):
        (s,) = report.analyze_runs(tmp_path / "fast", tmp_path / "a")
    assert s["n_speeds"] > 0 and s["n_speeds_fast"] == s["n_speeds"]
    assert f"{s['n_speeds']} speeds above 1.5 c0 (c/c0 up to 1.99" in s["message"]
    assert "the crest track jumped between crests" in caplog.text
    _write_run(tmp_path / "c2", synthetic.soliton_record(amplitude=0.03, delta=0.01, dx=0.0039), meta=True)
    (s,) = report.analyze_runs(tmp_path / "c2", tmp_path / "b")
    assert s["n_speeds"] > 0 and s["n_speeds_fast"] == 0 and "above 1.5 c0" not in s["message"]


def test_the_default_search_widens_with_the_sample_interval(tmp_path):
    """0.25 m follows a crest sampled every 0.033 s (it moves ~4 cm); sampled every 0.1 s the crest moves
    ~0.12 m a sample, and the search widens to 7.5 m/s t_s = 0.75 m; a given --follow is kept."""
    assert report.follow_distance("auto", 0.033) == 0.25 and report.follow_distance("auto", 0.01) == 0.25
    assert report.follow_distance("auto", 0.1) == pytest.approx(0.75) and report.follow_distance(0.1, 0.1) == 0.1
    assert report.follow_distance(None, 0.1) is None
    _write_run(tmp_path / "run", synthetic.soliton_record(amplitude=0.03, delta=0.01, dx=0.0039, t_s=0.1),
               meta=True)
    (s,) = report.analyze_runs(tmp_path / "run", tmp_path / "a")
    assert s["peak_tracking"]["follow_m"] == pytest.approx(0.75)


def test_a_summary_re_analysed_says_why_it_has_no_speed_as_its_run_did(tmp_path):
    """16 samples: the run's analysis and its summary's say the same (the summary's said only "no wave speed
    in x = [...]")."""
    rec = synthetic.soliton_record(amplitude=0.03, delta=0.01, dx=0.0039, duration=0.5)
    _write_run(tmp_path / "short", rec, meta=True)
    (first,) = report.analyze_runs(tmp_path / "short", tmp_path / "a")
    assert first["n_speeds"] == 0 and "16 samples, fewer than the 20-sample moving average needs" in first["message"]
    (again,) = report.analyze_runs([tmp_path / "a" / "summary_short.json"], tmp_path / "b")
    assert again["message"] == first["message"]


def test_the_gauge_plot_of_a_short_tank_sits_where_its_scaled_stretch_ends():
    """The gauge plot is the paper's Fig. 8 at x = L - 4 m; a 2 m tank (its stretch scaled to 1.8 to 0.8 m
    from x = L) had it at -2 m, clamped to the cell at the far wall, which plotted noise."""
    from distsph.analysis import figures

    assert figures.gauge_from_right(10.0) == 4.0 and figures.gauge_from_right(20.13) == 4.0
    assert figures.gauge_from_right(2.0) == pytest.approx(0.8)
    x = np.arange(0.035, 2.0, 0.07)
    run = {"x": x, "time": np.arange(3.0), "gauges": None}
    m = {"params": {"length": 2.0, "delta": 0.02}, "gauge_eta": None, "eta": np.zeros((3, x.size))}
    assert figures.gauge_series(run, m)[2] == "surface cell at x = 1.225 m"  # the cell nearest 1.2 m


def test_fig4_draws_the_sgn_law_where_an_sgn_reference_is_among_the_runs():
    """An SGN record's rms_soliton is measured against sqrt(1 + A/H), which Fig. 4 did not draw (only the Euler
    law of the SPH runs): its crosses had no curve of their own. Drawn only where such a record is there."""
    from types import SimpleNamespace

    def run(name, model):
        speeds = SimpleNamespace(A=np.array([0.04, 0.05]), c=np.array([1.18, 1.2]))
        return {"speeds": speeds, "params": {"depth": 0.1}, "c0": 1.0}, {"name": name, "model": model}

    sph, sgn = run("sph", "SPH"), run("sgn", "SGN")
    for runs, drawn in (([sph], False), ([sph, sgn], True)):
        fig = figures._fig4([m for m, _ in runs], [s for _, s in runs])
        lines = {line.get_label(): line for line in fig.axes[0].lines}
        assert ("SGN solitary wave" in lines) is drawn
        if drawn:
            a, c = lines["SGN solitary wave"].get_data()
            assert np.allclose(c, np.sqrt(1.0 + a)) and a.max() > 0.5


def test_a_crest_reflected_back_into_the_stretch_has_passed_it_and_a_stalled_one_gets_no_estimate():
    """short_record's 'passed once' rule and missing_speeds' stalled crest, untested branches: a crest that
    passed the far end x = lo and came back after its reflection at x = 0 has a complete stretch (a stopped
    record says so, a finished one says nothing); a crest standing still gives no estimate of what is missing."""
    t_s, window, x_range = 0.033, 20, (1.13, 6.13)
    time = np.arange(400) * t_s  # to 13.2 s
    x_p = np.where(time < 8.0, 10.0 - 1.2 * time, 0.4 + 1.2 * (time - 8.0))  # at x = 0.4 m, then back to 6.6 m
    assert messages.short_record(time, float(time[-1]), t_s, x_p, window, x_range) == ""
    stopped = messages.short_record(time, 20.0, t_s, x_p, window, x_range)
    assert stopped.startswith("the record ends at t = 13.167 s, before time.end = 20 s; its stretch is complete")
    early = time < 5.0  # the crest at 4 m: cut short, with an estimate
    cut = messages.short_record(time[early], 5.0, t_s, x_p[early], window, x_range)
    assert "its stretch is cut short" in cut and "about" in cut
    still = np.full(early.sum(), 4.0)
    words = messages.short_record(time[early], 5.0, t_s, still, window, x_range)
    assert "its stretch is cut short" in words and "about" not in words
    assert messages.missing_speeds(time[:40], np.full(40, 4.0), x_range, window * t_s) == ""
    assert messages.missing_speeds(time[:40], 4.0 + 0.5 * time[:40], x_range, window * t_s) == ""  # towards +x


def test_a_shape_fit_past_either_wall_is_not_fitted():
    """The shape fit's reason for a crest past the right-hand wall (x_p > L), untested beside the left one."""
    assert "reaches past the tank [0, 10.13] m" in wave._no_fit_reason(30, 9.9, 10.2, 10.13)
    assert "reaches past the tank [0, 10.13] m" in wave._no_fit_reason(30, -0.1, 0.2, 10.13)
    assert wave._no_fit_reason(30, 5.0, 5.3, 10.13) == ""
    assert wave._no_fit_reason(wave.MIN_FRONT_CELLS - 1, 5.0, 5.3, 10.13).startswith("2 surface cells")


def test_a_summary_given_twice_is_measured_once(tmp_path, caplog):
    """As a run directory given twice: the summary JSON given twice joined the series as NAME and NAME_2."""
    _write_run(tmp_path / "run", synthetic.soliton_record(amplitude=0.045, duration=3.0), meta=False)
    report.analyze_runs(tmp_path / "run", tmp_path / "first")
    summary = tmp_path / "first" / "summary_run.json"
    again = tmp_path / "first" / ".." / "first" / "summary_run.json"
    summaries = report.analyze_runs([summary, again], tmp_path / "second")
    assert [s["name"] for s in summaries] == ["run"]
    assert f"analyze: {again} given twice (as {summary})" in caplog.text


def test_a_stretch_that_ends_within_the_waves_front_of_the_wall_is_said(tmp_path):
    """The paper's 9 to 4 m in a 9.13 m tank ended 0.13 m from x = 0, where the crest's front has reached the
    wall (its last speed the run-up, 4.2 % above c2) without a word; the summary and log now say so. The
    tank's default stretch (0.9 L to 0.4 L, its far end 0.91 m from x = 0) is not flagged at this amplitude,
    and a re-measured summary is judged alike."""
    rec = synthetic.soliton_record(amplitude=0.045, length=9.13, duration=7.5)
    _write_run(tmp_path / "short", rec, meta=False)
    (near,) = report.analyze_runs(tmp_path / "short", tmp_path / "a", stretch=(9.0, 4.0))
    k = wave.kdv_wavenumber(near["mean_A_over_H"] * near["depth_used_m"], near["depth_used_m"])
    travel = 0.5 * 21 * 0.033 * near["speed_range_m_s"][1]
    assert f"is measured within {2 / k + travel:.3f} m of the wall x = 0 (2/k = {2 / k:.3f} m" in near["message"]
    assert f"the last speed, at x = {_last_x(near):.3f} m" in near["message"]
    (default,) = report.analyze_runs(tmp_path / "short", tmp_path / "b")
    assert "2/k" not in default["message"] and default["x_range_m"][0] == pytest.approx(0.913)
    (again,) = report.analyze_runs(tmp_path / "b" / "summary_short.json", tmp_path / "c", stretch=(9.0, 4.0))
    assert "2/k" in again["message"]  # a re-measured summary too


def _last_x(summary: dict) -> float:
    """The smoothed crest x of a summary's last speed, from its track (as wave.wave_speed smooths it)."""
    track = summary["track"]
    sp = wave.wave_speed(np.asarray(track["t_s"]), np.asarray(track["x_p_m"]), np.asarray(track["A_m"]),
                         t_s=summary["t_s"], window=summary["window_samples"], resample=summary["resample"],
                         x_range=tuple(summary["x_range_m"]))
    return float(np.min(sp.x))


def test_the_wall_note_judges_the_last_speed_by_the_front_and_the_half_window():
    """Where the last speed is, not where the stretch ends (a record stopped 0.98 m from the wall was told
    'its last speeds may be the run-up'); the reach is 2/k plus the moving average's half-window of travel
    (2/k alone missed an SGN reference 8.8 % off its law at 0.6 m, 2/k being 0.50 m)."""
    H, A, c, t_s, window = 0.103, 0.03, 1.1, 0.033, 20
    reach = 2.0 / wave.kdv_wavenumber(A, H) + 0.5 * (window + 1) * t_s * c

    def said(last, **kw):
        speeds = wave.SpeedSeries(np.arange(3.0), np.full(3, c), np.full(3, A), np.array([3.0, 2.0, last]),
                                  "filter")
        return messages.wall_words(speeds, kw.get("depth", H), window, t_s, 9.13)

    assert said(reach - 0.01).startswith(f"the last speed, at x = {reach - 0.01:.3f} m, is measured within "
                                         f"{reach:.3f} m of the wall")
    assert f"FAR at most {9.13 - reach:.3g} m" in said(reach - 0.01)
    assert said(reach + 0.01) == ""
    for depth in (0.0, -0.1, float("nan")):
        assert said(0.1, depth=depth) == ""
    empty = wave.SpeedSeries(*(np.zeros(0),) * 4, "filter")
    assert messages.wall_words(empty, H, window, t_s, 9.13) == ""
    tiny = wave.SpeedSeries(np.arange(3.0), np.full(3, c), np.full(3, 1e-9), np.full(3, 0.1), "filter")
    assert messages.wall_words(tiny, H, window, t_s, 9.13) == ""  # no wave: no 2/k of 76 km
