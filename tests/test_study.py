"""`distsph study`: the CI-sized still-water study end to end, resume, bad specs, failures.

The module fixture runs studies/quick_still.toml once (6 CPU runs of ~6 s on
an idle core); the resume test, which changes that study folder, comes last.
"""

import csv
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT
from distsph import cli, study
from distsph.config import load_case
from distsph.schema import ConfigError

QUICK = ROOT / "studies" / "quick_still.toml"
METRIC_COLUMNS = study.METRICS["still_water"]


def _study_cli(*args):
    return subprocess.run([sys.executable, "-m", "distsph.cli", "study", *map(str, args)], capture_output=True,
                          text=True, cwd=ROOT, env=study.child_env(), timeout=900)


def _rows(out):
    with open(out / "study.csv", newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("study") / "quick"
    start = time.perf_counter()
    proc = _study_cli(QUICK, "--out", out)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return {"out": out, "proc": proc, "seconds": time.perf_counter() - start}


def _settings(row):
    return row["physics.density_diffusion"], row["numerics.precision"]


def test_one_row_per_point_with_finite_metrics(quick):
    rows, out = _rows(quick["out"]), quick["out"]
    assert [int(r["point"]) for r in rows] == list(range(6))
    settings = {_settings(r) for r in rows}
    assert settings == {(d, p) for d in ("renormalized", "molteni", "off") for p in ("float32", "float64")}
    for r in rows:
        assert r["status"] == "ok", r["message"]
        config = (out / f"point_{r['point']}" / "config.toml").read_text()
        diffusion, precision = _settings(r)
        assert f'density_diffusion = "{diffusion}"' in config and f'precision = "{precision}"' in config
        for key in METRIC_COLUMNS + ("particle_steps", "run_wall_s", "psteps_per_s", "wall_s", "peak_rss_mib"):
            assert math.isfinite(float(r[key])), (r["point"], key, r[key])
        assert float(r["particle_steps"]) > 0 and float(r["peak_rss_mib"]) > 50
        assert float(r["psteps_per_s"]) == pytest.approx(float(r["particle_steps"]) / float(r["run_wall_s"]))
    by = {_settings(r): float(r["p_err_max"]) for r in rows}
    for p in ("float32", "float64"):  # the axis reaches the solver: no diffusion, noisier pressure
        assert by[("off", p)] > 2 * by[("renormalized", p)]


def _log_energies(log_text):
    """(mass [kg], KE + PE [J]) of the first and the last output line of a run's log.txt."""
    pat = re.compile(r"output t = \S+ s step \d+: N = \d+, mass = (\S+) kg.*KE = (\S+) J, PE = (\S+) J")
    found = [tuple(map(float, m.groups())) for m in pat.finditer(log_text)]
    assert len(found) >= 2
    (m0, k0, p0), (_, k1, p1) = found[0], found[-1]
    return m0, k0 + p0, k1 + p1


def test_still_water_drifts_agree_with_the_solver_log(quick):
    """Masses rebuilt as density(t=0) dx^3 and KE + PE from the snapshots match the solver's own sums."""
    from distsph.config import load_case

    for r in _rows(quick["out"]):
        run_dir = quick["out"] / f"point_{r['point']}"
        m_log, e0_log, e1_log = _log_energies((run_dir / "log.txt").read_text())
        _, snaps = study.read_snapshots(run_dir)
        dx = load_case(run_dir / "config.toml").dx
        assert (snaps[0]["density"] * dx**3).sum() == pytest.approx(m_log, rel=2e-6)
        drift = float(r["energy_drift"])
        assert drift == pytest.approx((e1_log - e0_log) / e0_log, rel=0.02, abs=2e-5)
        assert abs(drift) > 1e-5 and float(r["mass_drift"]) == 0.0


def test_markdown_table_and_plot_are_written(quick):
    table = quick["proc"].stdout.strip()
    lines = table.splitlines()
    assert lines[0].startswith("| point | density_diffusion | precision |") and len(lines) == 2 + 6
    assert table in (quick["out"] / "study.md").read_text()
    png = (quick["out"] / "pareto.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000


def test_pareto_front_is_non_empty_and_non_dominated(quick):
    rows = _rows(quick["out"])
    pts = [(float(r["run_wall_s"]), abs(float(r["p_err_max"])), r["pareto"] == "True") for r in rows]

    def dominated(c, e):
        return any(c2 <= c and e2 <= e and (c2 < c or e2 < e) for c2, e2, _ in pts)

    assert any(on for _, _, on in pts)
    for c, e, on in pts:
        assert on != dominated(c, e), (c, e, on)
    starred = [ln for ln in quick["proc"].stdout.splitlines()[2:] if ln.rstrip().endswith("| * |")]
    assert len(starred) == sum(on for _, _, on in pts)


def test_pareto_front_function():
    assert study.pareto_front([1, 2, 3, 4, 2], [4, 1, 3, 0.5, 1]) == [0, 1, 3, 4]
    assert study.pareto_front([], []) == []


def test_points_of_grid_and_axis_modes():
    axes = {"a": [1, 2, 3], "b": ["x", "y"]}
    grid = [tuple(p.values.values()) for p in study.make_points(axes, "grid")]
    assert grid == [(1, "x"), (1, "y"), (2, "x"), (2, "y"), (3, "x"), (3, "y")]
    axis = [tuple(p.values.values()) for p in study.make_points(axes, "axis")]
    assert axis == [(1, "x"), (2, "x"), (3, "x"), (1, "y")]


def _spec(tmp_path, body, name="s.toml"):
    path = tmp_path / name
    path.write_text(f'case = "{ROOT / "cases" / "still_water.toml"}"\nmetric = "still_water"\n'
                    f'out = "{tmp_path / "never"}"\n' + body)
    return path


@pytest.mark.parametrize("body, named", [
    ('[axes]\n"physics.nonsense" = [1, 2]\n', "physics.nonsense"),
    ('colour = "red"\n[axes]\n"time.cfl" = [0.2]\n', "colour"),
    ('[axes]\n"time.cfl" = [0.2, 5.0]\n', "time.cfl"),
    ('[axes]\ntime.cfl = [0.2]\n[set]\nphysics.xi = "lots"\n', "physics.xi"),
    ('error = "sigma_II"\n[axes]\n"time.cfl" = [0.2]\n', "error"),
    ('mode = "diagonal"\n[axes]\n"time.cfl" = [0.2]\n', "mode"),
    ('stretch = [4.0, 9.0]\n[axes]\n"time.cfl" = [0.2]\n', "stretch"),
    ('stretch = [9.0]\n[axes]\n"time.cfl" = [0.2]\n', "stretch"),
    ('stretch = ["far", 4.0]\n[axes]\n"time.cfl" = [0.2]\n', "stretch"),
])
def test_bad_spec_is_exit_2_naming_the_key(tmp_path, capsys, body, named):
    code = cli.main(["study", str(_spec(tmp_path, body))])
    err = capsys.readouterr().err.strip()
    assert code == 2 and f"'{named}'" in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "never").exists()


def test_nested_tables_are_dotted_keys(tmp_path):
    body = "[axes.time]\ncfl = [0.2, 0.3]\n[set.time]\nend = 0.05\n[set.output]\ninterval = 0.01\n"
    spec = study.load_spec(_spec(tmp_path, body))
    assert spec.common == ("time.end=0.05", "output.interval=0.01")
    assert [p.values for p in spec.points] == [{"time.cfl": 0.2}, {"time.cfl": 0.3}]


def test_points_that_are_one_run_are_refused(tmp_path, capsys):
    """Walls listed in another order are the same case (one order once loaded); two such points would be
    run twice and tabulated as two."""
    body = '[axes]\n"physics.walls" = [["x_min", "x_max", "z_min"], ["z_min", "x_max", "x_min"]]\n'
    code = cli.main(["study", str(_spec(tmp_path, body))])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "point_1" in err and "same run as point_0" in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "never").exists()
    assert load_case(ROOT / "cases" / "still_water.toml",
                     ["physics.walls=['z_min', 'x_min']"]).physics.walls == ["x_min", "z_min"]


def test_failed_runs_are_recorded_and_do_not_stop_the_study(tmp_path, monkeypatch):
    calls = []

    said = ("[0] stopping: time step collapsed at step 7 (dt = 1e-09 s): particle global id 12 is set by its "
            "approach, global id 13 closes on it at 0.0264 m/s from 0.0117 m (1 dx) away (time.closing_softening "
            "= 0.01 keeps such a pair's step); no checkpoint had been written yet")  # a whole line of 250+ chars

    def failing(spec, point, run_dir, resume=False):
        calls.append(point.index)
        return [sys.executable, "-c", f"import sys; print({said!r}, file=sys.stderr); sys.exit(3)"]

    monkeypatch.setattr(study, "run_command", failing)
    spec = study.load_spec(_spec(tmp_path, '[axes]\n"time.cfl" = [0.2, 0.3]\n[set]\n"time.end" = 0.05\n'
                                     '"output.interval" = 0.01\n'),
                           out=tmp_path / "failing")
    result = study.run_study(spec)
    assert calls == [0, 1] and result["front"] == []
    for r in _rows(spec.out):
        assert r["status"] == "failed" and r["exit_code"] == "3"
        assert r["peak_mem_mib"] == "nan"  # not measured: "n/a" is kept for a run on a GPU
        assert r["message"] == "exit 3, a fault of the run: " + said  # not called a lost particle, not cut
        assert all(math.isnan(float(r[k])) for k in METRIC_COLUMNS)
    assert (spec.out / "pareto.png").stat().st_size > 1000 and "| failed |" in result["table"]
    study.run_study(spec)
    assert calls == [0, 1]  # failed points are not run again ...
    study.run_study(spec, retry_failed=True)
    assert calls == [0, 1, 0, 1]  # ... unless asked


@pytest.mark.parametrize("devices, on_cpu", [("cpu,cpu, then cpu", True), ("cpu", True),
                                             ("cpu,cpu, then cuda:0", False), ("cuda:0,cuda:1", False)])
def test_run_costs_read_a_restarted_runs_devices(tmp_path, devices, on_cpu):
    """/meta devices keeps each session's (hdf5.HISTORY_KEYS): the process RSS is the run's memory only where
    every session ran on CPUs."""
    import h5py

    with h5py.File(tmp_path / "run.h5", "w") as f:
        f.create_group("meta").attrs.update({"devices": devices, "wall_time_s": 2.0, "particle_steps": 4e6,
                                             "n_particles": 100, "steps": 10})
    costs = study.run_costs(tmp_path, 321.0)
    assert costs["devices"] == devices and costs["peak_mem_mib"] == (321.0 if on_cpu else "n/a")


def test_report_only_of_a_folder_that_is_not_there_is_exit_2(tmp_path, capsys):
    """--report-only names the study's folder: a mistyped --out is said, and nothing is written there."""
    from distsph import cli

    spec = _spec(tmp_path, '[axes]\n"time.cfl" = [0.2, 0.3]\n')
    missing = tmp_path / "typo"
    assert cli.main(["study", str(spec), "--out", str(missing), "--report-only"]) == 2
    assert f"study --report-only: no study in {missing} (no such folder" in capsys.readouterr().err
    assert not missing.exists()


def test_changed_settings_do_not_reuse_a_point(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(study, "run_command", lambda *a, **k: [sys.executable, "-c", "raise SystemExit(3)"])
    out = tmp_path / "changed"
    study.run_study(study.load_spec(_spec(tmp_path, '[axes]\n"time.cfl" = [0.2]\n'), out=out))
    code = cli.main(["study", str(_spec(tmp_path, '[axes]\n"time.cfl" = [0.3]\n', "t.toml")), "--out", str(out)])
    assert code == 2 and "point_0.json was made with other settings" in capsys.readouterr().err


FAKE_SOLITARY_RUN = """
import sys
from pathlib import Path
import h5py
from distsph.analysis import synthetic
run_dir, speed, psteps = Path(sys.argv[1]), sys.argv[2], float(sys.argv[3])
speed = speed if speed in ("c1", "c2") else float(speed)
rec = synthetic.soliton_record(amplitude=0.045, amplitude_end=0.031, speed=speed, delta=0.01, dx=0.0039)
run_dir.mkdir(parents=True)
(run_dir / "config.toml").write_text("")
with h5py.File(run_dir / "run.h5", "w") as f:
    s = f.create_group("surface")
    s["x"], s["time"], s["height"] = rec["x"], rec["time"], rec["height"]
    s.attrs.update(rec["attrs"])
    m = f.create_group("meta")
    m.attrs["config_toml"] = ("[resolution]\\ndelta = 0.01\\n[[fluid]]\\nx = [0.0, 10.13]\\nz = [0.0, 0.103]\\n"
                              "[[fluid]]\\nx = [10.0, 10.13]\\nz = [0.0, 0.17]\\n")
    m.attrs.update(particle_steps=psteps, wall_time_s=10.0, n_particles=1000, steps=7, devices="cuda:0")
"""


def test_solitary_metric_on_synthetic_runs(tmp_path, monkeypatch):
    """Fake runs write exact c2 and c1 solitons: sigma_II is ~0 for c2 and the c1-c2 offset for c1."""
    script = tmp_path / "fake_run.py"
    script.write_text(FAKE_SOLITARY_RUN)
    fake = {0.2: ("c2", "2e9"), 0.3: ("c1", "1e9")}  # the exact wave costs more: both on the front
    monkeypatch.setattr(study, "run_command", lambda spec, point, run_dir, resume=False: [
        sys.executable, str(script), str(run_dir), *fake[point.values["time.cfl"]]])
    spec_path = tmp_path / "sol.toml"
    spec_path.write_text(f'case = "{ROOT / "cases" / "solitary_e.toml"}"\nmetric = "solitary"\n'
                         '[axes]\n"time.cfl" = [0.2, 0.3]\n')
    spec = study.load_spec(spec_path, out=tmp_path / "sol")
    result = study.run_study(spec)
    c2, c1 = _rows(spec.out)
    assert c2["status"] == c1["status"] == "ok" and c2["peak_mem_mib"] == "n/a"
    assert float(c2["particle_steps"]) == 2e9 and float(c2["psteps_per_s"]) == 2e8
    assert float(c2["sigma_II"]) < 5e-3 < float(c1["sigma_II"]) and float(c1["rms_c1"]) < 5e-3
    assert int(c2["n_speeds"]) >= 5 and result["front"] == [0, 1]


def test_the_solitary_metric_measures_in_the_specs_stretch(tmp_path, monkeypatch):
    """stretch = [FAR, NEAR] is where the speeds are measured (a shorter one holds fewer), and n_speeds is a
    whole number in study.md; a stretch past a point's tank stops the study before anything runs."""
    script = tmp_path / "fake_run.py"
    script.write_text(FAKE_SOLITARY_RUN)
    monkeypatch.setattr(study, "run_command", lambda spec, point, run_dir, resume=False: [
        sys.executable, str(script), str(run_dir), "c2", "2e9"])
    counts = {}
    for name, stretch in (("paper", ""), ("short", "stretch = [6.0, 4.0]\n")):
        path = tmp_path / f"{name}.toml"
        path.write_text(f'case = "{ROOT / "cases" / "solitary_e.toml"}"\nmetric = "solitary"\n{stretch}'
                        '[axes]\n"time.cfl" = [0.2]\n')
        spec = study.load_spec(path, out=tmp_path / name)
        study.run_study(spec)
        (row,) = _rows(spec.out)
        counts[name] = int(row["n_speeds"])
        table = (spec.out / "study.md").read_text().splitlines()
        head = [c.strip() for c in table[[i for i, ln in enumerate(table) if ln.startswith("| point")][0]].split("|")]
        first = [c.strip() for c in table[[i for i, ln in enumerate(table) if ln.startswith("| 0 |")][0]].split("|")]
        assert first[head.index("n_speeds")] == str(counts[name]), table
    assert spec.stretch == (6.0, 4.0) and 2 <= counts["short"] < counts["paper"], counts
    tank = tmp_path / "tank.toml"
    tank.write_text(f'case = "{ROOT / "cases" / "still_water.toml"}"\nmetric = "solitary"\nout = "{tmp_path / "never"}"\n'
                    'stretch = [9.0, 4.0]\n[axes]\n"time.cfl" = [0.2]\n[set]\n"output.sample_interval" = 0.01\n')
    with pytest.raises(ConfigError, match=r"point_0: 'stretch' = \[9, 4\] reaches past the tank's left wall "
                       r"\(L = 0.4 m\).*shorter tank: stretch = \[0.36, 0.16\]"):
        study.load_spec(tank)
    assert not (tmp_path / "never").exists()
    tank.write_text(tank.read_text().replace("stretch = [9.0, 4.0]\n", ""))  # none asked: the tank's proportions
    assert study.load_spec(tank).stretch is None


def test_launch_measures_each_child_and_times_out(tmp_path):
    big = study.launch([sys.executable, "-c", "import time; b = b'x' * (300 * 2**20); time.sleep(0.3)"],
                       tmp_path / "big.log")
    small = study.launch([sys.executable, "-c", "pass"], tmp_path / "small.log")
    assert big.exit_code == 0 and big.maxrss_kib / 1024 > 300
    assert small.maxrss_kib / 1024 < 100  # its own peak, not the largest child's so far, nor this process's
    slow = study.launch([sys.executable, "-c", "import time; time.sleep(60)"], tmp_path / "slow.log", timeout_s=1)
    assert slow.timed_out and slow.exit_code != 0 and slow.wall_s < 20


def test_a_stopped_study_ends_its_running_child(tmp_path):
    """SIGTERM to the study ends the child's own session too and reaps it: no run outlives the study."""
    pid_file = tmp_path / "child.pid"
    child = f"import os, time; open({str(pid_file)!r}, 'w').write(str(os.getpid())); time.sleep(120)"
    parent = (f"import sys; from distsph.study import launch; "
              f"launch([sys.executable, '-c', {child!r}], __import__('pathlib').Path({str(tmp_path / 'c.log')!r}))")
    proc = subprocess.Popen([sys.executable, "-c", parent], env=study.child_env())
    deadline = time.monotonic() + 60
    while not (pid_file.is_file() and pid_file.read_text()) and time.monotonic() < deadline:
        time.sleep(0.05)
    pid = int(pid_file.read_text())
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 128 + signal.SIGTERM
    with pytest.raises(ProcessLookupError):  # gone and reaped (a zombie would still answer)
        os.kill(pid, 0)


def _running_with(text: str) -> list[int]:
    """Pids of the processes whose command line holds ``text``."""
    pids = []
    for proc_dir in Path("/proc").glob("[0-9]*"):
        try:
            if text in (proc_dir / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace"):
                pids.append(int(proc_dir.name))
        except OSError:
            continue
    return pids


@pytest.mark.parametrize("ranks", [1, 2])
def test_a_study_stopped_mid_point_continues_it_from_its_checkpoint(tmp_path, ranks):
    """Under mpiexec too: MPICH's hydra gives each rank a session of its own and passes the SIGTERM on."""
    spec = _spec(tmp_path, f'device = "cpu"\nranks = {ranks}\n[axes]\n"time.cfl" = [0.2]\n[set]\n'
                           '"resolution.delta" = 0.03\n'
                           '"time.end" = 0.5\n"output.interval" = 0.125\n"output.vtk" = false\n'
                           '"output.progress_interval" = 0.2\n')
    out = tmp_path / "stopped"
    proc = subprocess.Popen([sys.executable, "-m", "distsph.cli", "study", str(spec), "--out", str(out)],
                            cwd=ROOT, env=study.child_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    log_path, deadline = out / "point_0.log", time.monotonic() + 300
    while proc.poll() is None and not (log_path.is_file() and " step " in log_path.read_text()) \
            and time.monotonic() < deadline:
        time.sleep(0.1)  # the point is stepping (a progress line)
    proc.send_signal(signal.SIGTERM)
    text = proc.communicate(timeout=120)[0]
    assert proc.returncode == 128 + signal.SIGTERM, text
    assert "continues it from its last checkpoint" in text and not (out / "point_0.json").exists()
    said = log_path.read_text()  # hydra passes the SIGTERM on to every rank: rank 0 says it, once
    assert said.count("stopping on ") == 1 and "[0] stopping on SIGTERM" in said, said[-2000:]
    assert not _running_with(str(out / "point_0")), "a rank outlived the stopped study"
    listed = _study_cli(spec, "--out", out, "--report-only")  # runs nothing, says what the next study does
    assert listed.returncode == 0 and "stopped with a checkpoint: the next distsph study continues it" in (
        (out / "study.csv").read_text()), listed.stdout + listed.stderr
    assert [r["status"] for r in _rows(out)] == ["stopped"]  # not "not run", as a point never started is
    again = _study_cli(spec, "--out", out)
    assert again.returncode == 0 and "point_0: continuing" in again.stdout + again.stderr, again.stdout + again.stderr
    log_text = log_path.read_text()
    assert "stopping on SIGTERM" in log_text and "restarted from" in log_text  # one log, both sessions
    (row,) = _rows(out)
    # Unbroken, this point's p_err_max is 0.115 at t = 0.5 s (0.022 at 1.0 s, twice the cost): a bound, not a match
    assert row["status"] == "ok" and float(row["p_err_max"]) < 0.15


def test_resumed_study_does_not_rerun_finished_points(quick):
    """Last in this file: it deletes point 5 of the shared study and resumes the study."""
    out = quick["out"]
    stamps = {k: ((out / f"point_{k}" / "run.h5").stat().st_mtime_ns, (out / f"point_{k}.json").stat().st_mtime_ns)
              for k in range(5)}
    for path in out.glob("point_5*"):
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink()
    proc = _study_cli(QUICK, "--out", out, "--report-only")  # a study cut short: tabulate, run nothing
    assert proc.returncode == 0, proc.stderr
    assert "running" not in proc.stderr and not (out / "point_5").exists()
    rows = _rows(out)
    assert [r["status"] for r in rows] == ["ok"] * 5 + ["not run"] and "| not run |" in proc.stdout
    proc = _study_cli(QUICK, "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert re.findall(r"(point_\d+): running", proc.stderr) == ["point_5"]
    assert len(re.findall(r"point_\d+: finished earlier, not run again", proc.stderr)) == 5
    for k, stamp in stamps.items():
        assert ((out / f"point_{k}" / "run.h5").stat().st_mtime_ns,
                (out / f"point_{k}.json").stat().st_mtime_ns) == stamp
    rows = _rows(out)
    assert len(rows) == 6 and rows[5]["status"] == "ok" and (out / "point_5" / "run.h5").is_file()


def test_a_spec_without_case_or_metric_names_both_as_required(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text('[axes]\n"time.cfl" = [0.2]\n')
    assert cli.main(["study", str(path)]) == 2
    err = capsys.readouterr().err
    assert "'case' and 'metric' are required (metric: one of still_water, solitary)" in err
    path.write_text(f'case = "{ROOT / "cases" / "still_water.toml"}"\n[axes]\n"time.cfl" = [0.2]\n')
    assert cli.main(["study", str(path)]) == 2
    assert "'metric' is required" in capsys.readouterr().err


SMALL = ('[set]\n"resolution.delta" = 0.03\n"time.end" = 0.02\n"output.interval" = 0.005\n"output.vtk" = false\n'
         '"numerics.device" = "cpu"\n')


def test_a_point_stopped_before_time_end_is_not_a_finished_one(tmp_path):
    """time.max_steps (or time.wall_limit) ends a run with exit 0 before time.end: it was recorded ok, its
    metrics a shorter run's, and it took the Pareto front at the lowest cost."""
    spec = _spec(tmp_path, '[axes]\n"time.max_steps" = [0, 5]\n' + SMALL.replace('"numerics.device" = "cpu"\n', ""))
    spec.write_text(spec.read_text().replace('metric = "still_water"\n', 'metric = "still_water"\ndevice = "cpu"\n'))
    result = study.run_study(study.load_spec(spec, out=tmp_path / "stopped"))
    full, cut = _rows(tmp_path / "stopped")
    assert full["status"] == "ok" and cut["status"] == "failed", cut
    assert cut["message"].startswith("exit 0 but it stopped at t = ") and "before time.end = 0.02 s" in cut["message"]
    assert "stopped before time.end by time.max_steps = 5" in cut["message"] and result["front"] == [0]


def test_a_record_of_other_settings_names_what_changed(tmp_path, monkeypatch, capsys):
    """ranks, device or the case file edited since the run: the refusal says which (it listed the point's
    unchanged --set items)."""
    case = tmp_path / "tank.toml"
    case.write_text((ROOT / "cases" / "still_water.toml").read_text())
    spec = tmp_path / "s.toml"
    spec.write_text(f'case = "{case}"\nmetric = "still_water"\ndevice = "cpu"\n[axes]\n"time.cfl" = [0.2]\n'
                    + SMALL.replace('"numerics.device" = "cpu"\n', ""))
    out = tmp_path / "edited"
    study.run_study(study.load_spec(spec, out=out))  # a real run: its config.toml is the case it ran
    length = tomllib.loads(case.read_text())["domain"]["length"]
    case.write_text(case.read_text().replace(f"length = {length}", f"length = {length + 0.1:g}"))
    assert cli.main(["study", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"domain.length {length!r} -> {length + 0.1:g}" in err and "(the case file changed since the run)" in err
    monkeypatch.setattr(study, "run_command", lambda *a, **k: [sys.executable, "-c", "raise SystemExit(3)"])
    gone = tmp_path / "ranks"
    study.run_study(study.load_spec(spec, out=gone))
    spec.write_text(spec.read_text().replace('device = "cpu"', 'device = "auto"'))
    assert cli.main(["study", str(spec), "--out", str(gone)]) == 2
    assert "other settings (device 'cpu' -> 'auto')" in capsys.readouterr().err


def test_the_study_reads_its_own_spec_copy_and_a_point_without_run_h5(tmp_path, monkeypatch, caplog):
    """OUT/spec.toml is the spec with its case made absolute, so it runs from OUT too (it was a SameFileError,
    and its relative case resolved against OUT); a finished point whose run.h5 was removed gets a message; another
    spec given for this OUT (a --report-only with another stretch) replaces the copy with a warning."""
    rel = tmp_path / "specs"
    rel.mkdir()
    shutil.copy(ROOT / "cases" / "still_water.toml", tmp_path / "case.toml")
    (rel / "s.toml").write_text('case = "../case.toml"\nmetric = "still_water"\ndevice = "cpu"\n'
                                '[axes]\n"time.cfl" = [0.2, 0.3]\n' + SMALL.replace('"numerics.device" = "cpu"\n', ""))
    out = tmp_path / "out"
    study.run_study(study.load_spec(rel / "s.toml", out=out))
    copy = out / "spec.toml"
    assert f'case = "{tmp_path / "case.toml"}"' in copy.read_text()
    (out / "point_1" / "run.h5").unlink()
    result = study.run_study(study.load_spec(copy, out=out), report_only=True)
    ok, gone = _rows(out)
    assert ok["status"] == "ok" and math.isfinite(float(ok["p_err_max"])) and result["table"]
    assert gone["message"].startswith("metric: ") and "run.h5" in gone["message"]
    caplog.clear()
    study.run_study(study.load_spec(rel / "s.toml", out=out), report_only=True)  # the same spec: no word
    assert "replaced" not in caplog.text
    (rel / "t.toml").write_text('description = "re-tabulated"\n' + (rel / "s.toml").read_text())
    study.run_study(study.load_spec(rel / "t.toml", out=out), report_only=True)
    assert f"{copy}: replaced by {rel / 't.toml'}" in caplog.text and "re-tabulated" in copy.read_text()


def test_a_solitary_row_carries_what_the_analysis_flags(tmp_path, monkeypatch):
    """A crest track that jumps (here every speed 2 m/s, 2 c0): n_speeds_fast and the analysis' message are
    in the row and study.md, not on the console alone."""
    script = tmp_path / "fake_run.py"
    script.write_text(FAKE_SOLITARY_RUN)
    monkeypatch.setattr(study, "run_command", lambda spec, point, run_dir, resume=False: [
        sys.executable, str(script), str(run_dir), "2.0", "1e9"])
    path = tmp_path / "fast.toml"
    path.write_text(f'case = "{ROOT / "cases" / "solitary_e.toml"}"\nmetric = "solitary"\n[axes]\n"time.cfl" = [0.2]\n')
    spec = study.load_spec(path, out=tmp_path / "fast")
    study.run_study(spec)
    (row,) = _rows(spec.out)
    assert row["status"] == "ok" and int(row["n_speeds_fast"]) == int(row["n_speeds"]) > 0
    assert "above 1.5 c0" in row["message"] and "above 1.5 c0" in (spec.out / "study.md").read_text()


@pytest.mark.parametrize("body, said", [
    ('ranks = 20\n[axes]\n"time.cfl" = [0.2]\n[set]\n"resolution.delta" = 0.03\n',
     r"point_0 \(time.cfl=0.2\): 'ranks' = 20: 20 slabs of at least delta = 0.03 m do not fit along the tank "
     r".*use at most 14 ranks"),
    ('[axes]\n"time.cfl" = [0.2, 0.3]\n[axes.time]\ncfl = [0.4]\n', r"'time.cfl' is given twice"),
    ('[axes]\n"time.cfl" = [0.2]\n[set]\n"time.end" = 0.3\n[set.time]\nend = 0.6\n', r"'time.end' is given twice"),
])
def test_a_spec_that_cannot_run_is_refused_before_any_point(tmp_path, capsys, body, said):
    """Too many ranks for a point's tank (each point failed alone, exit 2), and a key given both quoted and in a
    nested table (one of them was dropped without a word): exit 2, and the study folder is never made."""
    assert cli.main(["study", str(_spec(tmp_path, body))]) == 2
    assert re.search(said, capsys.readouterr().err)
    assert not (tmp_path / "never").exists()


def test_a_cuda_study_on_a_machine_without_a_gpu_is_refused(tmp_path, capsys):
    """Before any point runs; --report-only, which runs nothing, still tabulates a GPU study here."""
    import warp as wp

    if wp.get_cuda_device_count():
        pytest.skip("this machine has a CUDA device")
    spec = _spec(tmp_path, 'device = "cuda"\n[axes]\n"time.cfl" = [0.2]\n')
    assert cli.main(["study", str(spec)]) == 2
    assert "'device' = 'cuda': this machine has no CUDA device" in capsys.readouterr().err
    assert not (tmp_path / "never").exists()
    (tmp_path / "never").mkdir()
    assert cli.main(["study", str(spec), "--report-only"]) == 0


def test_a_point_stopped_by_its_wall_limit_is_continued_by_the_next_study(tmp_path):
    """time.wall_limit ends a session with exit 0 and a checkpoint: no record (it would have been 'failed' for
    good, --retry-failed starting it again from t = 0 under the same limit); the next study continues it."""
    spec = _spec(tmp_path, 'device = "cpu"\n[axes]\n"time.cfl" = [0.2]\n'
                 + SMALL.replace('"numerics.device" = "cpu"\n', "").replace('"time.end" = 0.02', '"time.end" = 0.2')
                 + '"time.wall_limit" = 0.5\n')
    out = tmp_path / "limited"
    first = study.run_study(study.load_spec(spec, out=out))
    assert [r["status"] for r in first["rows"]] == ["stopped"] and not (out / "point_0.json").exists()
    proc = _study_cli(spec, "--out", out)
    assert proc.returncode == 0 and "point_0: continuing" in proc.stderr, proc.stderr[-2000:]


def test_a_retried_point_continues_only_a_run_that_timed_out(tmp_path, monkeypatch):
    """--retry-failed: a point that timed out was checkpointed by the timeout's SIGTERM, so its retry may go
    on from there (it started again from t = 0, under the same timeout); one that failed otherwise restarts."""
    asked = []

    def fake_run_point(spec, point, may_resume=True):
        asked.append((point.index, may_resume))
        return {"status": "failed", "exit_code": 1, "message": "again", "wall_s": 1.0, "peak_rss_mib": 1.0}

    spec = study.load_spec(_spec(tmp_path, '[axes]\n"time.cfl" = [0.2, 0.3]\n'), out=tmp_path / "retry")
    spec.out.mkdir()
    for point, message in zip(spec.points, ("timed out", "exit 3, a fault of the run: ...")):
        record = {**study._record_key(spec, point), "index": point.index, "values": point.values,
                  "status": "failed", "exit_code": -15, "message": message, "wall_s": 1.0, "peak_rss_mib": 1.0}
        (spec.out / f"{point.name}.json").write_text(json.dumps(record))
    monkeypatch.setattr(study, "run_point", fake_run_point)
    study.run_study(spec, retry_failed=True)
    assert asked == [(0, True), (1, False)]


def test_a_point_whose_newest_checkpoint_is_damaged_is_not_run_and_gets_no_record(tmp_path, monkeypatch):
    """A stopped point with a piece of its newest checkpoint cut short: the study said "continuing", the
    restart refused (exit 2), and the point was recorded failed with an earlier session's line, so the next
    study did not run it and --retry-failed started it from t = 0. Now it is not run, the damage is its
    message, and no record is written: moved aside, the next study continues from the older checkpoint."""
    from distsph.io.checkpoint import write_checkpoint
    from distsph.decomp.distributor import Distributor

    spec = study.load_spec(_spec(tmp_path, '[axes]\n"time.cfl" = [0.2]\n'), out=tmp_path / "out")
    (point,) = spec.points
    run_dir = spec.out / point.name
    run_dir.mkdir(parents=True)
    cfg = load_case(spec.case, spec.overrides(point))
    (run_dir / "config.toml").write_text(cfg.to_toml())
    fields = {"x": np.zeros((4, 3)), "gid": np.arange(4)}
    for step in (5, 9):
        write_checkpoint(run_dir, Distributor().comm, step=step, time=0.01 * step, fields=fields, scalars={},
                         config_toml=cfg.to_toml())
    piece = next((run_dir / "checkpoints" / "ckpt_00000009").glob("rank_*.h5"))
    piece.write_bytes(piece.read_bytes()[:300])
    monkeypatch.setattr(study, "run_command", lambda *a, **k: pytest.fail("a damaged point was launched"))
    row = study.run_point(spec, point)
    assert row["status"] == "stopped" and "ckpt_00000009: piece" in row["message"]
    assert "the older ckpt_00000005" in row["message"] and not (spec.out / f"{point.name}.json").exists()


def test_a_failed_points_message_is_its_last_sessions_refusal(tmp_path):
    """A point continued after a stop appends to its log: the refusal a run logs after MPI starts
    ("[0] distsph: --restart ...") is its message, not the earlier session's "stopped before time.end"."""
    from distsph.study.launch import Launch

    log = tmp_path / "point_1.log"
    log.write_text("[0] stopped before time.end by SIGTERM; distsph run --restart R continues: t = 0.047 s\n"
                   "[0] distsph: --restart R: the newest checkpoint cannot be used (ckpt_9: piece p cannot be "
                   "read (truncated)); the older ckpt_5 is intact\n")
    said = study._failure_message(Launch(2, 1.7, 0, False), log)
    assert said.startswith("exit 2, bad case or run directory: [0] distsph: --restart R: the newest"), said


def _refusal(path) -> str:
    """The one line a spec refused at load_spec says (nothing runs: a spec accepted would run here)."""
    with pytest.raises(ConfigError) as caught:
        study.load_spec(path)
    said = str(caught.value)
    assert len(said.splitlines()) == 1, said
    return said


@pytest.mark.parametrize("case, body, said", [
    ("default.toml", '[axes]\n"time.cfl" = [0.2]\n[set]\n"time.end" = 0.2\n"output.interval" = 0.05\n',
     r"point_0: the still-water metric needs one still-water level, the fluid blocks of .*default.toml fill "
     r"0.101696, 0.242506 m"),
    ("still_water.toml", '[axes]\n"resolution.delta" = [0.02, 0.05]\n',
     r"point_1: no particle starts more than resolution.delta = 0.05 m from the walls x = 0, x = L = 0.4 m, "
     r"z = 0 and the level"),
    ("still_water.toml", '[axes]\n"time.cfl" = [0.2]\n[set]\n"physics.gravity" = 0.0\n"physics.sound_speed" = 10.0\n',
     r"point_0: 'physics.gravity' = 0.0: the still-water metric needs gravity > 0"),
])
def test_a_case_the_still_water_metric_cannot_measure_is_refused_at_load(tmp_path, case, body, said):
    """Two still-water levels (the dam break), no particle in the metric's interior, or no gravity: each point ran
    to the end and then every row said 'metric: ...' (a ZeroDivisionError traceback without gravity)."""
    path = tmp_path / "s.toml"
    path.write_text(f'case = "{ROOT / "cases" / case}"\nmetric = "still_water"\nout = "{tmp_path / "never"}"\n'
                    + body)
    assert re.search(said, _refusal(path)), _refusal(path)
    assert not (tmp_path / "never").exists()


@pytest.mark.parametrize("name", ["../../escape", "a/b", "a\\\\b", "..", "."])
def test_a_study_name_that_is_not_one_folder_is_refused(tmp_path, name):
    """The default out is studies/NAME: "../../escape" resolved outside studies/ (case.name is checked alike)."""
    path = _spec(tmp_path, f'name = "{name}"\n[axes]\n"time.cfl" = [0.2]\n')
    path.write_text(path.read_text().replace(f'out = "{tmp_path / "never"}"\n', ""))
    assert f"'name' = {name.replace(chr(92) * 2, chr(92))!r}: must be a folder name" in _refusal(path)
    stem = tmp_path / "..toml"  # no name: the file's stem, here '.'
    stem.write_text(path.read_text().replace(f'name = "{name}"\n', ""))
    assert "'name' (the spec file's stem, '.'): must be a folder name" in _refusal(stem)


def test_a_key_the_metric_does_not_use_or_would_invert_is_refused(tmp_path):
    """stretch in a still-water spec was ignored without a word; error = n_speeds or mean_A_over_H (higher is not
    worse) made the minimising Pareto front the worst points."""
    assert "'stretch' = [9.0, 4.0] is for metric = 'solitary' only" in _refusal(
        _spec(tmp_path, 'stretch = [9.0, 4.0]\n[axes]\n"time.cfl" = [0.2]\n'))
    for column in ("n_speeds", "mean_A_over_H"):
        path = tmp_path / f"{column}.toml"
        path.write_text(f'case = "{ROOT / "cases" / "solitary_e.toml"}"\nmetric = "solitary"\nerror = "{column}"\n'
                        '[axes]\n"time.cfl" = [0.2]\n')
        assert (f"'error' = '{column}' is not allowed for metric 'solitary': a column where a higher value is not "
                "worse" in _refusal(path))
    path.write_text(path.read_text().replace(f'error = "{column}"', 'error = "n_speeds_fast"'))
    assert study.load_spec(path).error == "n_speeds_fast"


def _finished_rows(spec, costs, errors):
    """Rows of finished points with these particle-steps and Pareto errors (no run: the report's inputs)."""
    rows = []
    for point, cost, err in zip(spec.points, costs, errors):
        row = study.point_row(spec, point, {"status": "failed", "exit_code": 0, "message": "", "wall_s": 1.0,
                                            "peak_rss_mib": 100.0})
        row.update({m: 1e-3 for m in METRIC_COLUMNS})
        row.update(status="ok", n_particles=451, particle_steps=cost, run_wall_s=1.0, psteps_per_s=cost)
        row[spec.error] = err
        rows.append(row)
    return rows


def test_an_error_of_exactly_zero_is_on_the_pareto_front_and_plot(tmp_path):
    """mass_drift is 0 in a still-water study: a point with error 0 was left off the front it leads (a log axis
    cannot show 0) and an all-zero column marked no point; the plot draws 0 at the axis' floor; labels name keys."""
    from distsph.study import report

    spec = study.load_spec(_spec(tmp_path, 'error = "mass_drift"\n[axes]\n"time.cfl" = [0.2, 0.3, 0.4]\n'),
                           out=tmp_path / "report")
    spec.out.mkdir()
    rows = _finished_rows(spec, [1e6, 3e6, 2e6], [1e-3, 0.0, 2e-3])  # 2 is dominated by 0; 1 is the best error
    assert study.write_outputs(spec, rows)["front"] == [0, 1]
    assert [r["pareto"] for r in rows] == [True, True, False]
    xy, floor = report._drawn(report._pareto_inputs(spec, rows))
    assert floor == pytest.approx(1e-4) and xy[1] == (3e6, floor) and xy[0] == (1e6, 1e-3)
    assert report._label(spec, rows[0]) == "0: cfl=0.2"
    rows = _finished_rows(spec, [3e6, 1e6, 2e6], [0.0, 0.0, 0.0])  # all 0: the cheapest, on a linear error axis
    assert study.write_outputs(spec, rows)["front"] == [1]
    assert report._drawn(report._pareto_inputs(spec, rows))[1] is None
    assert (spec.out / "pareto.png").stat().st_size > 5000


def test_the_spec_says_its_timeout_is_soft_by_the_runs_set_up():
    """The SIGTERM of timeout_s is acted on at the end of the step in progress, the first compiling the kernels:
    6 s on one CPU rank with a cold kernel cache ended at 22.9 s. The spec's docs say so."""
    doc = study.__doc__
    assert "``timeout_s`` is soft" in doc and "soft: a run in its loop" in study.spec.SPEC_KEYS["timeout_s"].doc
    assert "`timeout_s` is soft" in (ROOT / "docs" / "tradeoffs.md").read_text()
