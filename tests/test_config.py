"""Case files: defaults, extends, overrides, refusal of bad keys (exit status 2)."""

import subprocess
import tomllib
import sys

import pytest

from distsph.config import ConfigError, load_case
from conftest import ROOT
from helpers import tank


def _write(tmp_path, text, name="case.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


BASE = """
[domain]
length = 1.0
[[fluid]]
x = [0.0, 1.0]
z = [0.0, 0.1]
"""


def test_defaults_extends_and_overrides(tmp_path):
    _write(tmp_path, BASE, "base.toml")
    case = _write(tmp_path, 'extends = "base.toml"\n[resolution]\ndelta = 0.01\n')
    cfg = load_case(case, ["time.end=0.5", "physics.walls=['z_min']"])
    assert cfg.domain.length == 1.0 and cfg.resolution.delta == 0.01
    assert cfg.time.end == 0.5 and cfg.physics.walls == ["z_min"]
    assert cfg.time.cfl == 0.2 and cfg.physics.mach == 0.1  # documented defaults
    assert abs(cfg.dx / cfg.resolution.delta - 0.3911) < 1e-3  # SCHEME.md: dx = 0.3911 delta
    again = load_case(_write(tmp_path, cfg.to_toml(), "resolved.toml"))
    assert again.as_dict() == cfg.as_dict()


def test_a_base_that_is_not_there_is_named_with_the_file_that_extends_it(tmp_path):
    """extends naming a missing file or a folder: the message names the extending file, the value and the
    path it was looked for at (relative to the extending file's folder); a cycle is still a cycle."""
    (tmp_path / "sub").mkdir()
    for base, what in (("sub", "a folder"), ("gone.toml", "not found")):
        case = _write(tmp_path, f'extends = "{base}"\n', "child.toml")
        with pytest.raises(ConfigError, match=rf"child\.toml: extends = '{base}', and .*{base} is {what} \(a case "
                           r"file's path, relative to the folder of the file that extends it\)"):
            load_case(case)
    _write(tmp_path, 'extends = "b.toml"\n', "a.toml")
    _write(tmp_path, 'extends = "a.toml"\n', "b.toml")
    with pytest.raises(ConfigError, match=r"extends: cycle through .*a\.toml"):
        load_case(tmp_path / "a.toml")


@pytest.mark.parametrize("text,key", [
    ("[time]\ncfl = 5.0\n", "time.cfl"),
    ("[time]\nnope = 1\n", "time.nope"),
    ("[numerics]\nprecision = 'half'\n", "numerics.precision"),
    ("[physics]\nwalls = ['floor']\n", "physics.walls"),
    ("[resolution]\ndelta = -1.0\n", "resolution.delta"),
])
def test_bad_values_name_the_key(tmp_path, text, key):
    case = _write(tmp_path, BASE + text)
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_case(case)


@pytest.mark.parametrize("name", ["../../x", "a/b", "..", "", "a\\b"])
def test_a_case_name_is_one_folder_name(name):
    """case.name names the run's folder under runs/: a path in it would write elsewhere."""
    with pytest.raises(ConfigError, match=r"'case\.name' = .*must be a folder name"):
        load_case(ROOT / "cases" / "default.toml", [f"case.name={name!r}"])


def test_a_fluid_block_key_is_set_as_fluid_n_key():
    cfg = load_case(ROOT / "cases" / "default.toml", ["fluid.1.z=[0.0, 0.17]"])
    assert cfg.fluid[1].z == (0.0, 0.17) or list(cfg.fluid[1].z) == [0.0, 0.17]
    with pytest.raises(ConfigError, match=r"--set fluid\[1\]\.z: name a block's key as fluid\.N\.key"):
        load_case(ROOT / "cases" / "default.toml", ["fluid[1].z=[0.0, 0.17]"])


@pytest.mark.parametrize("item, said", [
    ("time.end.x=1", r"--set time\.end\.x: time\.end is a value \(1\.0\), not a section with keys"),
    ("case.name.x=1", r"--set case\.name\.x: case\.name is a value \('default'\), not a section with keys"),
    ("fluid.0.x.y=1", r"--set fluid\.0\.x\.y: fluid\.0\.x is a value \(\[0\.0, 1\.87\]\), not a section"),
    ("fluid.a=1", r"--set fluid\.a: name a key inside the block, fluid\.N\.a \(N counted from 0, have 2\)"),
    ("fluid.5.x=[0.0, 1.0]", r"--set fluid\.5\.x: no block 5 \(have 2\)"),
    ("output.gauges.x=1", r"--set output\.gauges\.x: output\.gauges is a value \(\[1\.5, 1\.0\]\), not a section"),
    ("physics.periodic.y=1", r"--set physics\.periodic\.y: physics\.periodic is a value \(\['y'\]\), not a")])
def test_a_key_set_below_a_value_is_a_case_error(item, said):
    """--set (and a study's axes, which load their points alike) below a scalar or a list: a ConfigError naming
    the key, not a TypeError from the assignment."""
    with pytest.raises(ConfigError, match=said):
        load_case(ROOT / "cases" / "default.toml", [item])
    with pytest.raises(ConfigError, match=r"physics\.periodic is a value \(\[\]\)"):  # an empty list is a value too
        load_case(ROOT / "cases" / "solitary_e_2d.toml", ["physics.periodic.y=1"])


def test_a_gauge_that_is_not_a_number_is_said_to_be_one():
    with pytest.raises(ConfigError, match=r"'output\.gauges' item 'a' is not a number"):
        load_case(ROOT / "cases" / "default.toml", ['output.gauges=["a"]'])
    with pytest.raises(ConfigError, match=r"'output\.gauges' item 5\.0 is out of range"):
        load_case(ROOT / "cases" / "default.toml", ["output.gauges=[5.0]"])


def test_bad_fluid_block_is_refused(tmp_path):
    case = _write(tmp_path, BASE + "[[fluid]]\nx = [0.5, 2.0]\nz = [0.0, 0.1]\n")
    with pytest.raises(ConfigError, match=r"fluid\[1\]\.x"):
        load_case(case)


def test_cli_bad_case_one_line_exit_2_nothing_written(tmp_path):
    case = _write(tmp_path, BASE + "[time]\ncfl = 5.0\n")
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "distsph.cli", "run", str(case), "--out", str(out)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip() and "CUDA" not in ln]
    assert len(lines) == 1 and "time.cfl" in lines[0] and "(0.0, 2.0]" in lines[0]
    assert not out.exists()


def test_info_paper_case_e_matches_table_1():
    cfg = load_case(ROOT / "cases" / "solitary_e.toml")
    from distsph.geometry import count_particles

    n = count_particles(cfg)
    assert abs(n / 1.38e6 - 1) < 0.015


def test_whole_layer_deltas_fill_the_depth_the_rounded_lattice_misses():
    """delta = 12.99 mm (2D, N = 60) rounds H = 0.103 m up to 35 layers, 0.1040 m; the delta it offers fills 0.103 m."""
    from distsph.cli import info_lines
    from distsph.geometry import fill_report, whole_layer_deltas

    case = ROOT / "cases" / "solitary_e_2d_wide.toml"
    cfg = load_case(case, ["resolution.delta=0.0129904"])
    (top, depth), (column, filled) = fill_report(cfg)
    assert (top, column) == (0.103, 0.17) and depth == pytest.approx(35 * cfg.dx, rel=1e-12)
    assert abs(depth / top - 1) > 0.01 and filled < column
    (d35, n35), (d34, n34) = whole_layer_deltas(cfg)
    assert (n35, n34) == (35, 34) and d35 < 0.0129904 < d34
    for d, n in ((d35, n35), (d34, n34)):
        exact = load_case(case, [f"resolution.delta={d!r}"])
        assert fill_report(exact)[0][1] == pytest.approx(0.103, rel=1e-9)
        assert whole_layer_deltas(exact) == [(pytest.approx(d, rel=1e-9), n)]
    assert any("+1.01 %" in ln for ln in info_lines(cfg))
    assert any("35 layers at delta = 12.861 mm" in ln for ln in info_lines(cfg))


def test_same_fill_deltas_keep_every_block_as_this_lattice_fills_it():
    """At dx 3.96 mm the 0.17 m column fills 0.1704 m; 2.78 mm fills H in whole layers but the column 0.1698 m,
    so only dx / 2 and dx / 3 keep the dam break; the 0.24 m column at 3.96 mm (0.2418 m) keeps at neither."""
    from distsph.cli import info_lines
    from distsph.geometry import count_particles, filled_extents, same_fill_deltas

    cfg = load_case(ROOT / "cases" / "solitary_e_2d_wide.toml", ["resolution.delta=0.0173205"])
    found = same_fill_deltas(cfg)
    assert [n for _, n, _ in found] == [52, 78]  # 26 layers of H at this delta
    for d, n, p in found:
        finer = load_case(ROOT / "cases" / "solitary_e_2d_wide.toml", [f"resolution.delta={d!r}"])
        assert finer.dx == pytest.approx(cfg.dx * 26 / n, rel=1e-12) and count_particles(finer) == p
        assert filled_extents(finer) == pytest.approx(filled_extents(cfg), rel=1e-3)
    middle = load_case(ROOT / "cases" / "solitary_e_2d_wide.toml", ["resolution.delta=0.01216567"])
    assert filled_extents(middle)[0] == pytest.approx(0.103, rel=1e-4)  # whole layers of H...
    assert abs(filled_extents(middle)[2] / filled_extents(cfg)[2] - 1) > 3e-3  # ...another column
    assert all(abs(d - 0.01216567) > 1e-6 for d, _, _ in found)
    assert any("8.6602 mm (52 layers, 268,068 particles)" in ln for ln in info_lines(cfg))
    tall = load_case(ROOT / "cases" / "solitary_f_2d_soft.toml", ["resolution.delta=0.0173205"])
    assert same_fill_deltas(tall) == []
    assert any(ln.startswith("same fill       none between 0.3 delta") for ln in info_lines(tall))


def test_same_fill_of_a_fitted_case_fits_each_candidate_from_the_case_length():
    """fit_length moves the wall by its own amount at each dx (20.13014 m at 3.815 mm, 20.12824 m at 1.91 mm),
    so the same fill search asks the case at each delta: series C's larger column at half the dx is the
    fr05h24_2d_long run (574,650 particles, one dam break), not the 3.815 mm lattice's wall at 1.91 mm."""
    from distsph.cli import info_lines
    from distsph.geometry import count_particles, filled_extents, same_fill_deltas

    case = ROOT / "cases" / "solitary_f_2d_soft_long.toml"
    cfg = load_case(case, ["resolution.delta=0.01667411", "domain.fit_length=true"])
    found = same_fill_deltas(cfg)
    assert [(round(d, 7), n, p) for d, n, p in found][0] == (0.0083371, 54, 574650)
    finer = load_case(case, [f"resolution.delta={found[0][0]!r}", "domain.fit_length=true"])
    assert finer.domain.length == pytest.approx(20.12824, abs=2e-5) and cfg.domain.length > 20.1301
    assert count_particles(finer) == 574650
    assert filled_extents(finer) == pytest.approx(filled_extents(cfg), rel=1e-3)
    assert any("8.3371 mm (54 layers, 574,650 particles)" in ln for ln in info_lines(cfg))


def test_width_report_gives_the_blocks_rounded_x_extent():
    """The 0.13 m column takes 44 lattice columns of dx = 2.97 mm, 0.1308 m; distsph info says so."""
    from distsph.cli import info_lines
    from distsph.geometry import width_report

    cfg = load_case(ROOT / "cases" / "solitary_e_2d_wide.toml", ["resolution.delta=0.0129904"])
    (channel, channel_filled), (column, filled) = width_report(cfg)
    assert (channel, column) == (10.0, pytest.approx(0.13, rel=1e-12))
    assert filled == pytest.approx(44 * cfg.dx, rel=1e-12) and filled > column
    assert abs(channel_filled - channel) <= cfg.dx
    assert any(ln.startswith("filled widths") and "0.1308 m (+0.61 %)" in ln for ln in info_lines(cfg))


@pytest.mark.parametrize("case", ["solitary_e_2d_wide.toml", "solitary_e_2d_wide_long.toml"])
def test_the_whole_layer_lattices_fill_one_dam_break_in_either_channel(case):
    """At dx 3.96 and 1.98 mm the depth and column fill the same levels and widths (a resolution series of one
    experiment); the long channel's 19.999 m of ambient water keeps the column at 33 cells of 3.96 mm."""
    from distsph.geometry import fill_report, width_report

    fills, coarse = [], load_case(ROOT / "cases" / case, ["resolution.delta=0.0173205"])
    for delta in ("0.0173205", "0.00866025"):
        cfg = load_case(ROOT / "cases" / case, [f"resolution.delta={delta}"])
        fills.append([got for _, got in fill_report(cfg)] + [width_report(cfg)[1][1]])
    assert fills[0] == pytest.approx(fills[1], abs=1e-9)
    assert fills[0][2] == pytest.approx(33 * coarse.dx, rel=1e-12)


def test_the_larger_columns_long_channel_fills_the_same_depth_and_column_width():
    """cases/solitary_f_2d_soft_long.toml at dx 3.96, 2.78 and 1.98 mm: H = 0.103 m and the 0.1308 m column
    (33 cells of 3.96 mm) in every lattice; only the 0.24 m column height is rounded to a different layer."""
    from distsph.geometry import fill_report, width_report

    got = []
    for delta in ("0.0173205", "0.01216567", "0.00866025"):
        cfg = load_case(ROOT / "cases" / "solitary_f_2d_soft_long.toml", [f"resolution.delta={delta}"])
        (_, depth), (_, column) = fill_report(cfg)
        got.append((depth, width_report(cfg)[1][1], column))
    assert [g[0] for g in got] == pytest.approx([0.103] * 3, rel=6e-4)
    assert [g[1] for g in got] == pytest.approx([got[0][1]] * 3, rel=4e-4)
    assert [g[2] for g in got] == pytest.approx([0.2418, 0.2394, 0.2398], abs=1e-4)  # the runs file's comment


@pytest.mark.parametrize("case, walls", [("default.toml", '["x_min", "x_max", "z_min", "y_min"]'),
                                         ("solitary_e_2d.toml", '["y_max"]')])
def test_a_y_wall_is_refused_as_not_implemented(case, walls):
    """y walls are in no kernel's geometry (the 3D slab is periodic in y, a 2D case has no y): one message
    that says so, listing the walls a case may name (the keys table lists those alone)."""
    with pytest.raises(ConfigError, match=r"'physics\.walls' = \[.*'y_(min|max)'\]: y walls are not implemented "
                       r"\(y is the 3D slab's periodic axis, and a 2D case has no y\); choose from x_min, x_max, "
                       r"z_min, z_max$"):
        load_case(ROOT / "cases" / case, [f"physics.walls={walls}"])


def test_readme_lists_every_case_key():
    """The README's case-file reference is the schema's own description (no key undocumented)."""
    from conftest import ROOT
    from distsph.config import describe_schema

    readme = (ROOT / "README.md").read_text()
    for row in describe_schema().splitlines()[2:]:
        assert row in readme, f"README.md case-key table is stale; missing row: {row}"


@pytest.mark.parametrize("diffusion,model,walls,warned", [("molteni", "penalty", ["z_min"], True),
                                                          ("molteni", "mirror", ["z_min"], False),
                                                          ("molteni", "penalty", [], False),
                                                          ("renormalized", "penalty", ["z_min"], False),
                                                          ("off", "mirror", ["z_min"], False),
                                                          ("off", "mirror0", ["z_min"], True),
                                                          ("off", "penalty", ["z_min"], False),
                                                          ("renormalized", "mirror0", ["z_min"], True),
                                                          ("renormalized", "mirror0", [], False)])
def test_measured_failures_are_advised_against(diffusion, model, walls, warned):
    """Molteni with penalty walls, and mirrored walls without the backstop ("mirror0"): measured to collapse."""
    cfg = tank(physics={"density_diffusion": diffusion, "wall_model": model.rstrip("0"), "walls": walls},
               walls={"mirror_contact": 0.0 if model == "mirror0" else 0.15})
    notes = cfg.advisories()
    assert bool(notes) == warned
    assert all(("physics.wall_model" in n or "walls.mirror_contact" in n) and "collapsed" in n for n in notes)
    assert any('"molteni" with penalty walls' in n for n in notes) == (warned and model == "penalty")


@pytest.mark.parametrize("neighbours,model,warned", [(20, "penalty", False), (30, "penalty", False),
                                                    (40, "penalty", True), (60, "penalty", True),
                                                    (60, "mirror", False)])
def test_a_wide_kernel_with_penalty_walls_is_advised_against(neighbours, model, warned):
    """h/dx above 1.1 (2D: N > 34) with penalty walls: measured to collapse (docs/results/wide_kernel/)."""
    cfg = tank(domain={"length": 0.3, "height": 0.3, "n_y": 1, "dimension": 2}, physics={"periodic": [],
               "wall_model": model}, resolution={"neighbours": neighbours})
    notes = [n for n in cfg.advisories() if n.startswith("h/dx")]
    assert bool(notes) == warned
    assert all(f"resolution.neighbours = {neighbours}" in n and "collapsed" in n for n in notes)


@pytest.mark.parametrize("viscosity,alpha,warned", [("off", 0.01, False), ("off", 0.05, True),
                                                    ("artificial", 0.05, False)])
def test_an_alpha_without_the_viscosity_is_named(viscosity, alpha, warned):
    """physics.alpha changed while physics.viscosity is off does nothing: the start-up log says so."""
    cfg = tank(physics={"viscosity": viscosity, "alpha": alpha})
    notes = [n for n in cfg.advisories() if "physics.alpha" in n]
    assert bool(notes) == warned
    assert all(f"physics.alpha = {alpha:g} has no effect" in n for n in notes)


@pytest.mark.parametrize("over,said", [
    ({"physics": {"density_diffusion": "off", "xi": 0.5}}, "physics.xi = 0.5 has no effect"),
    ({"physics": {"sound_speed": 20.0, "mach": 0.05}}, "physics.mach = 0.05 has no effect"),
    ({"physics": {"wall_model": "mirror"}, "walls": {"contact": 0.3}}, "walls.contact = 0.3 has no effect"),
    ({"physics": {"xi": 0.0}}, "physics.xi = 0: the density diffusion term is zero, so it is not run"),
    ({"output": {"gauges": [0.1], "sample_interval": 0.0}}, "this run records no gauge"),
    ({"physics": {"wall_model": "mirror"}, "walls": {"mirror_contact": 0.0, "stiffness": 2.0}},
     "walls.stiffness = 2 has no effect: no penalty spring acts"),
    ({"physics": {"walls": []}, "walls": {"damping": 1.0}}, "walls.damping = 1 has no effect"),
])
def test_a_key_the_case_does_not_read_is_named(over, said):
    assert [n for n in tank(**over).advisories() if said in n]
    assert not [n for n in tank().advisories() if said.split(" = ")[0] in n]


def test_a_zero_xi_runs_no_diffusion(wp):
    """xi = 0 gave the undiffused scheme at the renormalised one's cost (its gradient pass and pair term)."""
    from distsph.decomp.distributor import Distributor
    from distsph.solver import Solver

    assert Solver(tank(), Distributor(), "cpu").k_grad is not None
    assert Solver(tank(physics={"xi": 0.0}), Distributor(), "cpu").k_grad is None


@pytest.mark.parametrize("hdf5,interval,gauges,warned", [(False, 0.033, [], True), (False, 0.0, [0.1], True),
                                                          (False, 0.0, [], False), (True, 0.033, [0.1], False)])
def test_samples_without_run_h5_are_named(hdf5, interval, gauges, warned):
    """The surface samples and gauges go only to run.h5: output.hdf5 = false with them on keeps none, said."""
    cfg = tank(output={"hdf5": hdf5, "sample_interval": interval, "gauges": gauges})
    notes = [n for n in cfg.advisories() if n.startswith("output.hdf5 = false")]
    assert bool(notes) == warned


@pytest.mark.parametrize("path", sorted((ROOT / "cases").glob("*.toml")), ids=lambda p: p.name)
def test_every_shipped_case_loads(path):
    """A case file in cases/ that no longer validates (a renamed key, a range) fails here, not on a GPU."""
    cfg = load_case(path)
    assert cfg.dx > 0 and cfg.fluid


@pytest.mark.parametrize("column,viscosity", [("e", "off"), ("f", "artificial")])
def test_the_wide_cases_keep_the_particles_and_widen_the_kernel(column, viscosity):
    """solitary_{e,f}_2d_wide: the lattice of solitary_{e,f}_2d (same dx) with h/dx 1.46 instead of 0.84;
    the breaking column (f) names the artificial viscosity, the other runs without it."""
    from distsph.geometry import count_particles

    narrow = load_case(ROOT / "cases" / f"solitary_{column}_2d.toml")
    wide = load_case(ROOT / "cases" / f"solitary_{column}_2d_wide.toml")
    assert wide.dx == pytest.approx(narrow.dx, rel=1e-5)
    assert count_particles(wide) == count_particles(narrow)
    assert narrow.h / narrow.dx == pytest.approx(0.84, abs=0.01)
    assert wide.h / wide.dx == pytest.approx(1.46, abs=0.01)
    assert wide.physics.wall_model == "mirror"
    assert (narrow.physics.viscosity, wide.physics.viscosity) == ("off", viscosity)


@pytest.mark.parametrize("column,flat", [("e", "solitary_e_2d_wide.toml"), ("f", "solitary_f_2d_soft.toml")])
def test_the_slab_wide_cases_sit_on_the_2d_wide_lattice(column, flat):
    """solitary_{e,f}_wide: the slab one particle wide at N = 350 has the dx, the h/dx and the particle count of
    the 2D wide case (N = 60), and its measured scheme: mirrored walls, M = 0.025, CFL 0.4, the softened step."""
    from distsph.geometry import count_particles

    slab = load_case(ROOT / "cases" / f"solitary_{column}_wide.toml")
    plane = load_case(ROOT / "cases" / flat)
    assert (slab.dim, slab.domain.n_y, plane.dim) == (3, 1, 2)
    assert slab.dx == pytest.approx(plane.dx, rel=2e-4)
    assert slab.h / slab.dx == pytest.approx(plane.h / plane.dx, rel=2e-3)
    assert count_particles(slab) == count_particles(plane)
    assert slab.physics.wall_model == "mirror" and "y" in slab.physics.periodic
    assert (slab.physics.mach, slab.time.cfl, slab.time.closing_softening) == (0.025, 0.4, 0.01)


def test_a_column_crowded_against_the_right_hand_wall_is_reported_with_the_length_that_fits():
    """cases/soliton_2d_cpu.toml: 505 columns of 7.93 mm in the 4 m tank leave the last 0.13 dx from the
    wall x = L (0.5 dx at x = 0); the note names the gap, the mirror images and the length that fits, and at
    that length (and in a tank that fits within a quarter dx) there is no note."""
    from distsph.cli import info_lines
    from distsph.geometry import x_wall_gaps

    case = ROOT / "cases" / "soliton_2d_cpu.toml"
    crowded = load_case(case, ["physics.wall_model=mirror"])
    gaps = {name: gap for _, name, _, gap in x_wall_gaps(crowded)}
    assert gaps["x_min"] == pytest.approx(0.5) and gaps["x_max"] == pytest.approx(0.127, abs=1e-3)
    notes = [n for n in crowded.advisories() if "outermost column" in n]
    assert len(notes) == 1 and "0.13 dx from the wall x_max" in notes[0]
    assert "0.25 dx from their own mirror images, inside the backstop spring" in notes[0]
    fit = float(notes[0].split("domain.length = ")[1].split(" m")[0])
    assert fit == pytest.approx(505 * crowded.dx, rel=1e-6)
    fitted = load_case(case, ["physics.wall_model=mirror", f"domain.length={fit!r}"])
    assert not [n for n in fitted.advisories() if "outermost column" in n]
    assert dict((name, round(g, 3)) for _, name, _, g in x_wall_gaps(fitted)) == {"x_min": 0.5, "x_max": 0.5}
    assert any(ln.startswith("wall columns") and "x_max 0.13 dx" in ln for ln in info_lines(crowded))
    penalty = load_case(case)  # the case's own penalty walls: the spring acts from the start
    assert any("penalty spring (walls.contact = 0.5 dx) pushes it" in n for n in penalty.advisories())
    wide_gap = load_case(ROOT / "cases" / "solitary_c.toml")
    assert any("a gap of 0.34 dx more" in n for n in wide_gap.advisories())


def test_fit_length_moves_the_back_wall_to_half_a_dx_and_keeps_every_particle():
    """domain.fit_length: series C's larger column at dx 1.91 mm leaves 0.90 dx; fitted, L = 20.12824 m (the
    f* runs lines' length), the column block ends there, 0.5 dx at both walls, the same particles; a fitted
    config written out and read back is unchanged; a block that would not fit names the key."""
    from distsph.config import config_from_dict
    from distsph.geometry import count_particles, x_wall_gaps

    case = ROOT / "cases" / "solitary_f_2d_soft_long.toml"
    as_run = load_case(case, ["resolution.delta=0.00833706"])
    fitted = load_case(case, ["resolution.delta=0.00833706", "domain.fit_length=true"])
    assert {n: round(g, 2) for _, n, _, g in x_wall_gaps(as_run)} == {"x_min": 0.5, "x_max": 0.9}
    assert {n: round(g, 6) for _, n, _, g in x_wall_gaps(fitted)} == {"x_min": 0.5, "x_max": 0.5}
    assert fitted.domain.length == pytest.approx(20.12824, abs=5e-6) and fitted.fluid[1].x[1] == fitted.domain.length
    assert fitted.fluid[0].x == as_run.fluid[0].x and count_particles(fitted) == count_particles(as_run) == 574650
    again = config_from_dict(tomllib.loads(fitted.to_toml()))
    assert again.as_dict() == fitted.as_dict()  # exactly: a study compares a run's config.toml with its case
    for delta in ("0.0173205", "0.00866025"):  # refitted, these moved by an ulp (the study refused its own run)
        first = load_case(ROOT / "cases" / "solitary_e_2d_wide_long.toml",
                          [f"resolution.delta={delta}", "domain.fit_length=true"])
        assert config_from_dict(tomllib.loads(first.to_toml())).as_dict() == first.as_dict(), delta
    assert not [n for n in fitted.advisories() if "outermost column" in n]
    assert "domain.fit_length = true sets it" in [n for n in as_run.advisories() if "outermost column" in n][0]
    soliton = load_case(ROOT / "cases" / "soliton_2d_cpu.toml", ["domain.fit_length=true"])
    assert soliton.domain.length == pytest.approx(505 * soliton.dx, rel=1e-9)  # 0.13 dx -> 0.5 dx: longer
    with pytest.raises(ConfigError, match="domain.fit_length: the fitted domain.length = .* does not hold"):
        load_case(case, ["resolution.delta=0.00833706", "domain.fit_length=true", "fluid.1.x=[19.999, 20.129]",
                         "domain.length=20.1291"])


@pytest.mark.parametrize("x0, end, share", [(4.0, "4", 100), (0.3, "0", 41)])
def test_a_soliton_cut_by_its_blocks_end_is_advised_against(x0, end, share):
    """A soliton whose profile stands above 5 % of A at an end of its block starts a cut wave: named, with its
    height there and the room to leave; the shipped soliton cases are not."""
    case = ROOT / "cases" / "soliton_2d_cpu.toml"
    notes = [n for n in load_case(case, [f"fluid.0.soliton=[{x0}, 0.02]"]).advisories() if "soliton" in n]
    assert notes == [f"fluid block 0: its soliton at x0 = {x0:g} m is cut by the block's end x = {end} m, where it "
                     f"stands {share} % of A = 0.02 m: set x0 at least 0.643 m from each end (its elevation there "
                     "5 % of A)"]
    for shipped in ("soliton_2d.toml", "soliton_2d_cpu.toml"):
        assert not [n for n in load_case(ROOT / "cases" / shipped).advisories() if "soliton" in n]


def test_info_estimates_memory_by_precision():
    """distsph info's bytes per particle follow numerics.precision (a float64 scalar doubles v, drho, mass, G
    and the integrator's fields: 260 B against 164 B; the CPU state measured 195 against 122 B, 1.60 times)."""
    from distsph.cli import info_lines

    def per_particle(precision):
        cfg = load_case(ROOT / "cases" / "default.toml", [f'numerics.precision="{precision}"'])
        (line,) = [ln for ln in info_lines(cfg) if ln.startswith("memory ")]
        return int(line.split("(~")[1].split(" B/particle")[0])

    assert per_particle("float32") == 164 and per_particle("float64") == 260


def test_a_lattice_too_coarse_for_its_blocks_is_advised_against():
    """A block filled more than 10 % off its asked top or width (a 0.5 m delta in a 0.8 m tank: 4 particles,
    the ambient water's top at +90 %) is named, with the setting to lower; the tests' dam break is not."""
    from helpers import dam_break

    notes = [n for n in dam_break(resolution={"delta": 0.5}).advisories() if "too coarse" in n]
    assert len(notes) == 2, notes
    assert notes[0].startswith("fluid block 0: the lattice (dx = 195.6 mm) fills its height as 0.1956 m against "
                               "the asked 0.103 m (+89.9 %) and its width as 0.5867 m against the asked 0.67 m")
    assert notes[1].startswith("fluid block 1:") and "resolution.delta = 0.5 m is too coarse" in notes[1]
    assert not [n for n in dam_break().advisories() if "too coarse" in n]
    from distsph.cli import info_lines  # distsph info says it before a run is started

    said = [ln for ln in info_lines(dam_break(resolution={"delta": 0.5})) if ln.startswith("advisory        ")]
    assert [ln.split(None, 1)[1] for ln in said if "too coarse" in ln] == notes


def test_a_block_is_judged_by_its_height_and_the_case_files_width():
    """A block 1 mm thick raised 50 mm fills a 7.8 mm layer (its top only +7 %); a column 0.13 m wide in a
    3 m tank at dx 14.4 mm fills 0.144 m (+10.8 %), which fit_length's moved end showed as +4.7 %."""
    thin = load_case(ROOT / "cases" / "still_water.toml", ["fluid.0.z=[0.05, 0.051]"])
    assert [n for n in thin.advisories() if "fills its height as 0.007823 m against the asked 0.001 m" in n]
    case = ["domain.length=3.0", "fluid.0.x=[0.0, 2.87]", "fluid.1.x=[2.87, 3.0]", "resolution.delta=0.0409",
            "output.gauges=[1.0]"]
    for fit in ("false", "true"):
        cfg = load_case(ROOT / "cases" / "solitary_e.toml", case + [f"domain.fit_length={fit}"])
        assert [n for n in cfg.advisories() if "fluid block 1" in n and "its width as 0.144 m against the asked "
                "0.13 m (+10.8 %)" in n], fit


@pytest.mark.parametrize("level", ["nan", "inf", "0.05", "-0.1", "1e9", "0.4001"])
def test_a_block_level_must_be_finite_and_above_its_bottom(level):
    """nan and inf ran and lost every particle at the first step (exit 3); a level at or below the bottom
    (here z = [0.05, 0.15]) starts the block under tension; one above the tank's top (0.4 m; 1e9 m ran,
    with two advisories) starts it under the pressure of water that is not there."""
    with pytest.raises(ConfigError, match=r"'fluid\[1\]\.level' = .*: must be a height in metres above "
                                          r"the block's bottom z = 0.05 m and at most domain.height = 0.4 m"):
        load_case(ROOT / "cases" / "default.toml", ["fluid.1.z=[0.05, 0.15]", f"fluid.1.level={level}"])


def test_blocks_that_do_not_start_as_asked_are_advised():
    """A level off its block's filled top, a block partly or wholly inside an earlier one (the first block
    wins), and physics.depth off the ambient water: each runs, and each gets a note naming it."""
    def notes(*sets):
        return load_case(ROOT / "cases" / "default.toml", list(sets)).advisories()

    assert any(n.startswith("fluid block 1: level = 0.35 m stands 0.107 m above its filled top 0.2425 m")
               for n in notes("fluid.1.level=0.35"))
    assert any(n.startswith("fluid block 1: level = 0.2 m stands 0.0425 m below") for n in notes("fluid.1.level=0.2"))
    assert not any("level =" in n for n in notes("fluid.1.level=0.24"))  # within dx of its top: as asked
    part = [n for n in notes("fluid.0.x=[0.0, 2.0]") if "overlaps" in n]
    assert part == [part[0]] and part[0].startswith("fluid block 1 overlaps block 0: 221 of its 527 lattice points "
                                                    "are theirs (the first block wins)")
    inside = [n for n in notes("fluid.1.x=[1.0, 1.5]", "fluid.1.z=[0.0, 0.05]") if "overlaps" in n]
    assert inside and inside[0].startswith("fluid block 1 overlaps block 0: all its lattice points are theirs")
    deep = [n for n in notes("physics.depth=0.3") if n.startswith("physics.depth")]
    assert deep and "is 195 % off the still level 0.1017 m of the lowest block on the bottom" in deep[0]
    assert "it sets c_s = sqrt(g H) / M" in deep[0]
    set_cs = [n for n in notes("physics.depth=0.3", "physics.sound_speed=20") if n.startswith("physics.depth")]
    assert set_cs and "c_s = 20 m/s is physics.sound_speed's" in set_cs[0] and "sqrt(g H)" not in set_cs[0]


def test_no_shipped_case_has_a_block_or_depth_note():
    for case in sorted((ROOT / "cases").glob("*.toml")):
        said = [n for n in load_case(case).advisories() if "overlaps" in n or "level =" in n
                or n.startswith("physics.depth")]
        assert not said, (case.name, said)


@pytest.mark.parametrize("key, value, said", [
    ("physics.periodic", '["x"]', r"'physics\.periodic' = \['x'\]: 'x' is not allowed \(choose from y\)"),
    ("physics.walls", '["x_min", "top"]', r"'physics\.walls' = .*: 'top' is not allowed \(choose from x_min"),
    ("physics.walls", '["x_min", "x_min"]', r"'physics\.walls' = .*: items must be distinct"),
])
def test_a_list_key_names_the_item_it_refuses(key, value, said):
    """An unknown item was told "items must be distinct" though the items were distinct."""
    with pytest.raises(ConfigError, match=said):
        load_case(ROOT / "cases" / "default.toml", [f"{key}={value}"])


def test_fluid_written_as_one_table_is_named(tmp_path):
    with pytest.raises(ConfigError, match=r"'fluid' is written as one table, \[fluid\]: write each block as "
                                          r"\[\[fluid\]\]"):
        load_case(_write(tmp_path, "[domain]\nlength = 1.0\n[fluid]\nx = [0.0, 1.0]\nz = [0.0, 0.1]\n"))
    with pytest.raises(ConfigError, match=r"at least one \[\[fluid\]\] block is required \(got 3\)"):
        load_case(_write(tmp_path, "fluid = 3\n[domain]\nlength = 1.0\n", "three.toml"))


def test_an_output_interval_past_time_end_is_advised():
    cfg = load_case(ROOT / "cases" / "default.toml", ["output.sample_interval=2", "output.checkpoint_interval=1.5"])
    notes = [n for n in cfg.advisories() if "is longer than time.end" in n]
    assert notes == ["output.sample_interval = 2 s is longer than time.end = 1 s: the run writes surface samples "
                     "only at t = 0",
                     "output.checkpoint_interval = 1.5 s is longer than time.end = 1 s: the run writes no "
                     "interval checkpoint (only output.checkpoint_wall's and the one at its end)"]
    assert not [n for n in load_case(ROOT / "cases" / "default.toml").advisories() if "longer than" in n]


def test_the_fit_hint_says_where_fit_length_cannot_set_the_length():
    """The default case in 2D at delta = 30 mm: the length that fits (1.997517 m) is short of its column's end
    (2.0 m, not at L = 2.002627 m, so fitting does not move it): the hint says fit_length refuses it, not that
    fit_length sets it (it was exit 2 when tried)."""
    sets = ["domain.dimension=2", "physics.periodic=[]", "resolution.neighbours=20", "resolution.delta=0.03"]
    notes = [n for n in load_case(ROOT / "cases" / "default.toml", sets).advisories() if "x_max" in n]
    assert notes and "1.997517 m fits this lattice, but domain.fit_length = true cannot set it here" in notes[0]
    assert "'fluid[1].x' = [1.87, 2.0]" in notes[0]
    with pytest.raises(ConfigError, match="does not hold the case"):
        load_case(ROOT / "cases" / "default.toml", sets + ["domain.fit_length=true"])


@pytest.mark.parametrize("case, extra", [("solitary_e_2d.toml", []), ("default.toml", ["resolution.support=2.5"])])
def test_the_papers_kernel_constant_is_3d_at_delta_over_h_3_only(case, extra):
    """physics.kernel_normalization = "paper" is the paper's 3D constant at q = 3: in 2D it has the wrong
    units (W 85 times too large, its integral 0.564) and at q = 2.5 it is 0.95 % off; both ran unrefused."""
    with pytest.raises(ConfigError, match=r"'physics\.kernel_normalization' = 'paper': .* use 'exact'$"):
        load_case(ROOT / "cases" / case, ['physics.kernel_normalization="paper"', *extra])
    assert load_case(ROOT / "cases" / "default.toml",
                     ['physics.kernel_normalization="paper"']).physics.kernel_normalization == "paper"


def test_a_case_beyond_int32_ids_is_refused(monkeypatch):
    """A case whose ids would wrap is refused; distsph info of one that fits names a finer same-fill delta
    beyond the ids as such (it refused the case itself)."""
    from distsph import geometry
    from distsph.cli import info_lines

    cfg = tank()
    n = geometry.count_particles(cfg)
    monkeypatch.setattr(geometry, "MAX_PARTICLES", n)
    geometry.build_particles(cfg)  # ids 0 to n - 1: exactly the limit fits
    monkeypatch.setattr(geometry, "MAX_PARTICLES", n - 1)
    for build in (geometry.count_particles, geometry.build_particles):
        with pytest.raises(ConfigError, match="global ids are int32"):
            build(cfg)
    monkeypatch.undo()
    default = load_case(ROOT / "cases" / "still_water.toml")  # same-fill deltas at 2,450 particles and on
    monkeypatch.setattr(geometry, "MAX_PARTICLES", geometry.count_particles(default))
    (same,) = [ln for ln in info_lines(default) if ln.startswith("same fill")]
    assert "particles int32 ids hold" in same, same


def test_config_toml_keeps_any_string_the_loader_takes(tmp_path):
    """A description over lines, with a tab, a control character, quotes and a backslash round-trips."""
    case = tmp_path / "c.toml"
    case.write_text(f'extends = "{(ROOT / "cases" / "still_water.toml").as_posix()}"\n'
                    '[case]\ndescription = """two\nlines\twith "quotes", \\\\ and \\u0001 \\u007f é"""\n')
    cfg = load_case(case)
    assert "\n" in cfg.case.description and "\x01" in cfg.case.description
    again = tomllib.loads(cfg.to_toml())
    assert again["case"]["description"] == cfg.case.description


@pytest.mark.parametrize("override", ["fluid.0.z=[0.0, 0.001]", "fluid.0.z=[0.2, 0.201]", "resolution.delta=1"])
def test_a_block_that_holds_no_particle_is_refused(override):
    """A block on the bottom too thin for a layer divided by zero in the start-up notes (exit 1); one off the
    bottom ran into a non-finite first step (exit 3)."""
    with pytest.raises(ConfigError, match=r"fluid\[0\] .* holds no particle at dx = .*resolution.delta"):
        load_case(ROOT / "cases" / "still_water.toml", [override])


@pytest.mark.parametrize("item,said", [
    ('case.name="abc', "'\"abc' is not a TOML value"),  # was the string '"abc', a run folder runs/"abc
    ("output.gauges=[0.1, 0.2", "is not a TOML value"),
    ("case.name=123", "expected a string (quoted where it reads as a number or boolean; with --set, inside the "
                      "shell's quotes: --set 'case.name=\"...\"')"),
    ("case.description=[draft] first try", "a string that starts so is quoted whole, in the shell's quotes too: "
                                           "--set 'case.description=\"...\"'"),
    ("output.vtk=True", "expected true or false (TOML's, lower case)"),
    ("output.gauges=[0.1, 0.2, 0.1]", "'output.gauges' lists x = 0.1 m more than once"),
])
def test_a_set_value_that_is_not_what_it_looks_like_is_refused(item, said):
    with pytest.raises(ConfigError) as err:
        load_case(ROOT / "cases" / "still_water.toml", [item])
    assert said in str(err.value)
    assert load_case(ROOT / "cases" / "still_water.toml", ["case.name=abc"]).case.name == "abc"  # a bare word


def test_a_bare_set_word_loses_the_spaces_around_it_and_a_quoted_one_keeps_them():
    """--set 'case.name= abc' named the run folder ' abc' (the run printed runs/ abc)."""
    case = ROOT / "cases" / "still_water.toml"
    assert load_case(case, ["case.name= abc "]).case.name == "abc"
    assert load_case(case, ["case.description= a  draft  "]).case.description == "a  draft"
    assert load_case(case, ['case.description=" a draft"']).case.description == " a draft"
