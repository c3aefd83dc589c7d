"""End-to-end: the CLI runs a case into a run directory and refuses to clobber it."""

import subprocess
import sys

import h5py
import pytest

from conftest import ROOT, run_mpi


def _run(args, **kw):
    return subprocess.run([sys.executable, "-m", "distsph.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=ROOT, **kw)


def test_run_writes_outputs_and_refuses_to_overwrite(tmp_path):
    out = tmp_path / "run"
    args = ["run", "cases/default.toml", "--out", out, "--set", "time.max_steps=20",
            "--set", "output.interval=0.001", "--device", "cpu"]
    proc = _run(args)
    assert proc.returncode == 0, proc.stderr
    assert (out / "config.toml").is_file() and (out / "vtk" / "run.pvd").is_file()
    assert "filled levels 0.1017 m (-1.27 %), 0.2425 m (+1.04 %)" in proc.stdout + proc.stderr  # 13 and 31 layers
    assert "0.1330 m (+2.30 %) of the asked 1.87, 0.13 m" in proc.stdout + proc.stderr  # 17 lattice columns
    # the stop line is the command that continues (max_steps counts from t = 0, so it names another)
    assert (f"stopped before time.end by time.max_steps = 20; distsph run --restart {out} --set "
            "time.max_steps=0 continues") in proc.stderr
    with h5py.File(out / "run.h5") as f:
        assert f["surface/height"].shape[1] == f["surface/x"].shape[0]
        assert f["snapshots/times"].shape[0] >= 2
    again = _run(args)
    assert again.returncode == 2 and f"exists: pass --overwrite to replace it or distsph run --restart {out} to " \
        "continue it" in again.stderr
    proc = _run(["render", out])
    assert proc.returncode == 0, proc.stderr
    png = ROOT / proc.stdout.strip().splitlines()[-1]
    assert png.suffix == ".png" and png.stat().st_size > 1000


def test_a_case_without_gauges_samples_its_surface_and_is_analysed(tmp_path):
    """output.gauges = [] (the default) with surface sampling on: run.h5 gets its /surface rows and no /gauges
    (the first sample ended such a run with a traceback), and analyze reads it."""
    out = tmp_path / "run"
    proc = _run(["run", "cases/still_water.toml", "--out", out, "--set", "output.sample_interval=0.001",
                 "--set", "time.max_steps=20", "--device", "cpu"])
    assert proc.returncode == 0, proc.stderr
    with h5py.File(out / "run.h5") as f:
        assert "gauges" not in f and f["surface/height"].shape[0] == f["surface/time"].shape[0] >= 2
    ana = _run(["analyze", out, "--stretch", "0.36", "0.16", "--out", tmp_path / "a"])
    assert ana.returncode == 0 and "run: sigma_II = n/a, rms vs c1 = n/a, speeds = 0" in ana.stdout, ana.stderr


def test_overwrite_replaces_only_a_run_directory(tmp_path):
    """--overwrite onto a folder holding anything a run does not write is exit 2, the folder as it was."""
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("a user's file")
    proc = _run(["run", "cases/default.toml", "--out", out, "--overwrite", "--set", "time.max_steps=1",
                 "--device", "cpu"])
    assert proc.returncode == 2 and "not a distsph run directory (it holds notes.txt)" in proc.stderr
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_a_run_directory_that_cannot_be_made_is_exit_2_on_every_rank(tmp_path):
    (tmp_path / "afile").write_text("not a folder")
    out = tmp_path / "afile" / "run"  # mkdir fails on rank 0 (NotADirectoryError)
    cmd = ["-m", "distsph.cli", "run", ROOT / "cases" / "default.toml", "--out", out, "--set", "time.max_steps=1",
           "--device", "cpu"]
    with pytest.raises(AssertionError) as failed:  # run_mpi's report of a non-zero exit, within its timeout
        run_mpi(2, *cmd, timeout=120)
    assert "failed (2)" in str(failed.value) and f"run directory {out}:" in str(failed.value)


def test_cuda_asked_where_no_rank_has_a_gpu_is_exit_2_on_every_rank(tmp_path):
    import warp as wp

    if wp.get_cuda_device_count():
        pytest.skip("this machine has a CUDA device")
    out = tmp_path / "run"
    cmd = ["-m", "distsph.cli", "run", ROOT / "cases" / "default.toml", "--out", out, "--set", "time.max_steps=1",
           "--device", "cuda"]
    with pytest.raises(AssertionError) as failed:  # run_mpi's report of a non-zero exit, within its timeout
        run_mpi(2, *cmd, timeout=120)
    text = str(failed.value)
    assert "failed (2)" in text and "aborting" not in text and "Traceback" not in text
    assert text.count("no CUDA device on rank(s) 0, 1 of 2; allowed: 'auto'") == 1  # said once, by rank 0
    assert not out.exists()


def test_two_rank_run_of_the_default_case(tmp_path):
    out = tmp_path / "run2"
    run_mpi(2, "-m", "distsph.cli", "run", ROOT / "cases" / "default.toml", "--out", out,
            "--set", "time.max_steps=10", "--device", "cpu")
    assert (out / "vtk" / "run.pvd").is_file()


@pytest.mark.parametrize("compression", ["zlib", "none"])
def test_vtk_compression_key_reaches_the_pieces(tmp_path, compression):
    out = tmp_path / "run"
    proc = _run(["run", "cases/default.toml", "--out", out, "--set", "time.max_steps=3", "--device", "cpu",
                 "--set", f'output.vtk_compression="{compression}"', "--set", "output.sample_interval=0"])
    assert proc.returncode == 0, proc.stderr
    piece = next((out / "vtk").glob("step_*/piece_*.vtu")).read_text(errors="replace")
    assert ('compressor="vtkZLibDataCompressor"' in piece) == (compression == "zlib")
    bad = _run(["run", "cases/default.toml", "--out", tmp_path / "bad", "--set", 'output.vtk_compression="gzip"'])
    assert bad.returncode == 2 and "output.vtk_compression" in bad.stderr and "zlib" in bad.stderr


def _interrupt(*_args, **_kw):
    raise KeyboardInterrupt


def _main(args) -> int:
    """cli.main, a KeyboardInterrupt that escapes it a failure (pytest would end the whole session)."""
    from distsph import cli

    try:
        return cli.main(args)
    except KeyboardInterrupt:
        pytest.fail(f"KeyboardInterrupt escaped distsph {args[0]}")


class _FakeMPI:
    """mpi4py.MPI as far as launcher_rank and abort_if_parallel read it: started, RANK of SIZE."""

    def __init__(self, rank, size):
        self.aborted, world = [], self
        self.COMM_WORLD = type("W", (), {"Get_rank": lambda s: rank, "Get_size": lambda s: size,
                                         "Abort": lambda s, code: world.aborted.append(code)})()

    def Is_initialized(self):
        return True

    def Is_finalized(self):
        return False


def test_ctrl_c_while_a_run_starts_is_one_line_and_exit_130(tmp_path, monkeypatch, capsys):
    """Ctrl-C before the loop takes SIGINT (Warp's start, the set-up): no traceback, what to do next; of a
    job of several ranks rank 0 says it, and every rank ends the job (MPI_Abort)."""
    import os

    from distsph import runtime

    monkeypatch.setattr(runtime, "init_warp", _interrupt)
    exits = []
    monkeypatch.setattr(os, "_exit", exits.append)  # after MPI_Abort, as MPICH's can return
    args = ["run", str(ROOT / "cases" / "default.toml"), "--out", str(tmp_path / "r"), "--device", "cpu"]
    for rank, said in ((0, True), (1, False)):
        mpi = _FakeMPI(rank, 2)
        monkeypatch.setitem(sys.modules, "mpi4py.MPI", mpi)
        assert _main(args) == 130 and mpi.aborted == [130] and exits[-1] == 130
        err = capsys.readouterr().err
        assert err.startswith("distsph run: interrupted (Ctrl-C) while starting") == said, err
        assert ("--overwrite" in err) == said and "Traceback" not in err


def test_the_launcher_rank_is_read_without_starting_mpi(monkeypatch):
    from distsph.decomp.distributor import abort_if_parallel, launcher_rank

    monkeypatch.delitem(sys.modules, "mpi4py.MPI", raising=False)  # as before any Distributor
    for key in ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK", "SLURM_PROCID"):
        monkeypatch.delenv(key, raising=False)
    assert launcher_rank() == 0  # no launcher: a one-process run
    abort_if_parallel(130)  # no MPI started: returns
    for key, rank in (("SLURM_PROCID", 4), ("PMIX_RANK", 3), ("OMPI_COMM_WORLD_RANK", 2), ("PMI_RANK", 1)):
        monkeypatch.setenv(key, str(rank))  # each launcher's key before the ones set before it
        assert launcher_rank() == rank
    monkeypatch.setitem(sys.modules, "mpi4py.MPI", _FakeMPI(5, 8))  # once MPI has started, its rank
    assert launcher_rank() == 5
    one = _FakeMPI(0, 1)
    monkeypatch.setitem(sys.modules, "mpi4py.MPI", one)
    abort_if_parallel(130)
    assert one.aborted == []  # a one-rank job returns its exit status


def test_ctrl_c_in_a_study_says_its_points_are_kept(monkeypatch, capsys):
    from distsph import cli

    monkeypatch.setattr(cli, "cmd_study", _interrupt)
    monkeypatch.setitem(sys.modules, "mpi4py.MPI", _FakeMPI(0, 1))
    assert _main(["study", "anything.toml"]) == 130
    assert "finished points are kept" in capsys.readouterr().err


def test_a_restart_from_a_step_0_checkpoint_samples_t_0_once(tmp_path):
    """A run stopped at its first check (step 0, here by a wall limit; Ctrl-C at start-up does the same)
    has written its t = 0 sample and snapshot before its checkpoint: the restart must not write them again."""
    out = tmp_path / "s0"
    first = _run(["run", "cases/default.toml", "--out", out, "--device", "cpu", "--set", "time.wall_limit=1e-6",
                  "--set", "output.sample_interval=0.0005"])
    assert first.returncode == 0 and "ckpt_00000000: step 0" in first.stderr, first.stderr
    again = _run(["run", "--restart", out, "--set", "time.wall_limit=0", "--set", "time.end=0.002"])
    assert again.returncode == 0, again.stderr
    with h5py.File(out / "run.h5") as f:
        for key in ("surface/time", "snapshots/times"):
            t = f[key][:]
            assert t[0] == 0.0 and (t[1:] > t[:-1]).all(), f"{key}: {t}"
        assert f["gauges/height"].shape[0] == f["surface/time"].shape[0]


def test_a_bad_case_is_said_once_by_rank_0(monkeypatch, capsys):
    """A case error every rank finds alike (before MPI starts) is printed by rank 0 only, exit 2 on all."""
    from distsph.decomp import distributor

    args = ["run", str(ROOT / "cases" / "default.toml"), "--set", "time.cfll=1"]
    for rank, said in ((0, True), (1, False)):
        monkeypatch.setattr(distributor, "launcher_rank", lambda rank=rank: rank)
        assert _main(args) == 2
        assert ("time.cfll" in capsys.readouterr().err) == said


def test_more_ranks_than_slabs_fit_is_exit_2_before_overwrite_clears_the_run(tmp_path):
    """Each slab is at least delta wide: 4 ranks in a 0.3 m tank at delta = 0.1 m is a case error, said once,
    and the run that --overwrite would replace is left as it was (it was an MPI_Abort after the clearing)."""
    from helpers import tank

    case = tmp_path / "tank.toml"
    case.write_text(tank(resolution={"delta": 0.1}).to_toml())
    out = tmp_path / "run"
    first = _run(["run", case, "--out", out, "--set", "time.max_steps=1", "--device", "cpu"])
    assert first.returncode == 0, first.stderr
    log_before = (out / "log.txt").read_text()
    cmd = ["-m", "distsph.cli", "run", case, "--out", out, "--overwrite", "--device", "cpu"]
    with pytest.raises(AssertionError) as failed:  # run_mpi's report of a non-zero exit
        run_mpi(4, *cmd, timeout=120)
    text = str(failed.value)
    assert "failed (2)" in text and "MPI_Abort" not in text and "Traceback" not in text, text
    assert text.count("4 slabs of at least delta = 0.1 m do not fit along the tank (its lattice columns span 0.352") == 1, text
    assert "use at most 3 ranks" in text and "the launcher started 4" in text
    assert (out / "log.txt").read_text() == log_before
    info = _run(["info", case])  # says the limit before a run
    assert info.returncode == 0 and "ranks           at most 3 (each slab at least delta = 100 mm wide)" in info.stdout


def test_the_output_share_counts_no_set_up(tmp_path):
    """t = 0's writes (the VTK writer's import, the sampling kernels' first build) are set-up, like the first
    step: the output time is part of the run's wall time, never more (it read 1104 % on a cold kernel cache)."""
    out = tmp_path / "run"
    proc = _run(["run", "cases/default.toml", "--out", out, "--set", "time.max_steps=3", "--set",
                 "output.interval=0.0001", "--set", "output.sample_interval=0.0001", "--device", "cpu"])
    assert proc.returncode == 0, proc.stderr
    with h5py.File(out / "run.h5") as f:
        io, wall = f["meta"].attrs["io_time_s"], f["meta"].attrs["wall_time_s"]
    assert 0 < io <= wall, (io, wall)
    share = float(proc.stderr.rsplit("output ", 1)[1].split(" %")[0])
    assert share == pytest.approx(100 * io / wall, abs=0.1)
    first = float(proc.stderr.split("step 0: ")[1].split("written in ")[1].split(" s")[0])  # t = 0's write
    later = sum(float(ln.split("written in ")[1].split(" s")[0]) for ln in proc.stderr.splitlines()
                if "written in " in ln and "step 0: " not in ln)
    assert io < first + later, (io, first, later)  # the old count held both writes and the samples besides


def test_a_run_directory_without_a_checkpoint_is_not_offered_a_restart(tmp_path):
    """A start interrupted before its first step leaves config.toml and log.txt only: --restart would find
    nothing, so the refusal offers --overwrite alone and says why."""
    out = tmp_path / "run"
    out.mkdir()
    (out / "config.toml").write_text((ROOT / "cases" / "default.toml").read_text())
    (out / "log.txt").write_text("")
    proc = _run(["run", "cases/default.toml", "--out", out, "--device", "cpu"])
    assert proc.returncode == 2
    assert f"run directory {out} exists: pass --overwrite to replace it (it keeps no complete checkpoint to " \
        "continue from)" in proc.stderr, proc.stderr


def test_a_wall_time_checkpoint_is_decided_with_the_stop_check(tmp_path):
    """output.checkpoint_wall is judged every 10 steps in the stop check's one reduction (no reduction of its
    own each step): with a 1 us interval, checkpoints follow the checks before steps 0, 10 and 20 (after steps
    1, 11 and 21), and the final one comes at 25 (it was one a step: 24 and 25 the newest)."""
    out = tmp_path / "run"
    proc = _run(["run", "cases/default.toml", "--out", out, "--set", "time.max_steps=25", "--set",
                 "output.checkpoint_wall=1e-6", "--set", "output.interval=0", "--device", "cpu"])
    assert proc.returncode == 0, proc.stderr
    said = [ln.split("checkpoints/")[1].split(":")[0] for ln in proc.stderr.splitlines() if "] checkpoint " in ln]
    assert said == ["ckpt_00000001", "ckpt_00000011", "ckpt_00000021", "ckpt_00000025"], said


def test_a_run_directory_without_config_toml_says_why_it_cannot_be_continued(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "log.txt").write_text("")
    proc = _run(["run", "cases/default.toml", "--out", out, "--device", "cpu"])
    assert proc.returncode == 2 and "(it has no config.toml and no checkpoint, so --restart cannot continue it)" in proc.stderr


def test_a_dangling_link_in_an_out_path_is_named():
    import os
    import tempfile
    from pathlib import Path

    from distsph.io.layout import folder_problem

    with tempfile.TemporaryDirectory() as tmp:
        link = Path(tmp) / "gone"
        os.symlink(Path(tmp) / "nowhere", link)
        assert folder_problem(link / "a") == f"{link} is a link to nothing ({Path(tmp) / 'nowhere'})"
        assert folder_problem(Path(tmp) / "new" / "a") is None


def test_the_log_keeps_a_tiny_simulated_time():
    from distsph.driver import sim_time

    assert [sim_time(t) for t in (0.0, 3.2e-5, 0.00099, 0.001, 8.09563)] == [
        "0.0000", "3.200e-05", "9.900e-04", "0.0010", "8.0956"]


def test_info_into_a_closed_pipe_is_quiet():
    """distsph info CASE | head: the reader leaving was a BrokenPipeError traceback (exit 1)."""
    proc = subprocess.Popen([sys.executable, "-m", "distsph.cli", "info", str(ROOT / "cases" / "default.toml")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141 and "Traceback" not in err, err
