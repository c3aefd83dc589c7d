"""Acceptance of the run outputs and of restart, on real solver runs of the default case.

Every run is ``python -m distsph.cli run cases/default.toml`` shortened by ``--set``
(31 steps to 2T = 4 ms, a snapshot every 1 ms, samples every 0.5 ms, a checkpoint
every T = 2 ms), started as a subprocess on 2 ranks (1 for the rank-count change).
The module-scoped fixtures make each run once; the tests only read the run folders
or copy them before restarting. About 8 short runs: ~40 s on 2 CPU cores.
"""

import os
import re
import shutil
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import ROOT, run_mpi
from distsph import cli, provenance
from distsph.config import load_case
from distsph.geometry import count_particles
from distsph.io.checkpoint import latest_checkpoint, read_checkpoint, read_manifest
from distsph.io.vtk import read_pvd

pytestmark = pytest.mark.mpi

T = 0.002  # first leg [s]; the full run goes to 2T
CASE = ROOT / "cases" / "default.toml"
COMMON = ("--device", "cpu", "--set", "output.interval=0.001", "--set", "output.sample_interval=0.0005",
          "--set", f"output.checkpoint_interval={T}")
FIELDS = ("position", "velocity", "density", "pressure", "rank", "gid")


def cli_run(n_ranks: int, *args) -> subprocess.CompletedProcess:
    """``distsph run ARGS`` on n ranks (fails the test with the run's output if it fails)."""
    return run_mpi(n_ranks, "-m", "distsph.cli", "run", *args, timeout=300)


def fresh_run(out: Path, precision: str, end: float, n_ranks: int = 2) -> Path:
    cli_run(n_ranks, CASE, "--out", out, *COMMON, "--set", f'numerics.precision="{precision}"',
            "--set", f"time.end={end}")
    return out


def restart(run_dir: Path, *extra, n_ranks: int = 2) -> subprocess.CompletedProcess:
    return cli_run(n_ranks, "--restart", run_dir, *extra)


# -- reading a run folder ---------------------------------------------------------------

def by_gid(fields: dict) -> dict:
    order = np.argsort(fields["gid"], kind="stable")
    return {k: np.asarray(v)[order] for k, v in fields.items()}


def final_checkpoint(run_dir: Path) -> tuple[dict, dict]:
    """(fields by gid, manifest) of the newest complete checkpoint, read piece by piece."""
    path = latest_checkpoint(run_dir)
    assert path is not None, f"no complete checkpoint in {run_dir}"
    info = read_manifest(path)
    parts = []
    for _, name, _ in info["pieces"]:
        with h5py.File(path / name, "r") as f:
            parts.append({k: f[k][()] for k in f})
    fields = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    return by_gid(fields), info


def h5_snapshot(run_dir: Path, index: int = -1) -> tuple[float, dict]:
    """(time [s], fields by gid) of one ``run.h5`` snapshot (default: the last written)."""
    with h5py.File(run_dir / "run.h5", "r") as f:
        step = int(f["snapshots/steps"][index])
        group = f[f"snapshots/{step:08d}"]
        return float(group.attrs["time"]), by_gid({k: group[k][()] for k in FIELDS})


def pvd_times(run_dir: Path) -> list[float]:
    return [t for t, _ in read_pvd(run_dir / "vtk" / "run.pvd")]


def pvd_files(run_dir: Path) -> list[str]:
    """Every DataSet file of run.pvd in file order (read raw: duplicates must show)."""
    root = ET.parse(run_dir / "vtk" / "run.pvd").getroot()
    return [ds.get("file") for ds in root.iter("DataSet")]


def assert_each_written_once(run_dir: Path) -> None:
    """Within one session, no step's snapshot or checkpoint is written twice (log.txt)."""
    log = (run_dir / "log.txt").read_text()
    snaps = re.findall(r"output t = \S+ s step (\d+):", log)
    ckpts = re.findall(r"checkpoint \S+/ckpt_(\d+): step", log)
    assert snaps and len(snaps) == len(set(snaps)), f"snapshot written twice: {snaps}"
    assert ckpts and len(ckpts) == len(set(ckpts)), f"checkpoint written twice: {ckpts}"


def n_expected(run_dir: Path) -> int:
    return count_particles(load_case(run_dir / "config.toml"))


def assert_same_state(a: dict, b: dict) -> None:
    """A restart on the same rank count continues bit for bit: every checkpointed field equal (a tolerance of
    1e-6 m in float32 would have hidden a changed summation or slot order, ~1e-10 m)."""
    assert sorted(a) == sorted(b)
    for key in a:
        assert a[key].dtype == b[key].dtype and np.array_equal(a[key], b[key]), key


def assert_outputs_listed_once(run_dir: Path) -> None:
    files, times = pvd_files(run_dir), pvd_times(run_dir)
    assert len(files) == len(set(files)) and len(times) == len(set(times)), files
    on_disk = sorted(p.name for p in (run_dir / "vtk").glob("step_*.pvtu"))
    assert on_disk == sorted(files), "stray or missing .pvtu next to run.pvd"
    with h5py.File(run_dir / "run.h5", "r") as f:
        h5_times = f["snapshots/times"][:]
        steps = f["snapshots/steps"][:]
        groups = sorted(k for k in f["snapshots"] if isinstance(f["snapshots"][k], h5py.Group))
        surface_t = f["surface/time"][:]
    assert len(set(steps.tolist())) == len(steps) and sorted(f"{s:08d}" for s in steps) == groups
    assert np.array_equal(np.sort(h5_times), np.array(times)), "run.h5 and run.pvd disagree on output times"
    assert np.all(np.diff(surface_t) > 0), "a sample time appears twice or out of order"


# -- the runs ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def runs64(tmp_path_factory):
    """float64: 2T in one go; T alone (kept); T then --restart to 2T."""
    base = tmp_path_factory.mktemp("runs64")
    with pytest.MonkeyPatch.context() as env:
        env.delenv("DISTSPH_COMMIT", raising=False)
        full = fresh_run(base / "full", "float64", 2 * T)
        env.setenv("DISTSPH_COMMIT", "leg1")
        half = fresh_run(base / "half", "float64", T)
        split = base / "split"
        shutil.copytree(half, split)
        env.setenv("DISTSPH_COMMIT", "leg2")
        restart(split, "--set", f"time.end={2 * T}")
    return {"full": full, "half": half, "split": split}


@pytest.fixture(scope="module")
def runs32(tmp_path_factory):
    base = tmp_path_factory.mktemp("runs32")
    full = fresh_run(base / "full", "float32", 2 * T)
    split = fresh_run(base / "split", "float32", T)
    restart(split, "--set", f"time.end={2 * T}")
    return {"full": full, "split": split}


# -- 1. what a two-rank run leaves behind -----------------------------------------------

def test_two_rank_run_vtk_and_hdf5_layout(runs64):
    import pyvista

    run = runs64["full"]
    n = n_expected(run)
    assert n == 3634  # distsph info's count of the default case at delta = 20 mm
    entries = read_pvd(run / "vtk" / "run.pvd")
    assert len(entries) == 5 and entries[0][0] == 0.0 and entries[-1][0] >= 2 * T
    reader = pyvista.get_reader(str(run / "vtk" / "run.pvd"))
    assert np.allclose(reader.time_values, [t for t, _ in entries], rtol=1e-12, atol=0)
    for time, name in entries:
        reader.set_active_time_value(time)
        block = reader.read()
        assert block.n_blocks == 1 and block[0].n_points == n
        mesh = pyvista.read(run / "vtk" / name)  # the .pvtu over both ranks' pieces
        assert mesh.n_points == n, name
        for field in FIELDS[1:]:
            assert field in mesh.point_data, f"{name} lacks {field}"
        assert mesh.point_data["velocity"].shape == (n, 3)
        assert np.array_equal(np.sort(mesh.point_data["gid"]), np.arange(n))
        assert set(np.unique(mesh.point_data["rank"]).tolist()) == {0, 1}
        assert np.all(mesh.point_data["density"] > 900)
    with h5py.File(run / "run.h5", "r") as f:
        assert f["meta"].attrs["n_particles"] == n and f["meta"].attrs["n_ranks"] == 2
        assert f["meta"].attrs["io_time_s"] > 0 and f["meta"].attrs["wall_time_s"] > f["meta"].attrs["io_time_s"]
        assert f["meta"].attrs["cards"] == "CPU,CPU"  # one card name per rank (provenance.card_name)
        assert f["meta"].attrs["commit"] == provenance.commit_id()  # git's, DISTSPH_COMMIT unset
        assert np.array_equal(f["snapshots/times"][:], [t for t, _ in entries])
        for step in f["snapshots/steps"][:]:
            group = f[f"snapshots/{step:08d}"]
            assert sorted(group) == sorted(FIELDS)
            for field in FIELDS:
                want = (n, 3) if field in ("position", "velocity") else (n,)
                assert group[field].shape == want, (step, field)
            assert group.attrs["rank_counts"].sum() == n and len(group.attrs["rank_counts"]) == 2
            assert np.array_equal(np.sort(group["gid"][()]), np.arange(n))
    # the last VTK and HDF5 snapshot hold the same particles, value for value
    _, h5_last = h5_snapshot(run)
    mesh = pyvista.read(run / "vtk" / entries[-1][1])
    vtk_last = by_gid({"position": np.asarray(mesh.points), "gid": mesh.point_data["gid"],
                       "velocity": mesh.point_data["velocity"], "pressure": mesh.point_data["pressure"]})
    for field in ("position", "velocity", "pressure"):
        assert np.array_equal(vtk_last[field], h5_last[field]), field
    assert_outputs_listed_once(run)
    assert_each_written_once(run)


# -- 2. T + T with --restart equals 2T in one go ------------------------------------------

@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_restart_continues_bit_for_bit(request, precision):
    runs = request.getfixturevalue("runs64" if precision == "float64" else "runs32")
    full, split = runs["full"], runs["split"]
    # --restart RUN_DIR --set time.end=...: the saved config.toml, then the override
    cfg = tomllib.loads((split / "config.toml").read_text())
    assert cfg["time"]["end"] == 2 * T and cfg["numerics"]["precision"] == precision
    assert "restarted from" in (split / "log.txt").read_text()
    a, info_a = final_checkpoint(full)
    b, info_b = final_checkpoint(split)
    assert info_a["step"] == info_b["step"] == 31 and info_a["time"] == info_b["time"]
    assert_same_state(a, b)
    ta, sa = h5_snapshot(full)
    tb, sb = h5_snapshot(split)
    assert ta == tb == info_a["time"]
    assert all(np.array_equal(sa[k], sb[k]) for k in FIELDS)
    # the restarted run lists each output time once, and the same ones as the run in one go
    assert_outputs_listed_once(split)
    assert pvd_times(split) == pvd_times(full)
    with h5py.File(full / "run.h5") as fa, h5py.File(split / "run.h5") as fb:
        assert np.array_equal(fa["surface/time"][:], fb["surface/time"][:])
        for name in ("gauges/height", "surface/height"):
            assert np.array_equal(fa[name][:], fb[name][:], equal_nan=True), name
        io_total, wall_total = fb["meta"].attrs["io_time_s"], fb["meta"].attrs["wall_time_s"]
        if precision == "float64":  # runs64 ran its legs under DISTSPH_COMMIT leg1, then leg2
            assert fb["meta"].attrs["commit"] == "leg1, then leg2" and fb["meta"].attrs["cards"] == "CPU,CPU"
            assert "[cpu CPU, cpu CPU], dx = " in (split / "log.txt").read_text()
            assert "; commit leg2" in (split / "log.txt").read_text()
    # wall and output time accumulate over both sessions (the first session's are in ckpt 16)
    first = read_manifest(split / "checkpoints" / "ckpt_00000016")["scalars"]
    assert 0 < first["io_time"] < io_total < wall_total and first["wall_time"] < wall_total


def test_restart_of_a_finished_run_writes_nothing_twice(runs64, tmp_path):
    run = tmp_path / "again"
    shutil.copytree(runs64["half"], run)
    before = pvd_files(run)
    with h5py.File(run / "run.h5") as f:
        meta = dict(f["meta"].attrs)
    proc = restart(run)  # nothing left to do: t >= time.end already
    assert proc.stderr.count("the run already reached time.end = ") == 1  # said once, by rank 0
    assert "nothing to run, nothing written; --set time.end=T continues it" in proc.stderr
    with h5py.File(run / "run.h5") as f:  # /meta as the run left it (a 0-step session rewrote it)
        assert {k: str(v) for k, v in f["meta"].attrs.items()} == {k: str(v) for k, v in meta.items()}
    assert pvd_files(run) == before
    assert_each_written_once(run)
    assert_outputs_listed_once(run)
    assert [p.name for p in sorted((run / "checkpoints").iterdir())] == ["ckpt_00000016"]


# -- 3. a 2-rank checkpoint continued on 1 rank --------------------------------------------

@pytest.fixture(scope="module")
def one_rank_restart(runs64, tmp_path_factory):
    run = tmp_path_factory.mktemp("to_one") / "run"
    shutil.copytree(runs64["half"], run)
    restart(run, "--set", f"time.end={2 * T}", n_ranks=1)
    return run


def test_restart_on_one_rank_from_two_rank_checkpoint(runs64, one_rank_restart):
    run = one_rank_restart
    n = n_expected(run)
    assert "new rank count: 2 -> 1" in (run / "log.txt").read_text()
    with h5py.File(run / "run.h5") as f:  # each session's devices, as its cards
        assert f["meta"].attrs["devices"] == "cpu,cpu, then cpu" and f["meta"].attrs["cards"] == "CPU,CPU, then CPU"
    fields, info = final_checkpoint(run)
    assert info["n_ranks"] == 1 and info["n_rows"] == n and info["time"] >= 2 * T * (1 - 1e-12)
    assert np.array_equal(fields["gid"], np.arange(n))
    time, snap = h5_snapshot(run)
    assert time == info["time"] and np.array_equal(snap["gid"], np.arange(n))
    assert np.all(snap["rank"] == 0)
    for _, name in read_pvd(run / "vtk" / "run.pvd"):  # every output time has every particle
        with h5py.File(run / "run.h5") as f:
            step = int(name[len("step_"):-len(".pvtu")])
            assert f[f"snapshots/{step:08d}/gid"].shape == (n,)
    assert_outputs_listed_once(run)
    # one rank computes what two do, to round-off (tests/test_mpi.py: serial == parallel)
    ref, ref_info = final_checkpoint(runs64["full"])
    assert ref_info["step"] == info["step"]
    assert np.abs(ref["x"] - fields["x"]).max() < 1e-9


def test_a_restart_on_more_ranks_cuts_at_the_checkpoints_water(runs64, tmp_path):
    """A new rank count starts from cuts of the case's fill; the restart re-cuts them at the checkpoint's
    positions at once (threshold 0 here: any imbalance), not at the next multiple of rebalance_every (200)."""
    run = tmp_path / "to_three" / "run"
    shutil.copytree(runs64["half"], run)
    step = read_manifest(latest_checkpoint(run))["step"]
    restart(run, "--set", f"time.end={2 * T}", "--set", "decomp.rebalance_threshold=0", n_ranks=3)
    log = (run / "log.txt").read_text()
    assert "new rank count: 2 -> 3" in log and f"rebalanced at step {step}:" in log, log[-2000:]
    ref, ref_info = final_checkpoint(runs64["full"])
    fields, info = final_checkpoint(run)
    assert info["n_ranks"] == 3 and info["step"] == ref_info["step"]
    assert np.array_equal(fields["gid"], ref["gid"]) and np.abs(ref["x"] - fields["x"]).max() < 1e-9


# -- 4. a checkpoint interrupted mid-write -------------------------------------------------

def test_interrupted_checkpoint_leaves_previous_one_in_use(runs64, tmp_path):
    from mpi4py import MPI

    run = tmp_path / "crashed"
    shutil.copytree(runs64["full"], run)
    ckpts = run / "checkpoints"
    # the run died while writing its step-31 checkpoint: only a partial piece, no manifest
    good, last = ckpts / "ckpt_00000016", ckpts / "ckpt_00000031"
    tmp = ckpts / ".tmp_00000031"
    tmp.mkdir()
    piece = (last / "rank_00000_piece_0000.h5").read_bytes()
    (tmp / "rank_00000_piece_0000.h5").write_bytes(piece[: len(piece) // 2])
    shutil.rmtree(last)  # (a renamed ckpt_* folder that lost a piece is refused: the test of missing pieces)

    assert latest_checkpoint(run) == good
    n = n_expected(run)
    fields, scalars, config_toml = read_checkpoint(good, MPI.COMM_SELF,
                                                   select=lambda f: np.ones(len(f["x"]), dtype=bool))
    assert len(fields["x"]) == n and np.array_equal(np.sort(fields["gid"]), np.arange(n))
    assert scalars["step"] == 16 and "float64" in config_toml

    restart(run)  # config.toml already asks for 2T
    log = (run / "log.txt").read_text()
    assert f"restarted from {good}" in log
    assert sorted(p.name for p in ckpts.iterdir()) == ["ckpt_00000016", "ckpt_00000031"]
    a, _ = final_checkpoint(runs64["full"])
    b, info = final_checkpoint(run)
    assert info["step"] == 31
    assert_same_state(a, b)
    assert pvd_times(run) == pvd_times(runs64["full"])
    assert_outputs_listed_once(run)


# -- 5. render of a run whose series mixes 2-piece and 1-piece output times ------------------

def test_render_after_rank_count_change(one_rank_restart, tmp_path):
    png = tmp_path / "mixed.png"
    proc = subprocess.run([sys.executable, "-m", "distsph.cli", "render", one_rank_restart, "--time", "0.001",
                           "--out", png], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 1000


def test_a_restart_may_change_only_stop_output_and_speed_keys(runs64, tmp_path, capsys):
    """Refused before MPI starts (exit 2, config.toml untouched): another case, --out, a changed geometry or
    physics key, a time.end before the checkpoint, a time.max_steps already reached, a folder without a run."""

    run = tmp_path / "run"
    shutil.copytree(runs64["half"], run)  # checkpoint at step 16, t = T
    before = (run / "config.toml").read_text()
    early = tmp_path / "early"  # stopped before its first checkpoint: config.toml and nothing else
    early.mkdir()
    shutil.copy(run / "config.toml", early)
    for argv, said in (([str(CASE), "--restart", run], "give no CASE, --out or --overwrite"),
                       (["--restart", early], f"start it again with distsph run {early / 'config.toml'} "
                                              f"--out {early} --overwrite"),
                       (["--restart", run, "--out", tmp_path / "other"], "give no CASE, --out or --overwrite"),
                       (["--restart", run, "--set", "resolution.delta=0.03"], "resolution.delta would differ"),
                       (["--restart", run, "--set", "physics.mach=0.05"], "physics.mach would differ"),
                       (["--restart", run, "--set", f"time.end={T / 2}"], "lies before the checkpoint"),
                       (["--restart", run, "--set", "time.max_steps=3"], "time.max_steps = 3 is already reached"),
                       (["--restart", tmp_path], "not a run directory (no config.toml)")):
        assert cli.main(["run", *map(str, argv)]) == 2, argv
        err = capsys.readouterr().err
        assert said in err and "Traceback" not in err, (argv, err)
    assert (run / "config.toml").read_text() == before


def test_a_damaged_checkpoint_is_named_with_the_older_one_to_go_on_from(runs64, tmp_path):
    """A piece of the newest checkpoint cut short (a full disk, a copy broken off): --restart is exit 2,
    said once, naming the damaged checkpoint and the newest older one that is intact; moved aside, the run
    goes on from the older one. With no older one, it says so, and offers no --overwrite of the run."""
    from conftest import mpiexec

    def cut(folder):
        for _, name, _ in read_manifest(folder)["pieces"]:
            piece = folder / name
            piece.write_bytes(piece.read_bytes()[:100])

    def attempt(run, n_ranks=2):
        env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        return subprocess.run([mpiexec(), "-n", str(n_ranks), sys.executable, "-m", "distsph.cli", "run",
                               "--restart", str(run), "--set", f"time.end={3 * T}"],
                              capture_output=True, text=True, timeout=300, env=env)

    run = tmp_path / "two"
    shutil.copytree(runs64["full"], run)
    newest = latest_checkpoint(run)
    older = latest_checkpoint(run, before=read_manifest(newest)["step"])
    assert older is not None and older != newest
    cut(newest)
    proc = attempt(run)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr[-3000:]
    assert proc.stderr.count(f"{newest.name}: piece rank_00000_piece_0000.h5 cannot be read") == 1, proc.stderr
    assert f"the older {older.name} (step " in proc.stderr and f"is intact: move {newest.name} out of" in proc.stderr
    shutil.move(newest, tmp_path / newest.name)
    assert attempt(run).returncode == 0
    assert read_manifest(latest_checkpoint(run))["time"] >= 3 * T * (1 - 1e-9)

    lone = tmp_path / "one"
    shutil.copytree(runs64["half"], lone)
    cut(latest_checkpoint(lone))
    proc = attempt(lone, n_ranks=1)
    assert proc.returncode == 2 and "can be used" in proc.stderr and "nothing is left to continue from" in \
        proc.stderr and "another --out" in proc.stderr, proc.stderr[-3000:]


def test_a_checkpoint_with_a_piece_missing_is_no_silent_rollback(runs64, tmp_path, capsys):
    """A piece missing from the newest checkpoint (an incomplete copy): the restart named it in a warning,
    went on from the older one and deleted the newer folder. It is now refused as a damaged piece is, and
    the newer folder stays."""
    run = tmp_path / "run"
    shutil.copytree(runs64["full"], run)
    newest = latest_checkpoint(run)
    older = latest_checkpoint(run, before=read_manifest(newest)["step"])
    gone = read_manifest(newest)["pieces"][-1][1]
    (newest / gone).unlink()
    assert cli.main(["run", "--restart", str(run), "--set", f"time.end={3 * T}"]) == 2
    err = capsys.readouterr().err
    assert f"{newest.name}: missing pieces ['{gone}']" in err and f"the older {older.name}" in err, err
    assert newest.is_dir() and latest_checkpoint(run) == older


def test_a_restart_without_config_toml_takes_the_checkpoints_case(runs64, tmp_path, capsys):
    """config.toml deleted beside intact checkpoints (each holds the case it stepped): the restart takes that
    case, says so, goes on and writes config.toml again; it was "not a run directory", and a plain run offered
    only --overwrite. A refused restart writes nothing, config.toml included."""
    run = tmp_path / "run"
    shutil.copytree(runs64["half"], run)
    before = (run / "config.toml").read_text()
    (run / "config.toml").unlink()
    assert cli.main(["run", str(CASE), "--out", str(run), "--device", "cpu"]) == 2
    assert f"or distsph run --restart {run} to continue it" in capsys.readouterr().err
    assert cli.main(["run", "--restart", str(run), "--set", "resolution.delta=0.03"]) == 2
    assert "resolution.delta would differ" in capsys.readouterr().err and not (run / "config.toml").exists()
    held = latest_checkpoint(run)
    step = read_manifest(held)["step"]
    assert cli.main(["run", "--restart", str(run), "--set", f"time.end={2 * T}",
                     "--set", f"time.max_steps={step + 2}"]) == 0
    assert f"config.toml was missing: continuing with the case {held.name} holds" in (run / "log.txt").read_text()
    now, was = load_case(run / "config.toml").as_dict(), load_case_text(before, tmp_path).as_dict()
    assert now.pop("time") == dict(was.pop("time"), end=2 * T, max_steps=step + 2) and now == was
    assert read_manifest(latest_checkpoint(run))["step"] == step + 2, (run / "log.txt").read_text()[-3000:]


def load_case_text(text: str, folder: Path):
    (folder / "case_copy.toml").write_text(text)
    return load_case(folder / "case_copy.toml")


def test_a_restart_without_vtk_cuts_the_earlier_series_too(runs64, tmp_path):
    """Restarted from an older checkpoint with output.vtk = false: run.pvd listed the dropped trajectory's
    later times (ParaView showed a run to its old end, render drew a discarded state); it is now cut at the
    restart time as run.h5 is, and the later .pvtu files are gone."""
    run = tmp_path / "run"
    shutil.copytree(runs64["full"], run)
    newest = latest_checkpoint(run)
    shutil.move(newest, tmp_path / newest.name)
    at = read_manifest(latest_checkpoint(run))["time"]
    assert max(pvd_times(run)) > at * (1 + 1e-9)
    assert cli.main(["run", "--restart", str(run), "--set", "output.vtk=false",
                     "--set", f"time.max_steps={read_manifest(latest_checkpoint(run))['step'] + 1}"]) == 0
    assert max(pvd_times(run)) <= at * (1 + 1e-12)
    listed = set(pvd_files(run))
    assert {p.name for p in (run / "vtk").glob("*.pvtu")} == {Path(name).name for name in listed}
