"""The Serre-Green-Naghdi reference (distsph/analysis/sgn.py, reference.py)."""

import json

import numpy as np
import pytest

from distsph.analysis import report, sgn, summaries
from distsph.analysis.reference import write_reference
from conftest import ROOT
from helpers import tank

H = 0.103


def test_cyclic_reduction_solves_a_tridiagonal_system():
    rng = np.random.default_rng(3)
    n = 777  # not a power of two
    a, c, d = rng.random(n), rng.random(n), rng.random(n)
    b = 2.5 + rng.random(n)
    dense = np.diag(b) + np.diag(a[1:], -1) + np.diag(c[:-1], 1)
    assert np.allclose(sgn.tridiagonal_solve(a, b, c, d), np.linalg.solve(dense, d), rtol=0, atol=1e-13)


def test_velocity_inverts_G():
    x = (np.arange(400) + 0.5) * 0.005
    h, u = sgn.solitary_wave(x, 0.3 * H, H, 1.0)
    u[0] = u[-1] = 0.0  # the walls
    assert np.allclose(sgn.velocity(h, sgn.initial_G(h, u, 0.005), 0.005), u, atol=1e-12)


@pytest.mark.parametrize("a_over_h", [0.1, 0.4])
def test_the_solitary_wave_keeps_its_speed_and_shape(a_over_h):
    """The exact SGN soliton over 1.5 s (about 1.7 m): speed sqrt(g (H + A)), amplitude and volume kept."""
    dx, A = 0.004, a_over_h * H
    x = (np.arange(int(4.0 / dx)) + 0.5) * dx
    h, u = sgn.solitary_wave(x, A, H, 3.0)
    t, rec = sgn.run_record(h, u, dx, 1.5, 0.5)
    crest = [x[i] + 0.5 * dx * (r[i - 1] - r[i + 1]) / (r[i - 1] - 2 * r[i] + r[i + 1])
             for r in rec for i in [int(np.argmax(r))]]
    speed = -np.polyfit(t, crest, 1)[0]
    assert speed == pytest.approx(np.sqrt(sgn.GRAVITY * (H + A)), rel=2e-3)
    assert rec[-1].max() - H == pytest.approx(A, rel=1e-2)
    assert rec[-1].sum() * dx == pytest.approx(rec[0].sum() * dx, abs=1e-12)
    exact, _ = sgn.solitary_wave(x, A, H, 3.0 - speed * t[-1])
    assert np.max(np.abs(rec[-1] - exact)) < 0.03 * A


def test_the_reference_run_is_read_by_the_analysis(tmp_path, capsys):
    cfg = tank(domain={"length": 3.13, "height": 0.3, "n_y": 1}, physics={"depth": H},
               fluid=[{"x": [0.0, 3.0], "z": [0.0, H]}, {"x": [3.0, 3.13], "z": [0.0, 0.17]}],
               time={"end": 2.5}, output={"interval": 0.0, "sample_interval": 0.033, "gauges": [1.13]})
    write_reference(cfg, tmp_path / "sgn", cell=0.01, progress=lambda s: None)
    run = report.load_run(tmp_path / "sgn")
    assert run["height"].shape == (run["time"].size, 313) and run["gauges"]["height"].shape[1] == 1
    assert run["gauges"]["x"].tolist() == [1.13]  # the asked x (it was the cell centre's, 1.125 m)
    np.testing.assert_array_equal(run["gauges"]["height"][:, 0], run["height"][:, 112])  # as SPH's sampler reads
    assert run["height"].sum(axis=1) * 0.01 == pytest.approx(run["height"][0].sum() * 0.01, abs=1e-9)
    m = report.measure_run(run, stretch=(2.5, 1.0))
    assert m["level"] == pytest.approx(H, abs=1e-9)
    assert m["speeds"].t.size >= 1
    # the wave the 0.17 m column launches: a crest well above the ambient depth, travelling faster than c0
    assert 0.1 < np.nanmax(m["speeds"].A) / H < 0.4
    assert np.all(m["speeds"].c > m["c0"])
    summary = report.summarize(run, m)
    assert json.loads(json.dumps(summary))["devices"] == "numpy (SGN)" and summary["model"] == "SGN"
    from distsph import cli  # a reference keeps no checkpoint: --restart says so, not "run it with --overwrite"

    assert cli.main(["run", "--restart", str(tmp_path / "sgn")]) == 2
    said = capsys.readouterr().err
    assert "an SGN reference (distsph reference), which keeps no checkpoint: make it again with distsph " \
           "reference CASE" in said and "distsph run" not in said


def test_a_reference_records_the_level_it_starts_from_and_analyze_flags_one_that_does_not(tmp_path, caplog):
    """A case over 0.15 m of water that left physics.depth at 0.103 m: the reference recorded 0.103 m as its
    depth_filled, and analyze measured c0 and A/H on it without a word (its still level check needs a dx,
    which an SGN record has not). Now it records the lowest block's top, and a record whose still level is
    not its depth (a reference written before) is said in the log and the summary's message."""
    import h5py

    cfg = tank(domain={"length": 3.13, "height": 0.4, "n_y": 1}, physics={"depth": H},
               fluid=[{"x": [0.0, 3.0], "z": [0.0, 0.15]}, {"x": [3.0, 3.13], "z": [0.0, 0.25]}],
               time={"end": 0.2}, output={"interval": 0.0, "sample_interval": 0.033, "gauges": []})
    write_reference(cfg, tmp_path / "sgn", cell=0.01, progress=lambda s: None)
    run = report.load_run(tmp_path / "sgn")
    assert run["surface_attrs"]["depth_filled"] == 0.15 and run["surface_attrs"]["depth_nominal"] == H
    s = report.summarize(run, report.measure_run(run, stretch=(2.5, 1.0)))
    assert s["depth_used_m"] == 0.15 and s["still_level_m"] == pytest.approx(0.15, abs=1e-9)
    assert "still level" not in s["message"]
    with h5py.File(tmp_path / "sgn" / "run.h5", "r+") as f:  # as the reference wrote it before
        f["surface"].attrs["depth_filled"] = H
    (s,) = report.analyze_runs([tmp_path / "sgn"], tmp_path / "out", stretch=(2.5, 1.0))
    said = "the still level 0.15000 m is +47.0 mm from the depth 0.10300 m (depth_filled), more than 0.21 mm"
    assert said in s["message"] and said in caplog.text and "make it again with distsph reference" in s["message"]
    again, _ = summaries.remeasure_summary(summaries.load_summary(tmp_path / "out" / "summary_sgn.json"), window=20,
                                        resample="filter", stretch=(2.5, 1.0))
    assert said in again["message"]  # re-measured from its summary, it says it again


def test_dry_cells_are_refused():
    with pytest.raises(ValueError, match=r"x in \[1, 2\] m; .*whole bottom"):
        sgn.dam_break([(0.0, 1.0, H)], 2.0, 0.01, 0.1, 0.05)
    with pytest.raises(ValueError, match=r"x in \[1, 1.004\] m"):  # a gap narrower than one 10 mm cell
        sgn.cell_means([(0.0, 1.0, H), (1.004, 2.0, H)], 2.0, 200)


def test_a_case_soliton_is_the_sgn_solitary_wave(tmp_path):
    cfg = tank(domain={"length": 3.0, "height": 0.3, "n_y": 1}, physics={"depth": H},
               fluid=[{"x": [0.0, 3.0], "z": [0.0, H], "soliton": [2.2, 0.3 * H]}],
               time={"end": 1.0}, output={"interval": 0.0, "sample_interval": 0.05})
    write_reference(cfg, tmp_path / "sol", cell=0.005, progress=lambda s: None)
    run = report.load_run(tmp_path / "sol")
    assert np.max(run["height"][0]) - H == pytest.approx(0.3 * H, rel=1e-3)
    assert np.max(run["height"][-1]) - H == pytest.approx(0.3 * H, rel=1e-2)
    travelled = run["x"][np.argmax(run["height"][0])] - run["x"][np.argmax(run["height"][-1])]
    assert travelled / run["time"][-1] == pytest.approx(np.sqrt(sgn.GRAVITY * 1.3 * H), rel=5e-3)


def test_lattice_overrides_start_the_reference_from_the_filled_levels():
    """--lattice: the 2.97 mm lattice fills H = 0.103 m to 35 layers, so the reference starts at 0.10404 m."""
    from distsph.analysis.reference import fluid_blocks, lattice_overrides
    from distsph.config import load_case
    from distsph.geometry import fill_report

    case = ROOT / "cases" / "solitary_e_2d_wide.toml"
    cfg = load_case(case, ["resolution.delta=0.0129904"])
    filled = [level for _, level in fill_report(cfg)]
    ref = load_case(case, ["resolution.delta=0.0129904"] + lattice_overrides(cfg))
    assert [top for _, _, top in fluid_blocks(ref)] == filled and filled[0] == pytest.approx(35 * cfg.dx)
    assert ref.physics.depth == filled[0]
    assert [top for _, _, top in fluid_blocks(cfg)] == [0.103, 0.17]


def test_lattice_overrides_give_the_reference_the_lattices_column_volume():
    """--lattice at dx = 3.96 mm: the 0.13 m column fills 33 cells, 0.1308 m, reaching 0.27 mm past the wall.

    The reference's column keeps that width against the wall, and the SGN
    cell its edge falls in is filled in part: the volume above the still
    water is the lattice's to 1e-12, where the nominal column's is 0.6 % less.
    """
    from distsph.analysis.reference import fluid_blocks, lattice_overrides
    from distsph.config import load_case
    from distsph.geometry import fill_report, width_report

    case, over = ROOT / "cases" / "solitary_e_2d_wide.toml", ["resolution.delta=0.0173205"]
    cfg = load_case(case, over)
    ref = load_case(case, over + lattice_overrides(cfg))
    (_, width), (_, top) = width_report(cfg)[1], fill_report(cfg)[1]
    assert width == pytest.approx(33 * cfg.dx) and ref.fluid[1].x[1] == cfg.domain.length
    assert ref.fluid[1].x[1] - ref.fluid[1].x[0] == pytest.approx(width, abs=1e-12)
    depth, length, n = ref.physics.depth, ref.domain.length, 2026
    h = sgn.cell_means(fluid_blocks(ref), length, n)
    assert (h - depth).sum() * length / n == pytest.approx(width * (top - depth), abs=1e-12)
    nominal = sgn.cell_means(fluid_blocks(cfg), length, n)
    assert (nominal - 0.103).sum() * length / n == pytest.approx(0.13 * 0.067, rel=1e-9)


def test_lattice_overrides_move_a_column_short_of_the_wall_out_to_it():
    """--lattice at dx = 7.93 mm in the long channel: the column fills 16 cells, 0.1268 m, 3.2 mm short of the wall.

    The SGN has no dry bed, so the column keeps its width against the wall and
    the ambient block is extended to meet it: the volume above the still water
    is still the lattice's, and every cell is covered.
    """
    from distsph.analysis.reference import fluid_blocks, lattice_overrides
    from distsph.config import load_case
    from distsph.geometry import fill_report, width_report

    case, over = ROOT / "cases" / "solitary_e_2d_wide_long.toml", ["resolution.delta=0.034641"]
    cfg = load_case(case, over)
    ref = load_case(case, over + lattice_overrides(cfg))
    (_, width), (_, top) = width_report(cfg)[1], fill_report(cfg)[1]
    length = cfg.domain.length
    assert width == pytest.approx(16 * cfg.dx) and length - 2539 * cfg.dx > 0.003  # short of the wall
    assert ref.fluid[1].x == pytest.approx([length - width, length], abs=1e-12)
    assert ref.fluid[0].x == pytest.approx([0.0, length - width], abs=1e-12)
    depth, n = ref.physics.depth, 4026
    h = sgn.cell_means(fluid_blocks(ref), length, n)
    assert (h - depth).sum() * length / n == pytest.approx(width * (top - depth), abs=1e-12)


def test_lattice_overrides_keep_a_fitted_length():
    """--lattice with domain.fit_length: the reference's wall and column end where the fitted SPH run's do.

    The fitted length (20.12973 m at dx = 3.96 mm) is not the case file's
    20.129 m, so the overrides must carry it, or the column's x range would
    end past the file's wall and fail validation.
    """
    from distsph.analysis.reference import fluid_blocks, lattice_overrides
    from distsph.config import load_case

    case = ROOT / "cases" / "solitary_e_2d_wide_long.toml"
    over = ["resolution.delta=0.0173205", "domain.fit_length=true"]
    cfg = load_case(case, over)
    assert cfg.domain.length == pytest.approx(20.12973, abs=1e-5)
    ref = load_case(case, over + lattice_overrides(cfg))
    assert ref.domain.length == pytest.approx(cfg.domain.length, abs=1e-12)
    (_, x1, _), (c0, c1, _) = fluid_blocks(ref)
    assert x1 == c0 and c1 == ref.domain.length  # the column meets the ambient water and ends on the wall


def test_cell_means_fill_a_cell_an_edge_cuts_in_part():
    """Edges on cell faces give the cell-centre depths; an edge inside a cell gives the covered fraction's mean."""
    assert np.allclose(sgn.cell_means([(0.0, 0.6, 0.1), (0.6, 1.0, 0.3)], 1.0, 5), [0.1, 0.1, 0.1, 0.3, 0.3])
    mixed = sgn.cell_means([(0.0, 0.65, 0.1), (0.65, 1.0, 0.3)], 1.0, 5)
    assert np.allclose(mixed, [0.1, 0.1, 0.1, 0.25, 0.3])
    # overlapping blocks: the higher top wins where both hold a point
    assert np.allclose(sgn.cell_means([(0.0, 1.0, 0.1), (0.5, 1.0, 0.3)], 1.0, 4), [0.1, 0.1, 0.3, 0.3])


def test_reference_command_says_what_the_lattice_fills_and_writes_that_experiment(tmp_path, capsys):
    from distsph import cli
    from distsph.config import load_case

    case = str(ROOT / "cases" / "solitary_e_2d_wide.toml")
    args = ["reference", case, "--set", "resolution.delta=0.0173205", "--set", "time.end=0.1", "--cell", "0.01"]
    assert cli.main(args + ["--lattice", "--out", str(tmp_path / "ref")]) == 0
    out = capsys.readouterr().out
    assert "widths 9.9995 m (-0.01 %), 0.1308 m (+0.61 %) of the asked 10, 0.13 m" in out
    written = load_case(tmp_path / "ref" / "config.toml", [])
    assert written.fluid[1].x[1] - written.fluid[1].x[0] == pytest.approx(33 * written.dx, abs=1e-12)
    assert cli.main(args[:-2] + ["--cell", "0.5", "--out", str(tmp_path / "bad")]) == 2
    assert "--cell 0.5" in capsys.readouterr().err and not (tmp_path / "bad").exists()


def test_the_default_case_has_a_reference_from_its_lattice(tmp_path, capsys):
    """The default case's fitted tank (2.002627 m) ends 2.6 mm past its column's asked 2.0 m, which the lattice
    fills to the wall: --lattice closes that sliver (the lattice ends within dx/2 of the wall) and writes the
    reference; the asked blocks leave it dry, refused with exit 2 and a message naming --lattice."""
    from distsph import cli
    from distsph.config import load_case

    case = str(ROOT / "cases" / "default.toml")
    args = ["reference", case, "--set", "time.end=0.1", "--cell", "0.01"]
    assert cli.main(args + ["--lattice", "--out", str(tmp_path / "ref")]) == 0
    written = load_case(tmp_path / "ref" / "config.toml", [])
    assert written.fluid[1].x[1] == written.domain.length == pytest.approx(2.002627, abs=1e-12)
    assert cli.main(args + ["--out", str(tmp_path / "dry")]) == 2
    err = capsys.readouterr().err
    assert "no fluid block covers x in [2, 2.00263] m" in err and "--lattice" in err
    assert not (tmp_path / "dry").exists()


def test_reference_never_replaces_a_run_silently_and_commands_refuse_what_is_not_a_run(tmp_path, capsys):
    """reference --out onto a run directory is exit 2 without --overwrite (the run.h5 untouched, also where
    --overwrite is given but the case is refused); analyze and render of a missing folder, one without run.h5,
    a missing summary, or a run without a particle snapshot are exit 2."""
    from distsph import cli

    run = tmp_path / "run"
    run.mkdir()
    (run / "run.h5").write_bytes(b"an SPH run's file")
    args = ["reference", str(ROOT / "cases" / "default.toml"), "--lattice", "--set", "time.end=0.1", "--cell", "0.01",
            "--out", str(run)]
    assert cli.main(args) == 2
    assert f"reference --out {run} exists: pass --overwrite" in capsys.readouterr().err
    assert (run / "run.h5").read_bytes() == b"an SPH run's file"
    nominal = [a for a in args if a != "--lattice"]  # the asked blocks: a dry sliver, refused after the check
    assert cli.main(nominal + ["--overwrite"]) == 2 and (run / "run.h5").read_bytes() == b"an SPH run's file"
    assert cli.main(args + ["--overwrite"]) == 0 and (run / "config.toml").is_file()
    capsys.readouterr()
    (tmp_path / "empty").mkdir()
    for argv, said in ((["analyze", str(tmp_path / "none")], "no such run directory"),
                       (["analyze", str(tmp_path / "empty")], "not a run directory (no run.h5 in it)"),
                       (["analyze", str(tmp_path / "summary_x.json")], "no such summary file"),
                       (["render", str(tmp_path)], "not a run directory (no run.h5 or vtk/run.pvd in it)"),
                       (["render", str(run)], "no particle snapshot in run.h5"),  # the SGN reference just written
                       (["analyze", str(run / "config.toml")], f"a file, not a run directory (give its folder, {run})"),
                       (["render", str(run / "run.h5")], f"a file, not a run directory (give its folder, {run})")):
        assert cli.main(argv) == 2, argv
        err = capsys.readouterr().err
        assert said in err and "Traceback" not in err, (argv, err)


def test_a_reference_without_a_sample_interval_is_refused_not_a_hang(tmp_path, capsys):
    """still_water.toml samples nothing (output.sample_interval = 0): the SGN loop's next sample time stayed 0,
    its step 0, and it appended a row forever. The command is exit 2 naming the key; the solver refuses t_s 0."""
    from distsph import cli

    case = str(ROOT / "cases" / "still_water.toml")
    assert cli.main(["reference", case, "--set", "time.end=0.3", "--out", str(tmp_path / "ref")]) == 2
    assert "output.sample_interval = 0: the reference is its surface record" in capsys.readouterr().err
    assert not (tmp_path / "ref").exists()
    with pytest.raises(ValueError, match=r"t_s must be > 0"):
        sgn.run_record(np.full(8, 0.1), np.zeros(8), 0.01, t_end=0.1, t_s=0.0)


def test_a_reference_gauge_reads_the_cell_an_sph_sampler_reads(wp):
    """The SGN cell that holds the gauge, as SurfaceSampler.gauge_cell picks it (floor(x / cell), the last cell
    for x = L), whichever the cell width, and one cell alone."""
    from distsph.analysis.reference import gauge_heights
    from distsph.sampling import SurfaceSampler

    gauges = [0.0, 0.002, 0.01, 0.025, 0.039, 0.04, 1.13, 2.0]
    for cell, length in ((0.01, 0.04), (0.01, 3.13), (0.0125, 2.0), (2.0, 2.0)):
        sampler = SurfaceSampler(length, cell, 0.002, [g for g in gauges if g <= length], "cpu")
        height = np.arange(2 * sampler.nc, dtype=float).reshape(2, sampler.nc)
        np.testing.assert_array_equal(gauge_heights(sampler.x, height, sampler.gauge_x),
                                      height[:, sampler.gauge_cell])
