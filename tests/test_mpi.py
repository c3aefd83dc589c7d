"""Slab decomposition: 1 against 2 and 3 ranks, migration, halo content, empty slabs.

Ranks are started with the mpiexec next to sys.executable (conftest.run_mpi).
"""

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, mpiexec, run_mpi

SCRIPTS = Path(__file__).parent / "mpi_scripts"
pytestmark = pytest.mark.mpi


def _run(tmp_path, n, case, steps, precision, layout="balanced", rebalance=0):
    out = tmp_path / f"{case}_{precision}_{n}_{layout}.npz"
    run_mpi(n, SCRIPTS / "run_steps.py", case, steps, precision, out, layout, rebalance)
    return dict(np.load(out))


@pytest.mark.parametrize("case", ["still", "dam"])
@pytest.mark.parametrize("precision,tol", [("float64", 1e-9), ("float32", 1e-3)])
def test_serial_equals_parallel(tmp_path, case, precision, tol):
    ref = _run(tmp_path, 1, case, 200, precision)
    for n, rebalance in ((2, 0), (3, 50)):
        par = _run(tmp_path, n, case, 200, precision, rebalance=rebalance)
        np.testing.assert_array_equal(par["gid"], ref["gid"])
        err = np.abs(par["x"] - ref["x"]).max() / float(ref["dx"])
        print(f"{case} {precision} 1 vs {n} ranks: max |dx| = {err:.3e} dx")
        assert err < tol, f"{n} ranks differ from 1 by {err:.3e} dx"
        # one global time step, the same on every rank
        assert np.all(par["dts"] == par["dts"][0])
        assert (par["counts"][:, -1] > 0).all()


def test_serial_equals_parallel_wide_viscous(tmp_path):
    """The viscous pair term reads the halo's velocities: 1 and 2 ranks agree with it too."""
    ref = _run(tmp_path, 1, "dam_wide", 100, "float64")
    par = _run(tmp_path, 2, "dam_wide", 100, "float64")
    np.testing.assert_array_equal(par["gid"], ref["gid"])
    err = np.abs(par["x"] - ref["x"]).max() / float(ref["dx"])
    assert err < 1e-9, f"2 ranks differ from 1 by {err:.3e} dx"
    assert np.all(par["dts"] == par["dts"][0])


def test_migration_conserves_particles_through_many_crossings(tmp_path):
    out = tmp_path / "mig.npz"
    run_mpi(3, SCRIPTS / "migrate_flow.py", out)
    res = np.load(out)
    assert res["crossings"] > 100
    np.testing.assert_array_equal(np.sort(res["gid_end"]), np.sort(res["gid_start"]))
    assert len(np.unique(res["gid_end"])) == len(res["gid_start"])


def test_halo_content_is_exactly_the_neighbours_particles(tmp_path):
    run_mpi(3, SCRIPTS / "halo_content.py")


def test_more_ranks_than_slabs_with_fluid(tmp_path):
    """Water in the first 0.06 m of 0.3 m cut in three: rank 1 (rank 0's halo neighbour) and rank 2 own
    nothing, and the run is the serial one."""
    res = _run(tmp_path, 3, "partial", 20, "float64", layout="uniform")
    ref = _run(tmp_path, 1, "partial", 20, "float64")
    assert (res["counts"][0] > 0).all() and (res["counts"][1:] == 0).all(), res["counts"][:, -1]
    np.testing.assert_array_equal(res["gid"], ref["gid"])
    err = np.abs(res["x"] - ref["x"]).max() / float(ref["dx"])
    assert err < 1e-9, f"3 ranks differ from 1 by {err:.3e} dx"
    assert np.all(res["dts"] == res["dts"][0])


def test_physics_modules_never_import_mpi():
    pkg = ROOT / "distsph"
    allowed = {"decomp", "halo", "io"}
    offenders = []
    for path in pkg.rglob("*.py"):
        rel = path.relative_to(pkg)
        if rel.parts[0] in allowed:
            continue
        if re.search(r"^\s*(from|import)\s+mpi4py", path.read_text(), re.M):
            offenders.append(str(rel))
    assert offenders == []


def test_package_import_does_not_initialise_mpi():
    import subprocess
    import sys

    code = "import sys, distsph, distsph.solver, distsph.cli, distsph.driver; print('mpi4py.MPI' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.stdout.strip() == "False", out.stderr


def test_shared_gpu_warning_only_when_ranks_outnumber_gpus():
    from distsph.decomp.distributor import Distributor, shared_gpu_warning

    assert shared_gpu_warning(1, 1) is None and shared_gpu_warning(4, 4) is None and shared_gpu_warning(2, 8) is None
    msg = shared_gpu_warning(3, 2)
    assert "3 ranks" in msg and "2 GPU(s)" in msg and "at most 2 rank(s) per node" in msg
    assert Distributor().local_rank_and_size() == (0, 1)


def test_an_error_on_one_rank_ends_the_job_instead_of_hanging():
    with pytest.raises(AssertionError) as failed:  # run_mpi's report of a non-zero exit, within its timeout
        run_mpi(2, SCRIPTS / "abort_on_error.py", "one", timeout=120)
    text = str(failed.value)
    assert "rank 1 of 2: RuntimeError: boom on rank 1; aborting the job" in text
    assert "left the barrier" not in text  # neither rank runs on: rank 0 is killed, rank 1 exits


def test_an_error_every_rank_raises_passes_through():
    out = run_mpi(2, SCRIPTS / "abort_on_error.py", "all", timeout=120).stdout
    assert "rank 0: collective error passed through" in out and "rank 1: collective error passed through" in out


def test_cuda_asked_without_a_gpu_is_a_case_error(tmp_path, capsys):
    import logging

    import warp as wp

    from distsph import cli

    if wp.get_cuda_device_count():
        pytest.skip("this machine has a CUDA device")
    root = logging.getLogger("distsph")
    kept = (list(root.handlers), root.propagate, root.level)
    try:  # cmd_run's setup_logging replaces distsph's handlers: later tests of this process read its records
        assert cli.main(["run", "--device", "cuda", "--out", str(tmp_path / "r"), "--set", "time.max_steps=1"]) == 2
    finally:
        root.handlers[:], root.propagate = kept[0], kept[1]
        root.setLevel(kept[2])
    assert not (tmp_path / "r").exists()  # nothing written
    err = capsys.readouterr().err
    assert "numerics.device = 'cuda'" in err and "allowed: 'auto'" in err and "Traceback" not in err


def test_cuda_asked_where_one_rank_lacks_a_gpu_is_raised_on_the_rank_that_has_one(monkeypatch):
    """The device counts are compared across ranks: a rank with a GPU raises too, naming the ranks without."""
    import warp as wp

    from distsph.decomp import distributor
    from distsph.schema import ConfigError

    monkeypatch.setattr(wp, "get_cuda_device_count", lambda: 1)  # this rank has one
    dist = distributor.Distributor()
    monkeypatch.setattr(dist, "local_rank_and_size", lambda: (0, 1))
    monkeypatch.setattr(dist, "size", 12)
    monkeypatch.setattr(dist, "allgather", lambda n: [n] + [0] * 10 + [1])  # ranks 1 to 10 see none
    with pytest.raises(ConfigError, match=r"no CUDA device on rank\(s\) 1, 2, 3, 4, 5, 6, 7, 8 and 2 more of 12"):
        dist.choose_device("cuda", announce=False)
    assert dist.choose_device("auto", announce=False) == "cuda:0"  # auto: each rank takes what it has


def test_shared_gpu_warning_waits_for_the_caller_when_not_announced(monkeypatch):
    import logging

    import warp as wp

    from distsph.decomp import distributor

    seen = []
    handler = logging.Handler()
    handler.emit = lambda record: seen.append(record.getMessage())
    distributor.log.addHandler(handler)  # its own handler: distsph's may not propagate (setup_logging)
    try:
        monkeypatch.setattr(wp, "get_cuda_device_count", lambda: 1)
        dist = distributor.Distributor()
        monkeypatch.setattr(dist, "local_rank_and_size", lambda: (0, 2))  # two ranks on this node, one GPU
        assert dist.choose_device("auto", announce=False) == "cuda:0"
        assert "2 ranks on this node share its 1 GPU(s)" in dist.device_warning and not seen
        assert dist.choose_device("auto") == "cuda:0" and "share its 1 GPU(s)" in seen[0]
        assert dist.choose_device("cpu") == "cpu" and dist.device_warning is None
    finally:
        distributor.log.removeHandler(handler)


def test_a_rank_that_cannot_start_warp_ends_the_job(tmp_path):
    """Rank 1 of 2 cannot make its kernel cache: the job ends at once (exit 1, MPI_Abort). Warp started before
    MPI, so rank 1 exited alone and rank 0 sat in MPI_Init for good (a batch job until its wall limit)."""
    run = [sys.executable, "-m", "distsph.cli", "run", str(ROOT / "cases" / "default.toml"), "--device", "cpu",
           "--set", "time.end=0.001", "--out", str(tmp_path / "run")]
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cmd = [mpiexec(), "-n", "1", *run, ":", "-n", "1", "env", "WARP_CACHE_PATH=/proc/nowhere", *run]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 1 and "/proc/nowhere" in proc.stderr + proc.stdout, proc.stderr[-2000:]


def test_the_launcher_size_is_read_without_mpi(monkeypatch):
    from distsph.decomp.distributor import launcher_size

    for key in ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "SLURM_NTASKS", "SLURM_PROCID"):
        monkeypatch.delenv(key, raising=False)
    assert launcher_size() == 1
    monkeypatch.setenv("SLURM_NTASKS", "4")  # an sbatch script's own process: not a rank of 4
    assert launcher_size() == 1
    monkeypatch.setenv("SLURM_PROCID", "0")
    assert launcher_size() == 4
    monkeypatch.setenv("PMI_SIZE", "3")
    assert launcher_size() == 4
