"""Tests of distsph.io: VTK series, run.h5, checkpoints, PNG rendering.

Serial tests use a size-1 communicator (MPI.COMM_WORLD of this process); the two-rank
tests start ``tests/mpi_scripts/io_two_rank.py`` under the ``mpiexec`` next to
``sys.executable`` (rank 0 owns no particle at step 10, rank 1 none at step 20) and
read the files back here.
"""

from __future__ import annotations

import importlib.util
import json
import logging
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from distsph.io import checkpoint, hdf5, render
from distsph.io.checkpoint import (
    latest_checkpoint, read_checkpoint, read_manifest, write_checkpoint)
from distsph.io.hdf5 import HDF5RunWriter
from distsph.io.vtk import VTKSeriesWriter, read_pvd
from distsph.schema import ConfigError

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "tests" / "mpi_scripts" / "io_two_rank.py"
MPIEXEC = str(Path(sys.executable).parent / "mpiexec")
_spec = importlib.util.spec_from_file_location("io_two_rank", SCRIPT)
scenario = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(scenario)


def world():
    from mpi4py import MPI

    return MPI.COMM_WORLD


def by_gid(fields: dict) -> dict:
    order = np.argsort(fields["gid"])
    return {key: np.asarray(values)[order] for key, values in fields.items()}


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) from a PNG header; fails unless the file is a PNG."""
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


def launch_two_ranks(out: Path, mode: str) -> subprocess.CompletedProcess:
    path = os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    env = dict(os.environ, PYTHONPATH=path)
    return subprocess.run([MPIEXEC, "-n", "2", sys.executable, str(SCRIPT), str(out), mode],
                          capture_output=True, text=True, timeout=120, env=env)


@pytest.fixture(scope="module")
def two_rank_out(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("two_rank")
    done = launch_two_ranks(out, "per-rank")
    assert done.returncode == 0, done.stdout + done.stderr
    return out


# -- two ranks ------------------------------------------------------------------------

@pytest.mark.mpi
def test_two_rank_script_ran_every_check(two_rank_out):
    for rank in (0, 1):
        passed = json.loads((two_rank_out / f"checks_rank{rank}.json").read_text())
        assert "1->2 ranks by slab" in passed and "previous checkpoint loads" in passed
        assert len(passed) == 13, passed


@pytest.mark.mpi
def test_two_rank_vtk_series_reads_back(two_rank_out):
    import pyvista

    vtk_dir = two_rank_out / "run" / "vtk"
    reader = pyvista.get_reader(vtk_dir / "run.pvd")
    assert reader.time_values == [scenario.TIMES[s] for s in scenario.STEPS]
    for step in scenario.STEPS:
        expected = by_gid(scenario.all_particles(step))
        reader.set_active_time_value(scenario.TIMES[step])
        from_pvd = reader.read()[0]
        from_pvtu = pyvista.read(vtk_dir / f"step_{step:08d}.pvtu")
        for mesh in (from_pvd, from_pvtu):
            assert mesh.n_points == sum(scenario.COUNTS[step])
            got = by_gid({"position": mesh.points, **{k: mesh.point_data[k] for k in
                          ("velocity", "density", "pressure", "rank", "gid")}})
            for key, values in expected.items():
                assert got[key].dtype == values.dtype, key
                np.testing.assert_array_equal(got[key], values, err_msg=key)


@pytest.mark.mpi
def test_two_rank_run_h5_per_rank(two_rank_out, tmp_path):
    moved = tmp_path / "moved_run"  # relative virtual-dataset paths survive a move
    shutil.move(two_rank_out / "run", moved)
    try:
        check_run_h5(moved)
    finally:
        shutil.move(moved, two_rank_out / "run")


def check_run_h5(run: Path) -> None:
    with h5py.File(run / "run.h5", "r") as f:
        assert f["meta"].attrs["io_mode"] == "per-rank" and f["meta"].attrs["n_ranks"] == 2
        np.testing.assert_array_equal(f["snapshots/times"][:], [0.0, 0.125, 0.25])
        np.testing.assert_array_equal(f["snapshots/steps"][:], scenario.STEPS)
        for step in scenario.STEPS:
            group = f[f"snapshots/{step:08d}"]
            assert group.attrs["time"] == scenario.TIMES[step]
            expected = scenario.all_particles(step)
            assert sorted(group) == sorted(expected)
            for key, values in expected.items():
                assert group[key].is_virtual and group[key].shape == values.shape
                np.testing.assert_array_equal(group[key][()], values, err_msg=key)
                assert all(not os.path.isabs(source.file_name)
                           for source in group[key].virtual_sources())
    with h5py.File(run / "h5" / "rank_00000.h5", "r") as f:
        assert sorted(f["snapshots"]) == ["00000000", "00000020"]  # 0 rows at step 10


@pytest.mark.mpi
def test_two_rank_samples_and_metadata_are_rank_0s(two_rank_out):
    with h5py.File(two_rank_out / "run" / "run.h5", "r") as f:
        np.testing.assert_array_equal(f["surface/time"][:], scenario.SAMPLE_TIMES)
        rows = np.array([scenario.surface_row(k) for k in range(len(scenario.SAMPLE_TIMES))])
        np.testing.assert_array_equal(f["surface/height"][()], rows)  # NaN where rank 0 had NaN
        np.testing.assert_array_equal(f["surface/x"][:], scenario.SURFACE_X)
        np.testing.assert_array_equal(f["gauges/height"][()], [[k, -k] for k in range(4)])
        assert f["surface"].attrs["sample_interval"] == 0.05
        assert f["meta"].attrs["wall_time_s"] == 1.5
        assert f["meta"].attrs["config_toml"] == scenario.CONFIG


@pytest.mark.mpi
def test_two_rank_checkpoint_folders_and_pieces(two_rank_out):
    root = two_rank_out / "run" / "checkpoints"
    assert sorted(p.name for p in root.iterdir()) == [".tmp_00000030", "ckpt_00000010",
                                                      "ckpt_00000020"]
    info = checkpoint.read_manifest(root / "ckpt_00000010")
    assert info["n_ranks"] == 2 and info["n_rows"] == 12
    assert [rows for rank, _, rows in info["pieces"] if rank == 1] == [5, 5, 2]
    assert all((root / "ckpt_00000010" / name).stat().st_size <= scenario.MAX_PIECE
               for _, name, _ in info["pieces"])


@pytest.mark.mpi
def test_checkpoint_two_ranks_to_one_with_select(two_rank_out):
    path = two_rank_out / "run" / "checkpoints" / "ckpt_00000010"
    with pytest.raises(ValueError, match="select"):
        read_checkpoint(path, world())
    fields, scalars, config = read_checkpoint(path, world(),
                                              select=lambda f: np.ones(len(f["gid"]), bool))
    assert scenario.same_fields(fields, scenario.all_particles(10))  # rank order kept
    assert scalars["n_steps"] == 10 and config == scenario.CONFIG
    with pytest.raises(ValueError, match="exactly one rank"):  # rows lost: refused
        read_checkpoint(path, world(), select=lambda f: f["position"][:, 0] < 0.75)


@pytest.mark.skipif(not h5py.get_config().mpi, reason="h5py built without MPI")
@pytest.mark.mpi
def test_two_rank_collective_run_h5(tmp_path):
    done = launch_two_ranks(tmp_path, "collective")
    assert done.returncode == 0, done.stdout + done.stderr
    with h5py.File(tmp_path / "run" / "run.h5", "r") as f:
        assert f["meta"].attrs["io_mode"] == "collective"
        for step in scenario.STEPS:
            for key, values in scenario.all_particles(step).items():
                np.testing.assert_array_equal(f[f"snapshots/{step:08d}/{key}"][()], values)
        assert f["surface/height"].shape == (4, len(scenario.SURFACE_X))


# -- one rank -------------------------------------------------------------------------

def test_modules_do_not_import_mpi4py():
    code = ("import sys; import distsph.io.vtk, distsph.io.hdf5, distsph.io.checkpoint, "
            "distsph.io.render; assert 'mpi4py' not in sys.modules, 'mpi4py imported'")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert done.returncode == 0, done.stderr


def test_vtk_restart_keeps_earlier_times(tmp_path):
    fields = scenario.particles(0, 0)
    writer = VTKSeriesWriter(tmp_path, world())
    for step, time in ((0, 0.0), (10, 0.5), (20, 1.0)):
        writer.write(step, time, fields)
    writer = VTKSeriesWriter(tmp_path, world(), restart_time=0.5)
    assert read_pvd(tmp_path / "vtk" / "run.pvd") == [(0.0, "step_00000000.pvtu"),
                                                      (0.5, "step_00000010.pvtu")]
    assert not (tmp_path / "vtk" / "step_00000020.pvtu").exists()
    writer.write(15, 0.75, fields)
    assert [t for t, _ in read_pvd(tmp_path / "vtk" / "run.pvd")] == [0.0, 0.5, 0.75]


def test_vtk_uncompressed_pieces_read_back(tmp_path):
    import pyvista

    fields = scenario.all_particles(0)
    VTKSeriesWriter(tmp_path, world(), compression=None).write(3, 0.5, fields)
    mesh = pyvista.read(tmp_path / "vtk" / "step_00000003.pvtu")
    np.testing.assert_array_equal(mesh.points, fields["position"])
    for key in ("velocity", "pressure", "rank", "gid"):
        np.testing.assert_array_equal(mesh.point_data[key], fields[key])


def test_vtk_pvtu_carries_its_time(tmp_path):
    """A step_*.pvtu opened without run.pvd (ParaView's file group) reads at the run's time."""
    import vtk

    writer = VTKSeriesWriter(tmp_path, world())
    writer.write(7, 0.123456789, scenario.particles(0, 0))
    reader = vtk.vtkXMLPUnstructuredGridReader()
    reader.SetFileName(str(tmp_path / "vtk" / "step_00000007.pvtu"))
    reader.UpdateInformation()
    info, key = reader.GetOutputInformation(0), vtk.vtkStreamingDemandDrivenPipeline.TIME_STEPS()
    assert info.Has(key) and [info.Get(key, i) for i in range(info.Length(key))] == [0.123456789]


def test_a_vtk_piece_carries_its_time_too(tmp_path):
    """A piece opened alone read at time 0 (meshio writes no field data); its points and arrays unchanged."""
    import meshio
    import vtk

    fields = scenario.particles(0, 0)
    VTKSeriesWriter(tmp_path, world()).write(7, 0.123456789, fields)
    piece = tmp_path / "vtk" / "step_00000007" / "piece_00000.vtu"
    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(piece))
    reader.UpdateInformation()
    info, key = reader.GetOutputInformation(0), vtk.vtkStreamingDemandDrivenPipeline.TIME_STEPS()
    assert info.Has(key) and [info.Get(key, i) for i in range(info.Length(key))] == [0.123456789]
    mesh = meshio.read(piece)
    assert mesh.field_data["TimeValue"].tolist() == [0.123456789]
    np.testing.assert_array_equal(mesh.points, fields["position"])
    np.testing.assert_array_equal(mesh.point_data["gid"], fields["gid"])
    assert sorted(p.name for p in piece.parent.iterdir()) == ["piece_00000.vtu"]  # no .part left


def test_a_piece_meshio_lays_out_otherwise_is_kept_without_its_time(caplog, monkeypatch):
    """Not a run stopped by an exception on every rank at its first VTK output: the piece as meshio wrote it,
    and one warning."""
    from distsph.io import vtk as vtk_io

    monkeypatch.setattr(vtk_io, "_UNTIMED", [])
    other = b'<VTKFile type="UnstructuredGrid"><UnstructuredGrid NewAttribute="1"><Piece/></UnstructuredGrid>'
    assert vtk_io.with_time_value(other, 0.5) == other and vtk_io.with_time_value(other, 0.6) == other
    assert caplog.text.count("written without it") == 1
    assert b"TimeValue" in vtk_io.with_time_value(b"<VTKFile><UnstructuredGrid><Piece/></UnstructuredGrid>", 0.5)


def test_vtk_rejects_bad_fields_without_writing_master(tmp_path):
    writer = VTKSeriesWriter(tmp_path, world())
    fields = dict(scenario.particles(0, 1), density=np.zeros(3))
    with pytest.raises(RuntimeError, match="rows"):
        writer.write(0, 0.0, fields)
    assert not (tmp_path / "vtk" / "step_00000000.pvtu").exists()


@pytest.fixture(params=["per-rank", "collective"])
def h5_mode(request, monkeypatch):
    """Both modes on one rank; without parallel h5py, "collective" runs its code path
    (every rank creates, rank 0 writes the shared rows) on a plain serial file."""
    if request.param == "collective" and not h5py.get_config().mpi:
        monkeypatch.setattr(hdf5, "resolve_mode", lambda mode: "collective")
        monkeypatch.setattr(HDF5RunWriter, "_open_master",
                            lambda self, file_mode: h5py.File(self.path, file_mode))
    return request.param


def test_hdf5_snapshot_fields_and_shapes(tmp_path, h5_mode):
    fields = scenario.all_particles(0)
    for _ in range(2):  # a fresh run over an old run.h5 starts an empty file
        writer = HDF5RunWriter(tmp_path, world(), metadata={"n_particles": 12}, mode=h5_mode)
        writer.write_snapshot(7, 0.5, fields)
        writer.write_snapshot(8, 0.75, scenario.particles(10, 0))  # 0 rows
        writer.update_metadata(wall_time_s=2.5)
        writer.close()
    with h5py.File(tmp_path / "run.h5", "r") as f:
        assert f["meta"].attrs["io_mode"] == h5_mode and f["meta"].attrs["wall_time_s"] == 2.5
        np.testing.assert_array_equal(f["snapshots/steps"][:], [7, 8])
        assert scenario.same_fields({k: f["snapshots/00000007"][k][()] for k in fields}, fields)
        assert f["snapshots/00000008/velocity"].shape == (0, 3)
        np.testing.assert_array_equal(f["snapshots/00000007"].attrs["rank_counts"], [12])
    writer = HDF5RunWriter(tmp_path, world(), metadata={}, mode=h5_mode)
    with pytest.raises(RuntimeError, match="leading dimension"):
        writer.write_snapshot(9, 1.0, dict(fields, gid=np.arange(3)))


def test_hdf5_restart_truncates_samples_and_snapshots(tmp_path, h5_mode):
    x = np.linspace(0, 1, 4)
    kwargs = dict(metadata={"version": "test"}, surface_attrs={"dx": 0.1}, surface_x=x,
                  gauge_x=np.array([0.5]), mode=h5_mode)
    writer = HDF5RunWriter(tmp_path, world(), **kwargs)
    for k in range(5):
        writer.write_snapshot(k, 0.1 * k, scenario.particles(0, 0))
        writer.append_samples(0.1 * k, np.full(4, float(k)), None)
    writer.close()
    writer = HDF5RunWriter(tmp_path, world(), restart_time=0.2, **kwargs)
    writer.write_snapshot(3, 0.25, scenario.particles(20, 0))
    writer.append_samples(0.25, np.full(4, 9.0), np.array([1.0]))
    writer.close()
    with h5py.File(tmp_path / "run.h5", "r") as f:
        np.testing.assert_allclose(f["snapshots/times"][:], [0.0, 0.1, 0.2, 0.25])
        assert sorted(f["snapshots"]) == ["00000000", "00000001", "00000002", "00000003",
                                          "steps", "times"]
        assert f["snapshots/00000003/gid"].shape == (9,)
        np.testing.assert_allclose(f["surface/time"][:], [0.0, 0.1, 0.2, 0.25])
        np.testing.assert_array_equal(f["surface/height"][:, 0], [0, 1, 2, 9])
        assert np.isnan(f["gauges/height"][:3]).all() and f["gauges/height"][3, 0] == 1.0


def test_checkpoint_pieces_keep_and_rewrite(tmp_path):
    fields = scenario.all_particles(10)  # 12 rows of 60 bytes
    for step in (1, 2, 3, 3):
        path = write_checkpoint(tmp_path, world(), step=step, time=0.1 * step, fields=fields,
                                scalars={"dt": 0.5, "tag": "abc"}, config_toml="x = 1",
                                max_piece_bytes=scenario.MAX_PIECE)
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == [
        "ckpt_00000002", "ckpt_00000003"]
    assert len(list(path.glob("rank_00000_piece_*.h5"))) == 3
    got, scalars, config = read_checkpoint(latest_checkpoint(tmp_path), world())
    assert scenario.same_fields(got, fields)
    assert scalars == {"dt": 0.5, "tag": "abc", "step": 3, "time": 0.1 * 3} and config == "x = 1"
    with pytest.raises(RuntimeError, match="cannot hold one row"):
        write_checkpoint(tmp_path, world(), step=4, time=0.4, fields=fields, scalars={},
                         config_toml="", max_piece_bytes=4096)


class _Collect(logging.Handler):
    """The messages a logger emits, whatever pytest's capture does."""

    def __init__(self):
        super().__init__(logging.DEBUG)
        self.lines = []

    def emit(self, record):
        self.lines.append(record.getMessage())


def test_a_broken_checkpoint_does_not_push_a_complete_one_out(tmp_path):
    """A restart skips a checkpoint with a piece missing and goes on from the one before; its next checkpoint
    keeps that complete one as the second newest and drops the broken one (it dropped the complete one)."""
    fields = scenario.all_particles(10)
    for step in (1, 2):
        write_checkpoint(tmp_path, world(), step=step, time=0.1 * step, fields=fields, scalars={},
                         config_toml="x = 1", max_piece_bytes=scenario.MAX_PIECE)
    next((tmp_path / "checkpoints" / "ckpt_00000002").glob("rank_00000_piece_*.h5")).unlink()
    assert latest_checkpoint(tmp_path).name == "ckpt_00000001"  # what the restart goes on from
    logging.getLogger("distsph.io.checkpoint").addHandler(said := _Collect())
    try:  # the restart's check, before logging is set up, is quiet: the run's own search says it, once
        assert latest_checkpoint(tmp_path, warn=False).name == "ckpt_00000001" and said.lines == []
        latest_checkpoint(tmp_path)
        assert len(said.lines) == 1 and "skipping checkpoint" in said.lines[0] and "missing pieces" in said.lines[0]
    finally:
        logging.getLogger("distsph.io.checkpoint").removeHandler(said)
    write_checkpoint(tmp_path, world(), step=3, time=0.3, fields=fields, scalars={}, config_toml="x = 1",
                     max_piece_bytes=scenario.MAX_PIECE)
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == ["ckpt_00000001", "ckpt_00000003"]
    assert latest_checkpoint(tmp_path, before=3).name == "ckpt_00000001"


def test_checkpoint_interrupted_leaves_previous_loadable(tmp_path, monkeypatch):
    fields = scenario.all_particles(0)
    write_checkpoint(tmp_path, world(), step=10, time=1.0, fields=fields, scalars={},
                     config_toml="")
    root = tmp_path / "checkpoints"

    def crash(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(checkpoint, "_write_manifest", crash)
    with pytest.raises(RuntimeError, match="disk full"):
        write_checkpoint(tmp_path, world(), step=20, time=2.0, fields=fields, scalars={},
                         config_toml="")
    assert (root / ".tmp_00000020" / "rank_00000_piece_0000.h5").exists()
    (root / "ckpt_00000030").mkdir()                      # no manifest
    (root / "ckpt_00000040").mkdir()
    (root / "ckpt_00000040" / "manifest.h5").write_bytes(b"not hdf5")
    assert latest_checkpoint(tmp_path) == root / "ckpt_00000010"
    got, scalars, _ = read_checkpoint(latest_checkpoint(tmp_path), world())
    assert scenario.same_fields(got, fields) and scalars["time"] == 1.0


def test_checkpoint_zero_rows_keeps_dtypes(tmp_path):
    empty = scenario.particles(10, 0)
    path = write_checkpoint(tmp_path, world(), step=1, time=0.0, fields=empty, scalars={},
                            config_toml="")
    got, _, _ = read_checkpoint(path, world())
    assert scenario.same_fields(got, empty) and got["velocity"].shape == (0, 3)


@pytest.fixture(scope="module")
def channel_run(tmp_path_factory) -> Path:
    """One-rank run folder: a 4 m x 0.2 m channel at t = 0.5 s and t = 1.0 s."""
    run = tmp_path_factory.mktemp("channel")
    x, z = np.meshgrid(np.arange(0, 4, 0.02), np.arange(0, 0.2, 0.02), indexing="ij")
    position = np.stack([x.ravel(), np.zeros(x.size), z.ravel()], axis=1)
    velocity = np.zeros_like(position, dtype=np.float32)
    velocity[:, 0] = np.exp(-((position[:, 0] - 1.0) / 0.3) ** 2)
    fields = {"position": position, "velocity": velocity, "gid": np.arange(len(position))}
    vtk = VTKSeriesWriter(run, world())
    h5 = HDF5RunWriter(run, world(), metadata={}, mode="per-rank")
    for step, time in ((5, 0.5), (10, 1.0)):
        vtk.write(step, time, fields)
        h5.write_snapshot(step, time, fields)
    h5.close()
    return run


def test_render_png_from_vtk(channel_run, caplog):
    caplog.set_level(logging.INFO, logger="distsph.io.render")
    out = render.render_png(channel_run)
    assert out == channel_run / "render_t1.0000.png"
    width, height = png_size(out)
    assert width > 3 * height > 0 and out.stat().st_size > 5000
    assert "from vtk/step_00000010.pvtu" in caplog.text
    if render.vtk_render_env() is not None:  # VTK renders here: it drew this picture (no fallback)
        assert "with pyvista/VTK" in caplog.text and "VTK rendering failed" not in caplog.text, caplog.text


def test_the_colour_scale_starts_at_rest():
    """Speed is never negative: the scale runs from 0 m/s (its lowest speed made a tick of 0.000915), and
    to 1 m/s where nothing moves."""
    assert render._speed_range(np.array([0.000915, 0.7, 1.46])) == (0.0, 1.46)
    assert render._speed_range(np.zeros(5)) == (0.0, 1.0) and render._speed_range(np.zeros(0)) == (0.0, 1.0)


def test_render_png_survives_a_crashing_vtk(channel_run, tmp_path, monkeypatch, caplog):
    caplog.set_level(logging.INFO, logger="distsph.io.render")
    monkeypatch.setattr(render, "_PROBE", "import os; os.abort()")  # as VTK without EGL/OSMesa
    monkeypatch.setattr(render, "_probe_cache", {})
    monkeypatch.delenv("DISTSPH_RENDER", raising=False)
    out = render.render_png(channel_run, out=tmp_path / "fallback.png")
    assert png_size(out)[0] > 0 and "with matplotlib" in caplog.text
    assert render.vtk_render_env() is None


def test_render_png_matplotlib_from_h5(channel_run, tmp_path, monkeypatch, caplog):
    caplog.set_level(logging.INFO, logger="distsph.io.render")
    monkeypatch.setenv("DISTSPH_RENDER", "matplotlib")
    run = tmp_path / "run"
    shutil.copytree(channel_run, run, ignore=shutil.ignore_patterns("vtk", "*.png"))
    out = render.render_png(run, time=0.6, out=tmp_path / "p.png")
    width, height = png_size(out)
    assert width > 3 * height > 0 and out.stat().st_size > 5000
    assert "run.h5:/snapshots/00000005 with matplotlib" in caplog.text


def test_a_slab_one_particle_wide_is_one_layer_however_its_y_drifts():
    """The default case (n_y = 1) after float32 drift: a y span of 8e-6 m on a 2 m tank was taken for
    several layers, so the marker was the 3-D spacing (cube root with that tiny span) and drew 1 px dots."""
    rng = np.random.default_rng(0)
    dx = 0.0078
    x, z = np.meshgrid(np.arange(dx / 2, 2.0, dx), np.arange(dx / 2, 0.1, dx))
    flat = np.column_stack([x.ravel(), np.zeros(x.size), z.ravel()])
    drifted = flat + np.column_stack([np.zeros(x.size), rng.uniform(0, 8e-6, x.size), np.zeros(x.size)])
    assert render._layout(drifted)[3] == pytest.approx(render._layout(flat)[3], rel=1e-9)
    strays = flat.copy()
    strays[:3, 1] += 8e-6  # a few particles drifted off a layer otherwise at one y: one gap, the whole span
    assert render._layout(strays)[3] == pytest.approx(render._layout(flat)[3], rel=1e-9)
    assert render._layout(flat)[3] == pytest.approx(dx * render._layout(flat)[2], rel=0.15)  # centre spans
    layers = np.concatenate([flat + [0.0, k * dx, 0.0] for k in range(4)])  # a slab four particles wide
    assert render._layout(layers)[3] == pytest.approx(dx * render._layout(layers)[2], rel=0.15)
    thin = flat[flat[:, 2] < 2 * dx]  # two rows of water on the bottom and a jet up the right-hand wall
    jet = np.column_stack([np.full(40, 2.0 - dx / 2), np.zeros(40), dx / 2 + dx * np.arange(40)])
    two = np.concatenate([np.concatenate([thin, jet]) + [0.0, k * dx, 0.0] for k in range(2)])
    assert render._y_layers(two[:, 1], np.sqrt(2.0 * 0.3 / len(two)))  # the x-z box's spacing overstates dx
    assert render._layout(two)[3] < 0.6 * render._layout(np.concatenate([thin, jet]))[3]


def test_a_shallow_channel_drawn_to_vertical_scale_is_drawn_solid(tmp_path):
    """A 10 m x 0.1 m lattice (dx 4 mm) is drawn at vertical scale x13: its rows land 13 spacings apart on
    the page, and the markers must cover them (one spacing wide, they drew 25 faint separate lines)."""
    Image = pytest.importorskip("PIL.Image")
    dx = 0.004
    x, z = np.meshgrid(np.arange(dx / 2, 10.0, dx), np.arange(dx / 2, 0.1, dx))
    position = np.column_stack([x.ravel(), np.zeros(x.size), z.ravel()])
    snap = render.Snapshot(0.0, position, np.zeros_like(position), "synthetic")
    assert render._layout(position)[2] == pytest.approx(10.0 / (render.MAX_ASPECT * 0.096), rel=1e-3)
    out = tmp_path / "shallow.png"
    render._render_matplotlib(snap, out)
    rgb = np.asarray(Image.open(out).convert("RGB"), dtype=int)
    column = rgb[:, rgb.shape[1] // 2]  # down the middle of the channel
    import matplotlib

    colour = 255 * np.array(matplotlib.colormaps["viridis"](0.0)[:3])  # at rest: the bottom of the 0-based scale
    fluid = np.abs(column - colour).sum(axis=1) < 60
    runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[0], fluid.astype(int), [0]]))))[::2]
    assert runs.size and runs.max() > 150, f"runs of fluid pixels {runs.tolist()}"  # the depth, unbroken


def test_render_warns_of_unreadable_vtk_output_and_draws_from_run_h5(channel_run, tmp_path, caplog):
    """A damaged vtk/ (a piece missing) is warned of by name, and the snapshot comes from run.h5; a run
    written without VTK draws from run.h5 without a warning."""
    caplog.set_level(logging.INFO, logger="distsph.io.render")
    run = tmp_path / "damaged"
    shutil.copytree(channel_run, run, ignore=shutil.ignore_patterns("*.png"))
    for piece in (run / "vtk").iterdir():
        if piece.name != "run.pvd":
            shutil.rmtree(piece) if piece.is_dir() else piece.unlink()
    snap = render.load_snapshot(run, time=0.5)
    assert snap.source.startswith("run.h5") and snap.time == pytest.approx(0.5)
    warned = [r for r in caplog.records if r.levelno == logging.WARNING and "could not be read" in r.getMessage()]
    assert len(warned) == 1 and "drawing from run.h5" in warned[0].getMessage()
    caplog.clear()
    one = tmp_path / "one_piece_gone"  # VTK reads a master with a piece missing as 0 points, all ranks'
    shutil.copytree(channel_run, one, ignore=shutil.ignore_patterns("*.png"))
    (one / "vtk" / "step_00000010" / "piece_00000.vtu").unlink()
    snap = render.load_snapshot(one)
    assert snap.source == "run.h5:/snapshots/00000010" and len(snap.position) == 2000
    assert "vtk/step_00000010.pvtu lacks its piece step_00000010/piece_00000.vtu" in caplog.text
    caplog.clear()
    bare = tmp_path / "no_vtk"
    shutil.copytree(channel_run, bare, ignore=shutil.ignore_patterns("vtk", "*.png"))
    assert render.load_snapshot(bare).source.startswith("run.h5")
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]
    assert "could not be read" not in caplog.text  # VTK off is no failure to read it (it said FileNotFoundError)
    lone = tmp_path / "vtk_only"  # a piece gone and no run.h5: no "drawing from run.h5" before "no run.h5"
    shutil.copytree(one, lone, ignore=shutil.ignore_patterns("run.h5", "h5"))
    caplog.clear()
    with pytest.raises(ConfigError, match="no run.h5, and the VTK snapshots could not be read"):
        render.load_snapshot(lone)
    assert "drawing from run.h5" not in caplog.text


def test_render_writes_where_out_says(channel_run, tmp_path, capsys, caplog):
    """--out: the path printed is the file written, a PNG: .png added to a name that does not end so (t1.5
    too), render_t<time>.png inside a folder or a path ending with /; another picture format is exit 2 before
    anything is written; an upper-case .PNG is drawn by the renderer chosen, without a fallback."""
    from PIL import Image
    from distsph import cli

    run = tmp_path / "run"
    shutil.copytree(channel_run, run, ignore=shutil.ignore_patterns("*.png"))
    for out, written in ((tmp_path / "bare", tmp_path / "bare.png"), (tmp_path / "t1.5", tmp_path / "t1.5.png"),
                         (tmp_path, tmp_path / "render_t1.0000.png"), (tmp_path / "a.PNG", tmp_path / "a.PNG"),
                         (f"{tmp_path / 'new'}/", tmp_path / "new" / "render_t1.0000.png")):
        assert cli.main(["render", str(run), "--out", str(out)]) == 0
        assert capsys.readouterr().out.strip() == str(written)
        with Image.open(written) as im:
            assert im.format == "PNG"
    assert not [r for r in caplog.records if "rendering failed" in r.getMessage()]
    assert cli.main(["render", str(run), "--out", str(tmp_path / "x.jpg")]) == 2
    assert "render --out " + str(tmp_path / "x.jpg") + ": the picture is a PNG" in capsys.readouterr().err
    assert not list(tmp_path.glob("x.jpg*"))


def test_render_out_where_no_folder_can_be_made_is_exit_2(channel_run, tmp_path, capsys):
    """A file in the way of --out's folder (or a folder that cannot be made) is one line and exit 2, not
    mkdir's traceback."""
    from distsph import cli

    (tmp_path / "afile").write_text("x")
    assert cli.main(["render", str(channel_run), "--out", str(tmp_path / "afile" / "x.png")]) == 2
    assert f"render --out {tmp_path / 'afile' / 'x.png'}: {tmp_path / 'afile'} is a file, not a folder" in (
        capsys.readouterr().err)
    assert cli.main(["render", str(channel_run), "--out", "/proc/distsph_nowhere/x.png"]) == 2
    assert "render --out /proc/distsph_nowhere" in capsys.readouterr().err


def test_a_run_h5_copied_without_its_pieces_is_refused_by_name(channel_run, tmp_path):
    """run.h5 alone (its h5/ left behind): HDF5 reads the missing pieces without an error, so render (exit 2)
    and the study's metrics (a ConfigError, the point's message) refuse it naming the file, and what a user
    reads with h5py is NaN, not zeros."""
    from distsph import cli
    from distsph.schema import ConfigError
    from distsph.study.metrics import read_snapshots

    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(channel_run / "run.h5", alone / "run.h5")
    with pytest.raises(ConfigError, match=r"render .*alone: .*alone/run.h5: snapshot 00000010 is joined from 1 "
                       r"per-rank file in h5/, and h5/rank_00000.h5 is not beside it: copy the run folder whole"):
        render.load_snapshot(alone)
    with pytest.raises(ConfigError, match=r"snapshot 00000005 is joined from 1 per-rank file in h5/"):
        read_snapshots(alone)
    assert cli.main(["render", str(alone), "--out", str(tmp_path / "p.png")]) == 2
    assert not (tmp_path / "p.png").exists()
    with h5py.File(alone / "run.h5", "r") as f:
        assert np.isnan(f["snapshots/00000010/position"][()]).all()
        assert (f["snapshots/00000010/gid"][()] == -1).all()
    whole = tmp_path / "whole"
    shutil.copytree(channel_run, whole, ignore=shutil.ignore_patterns("*.png"))
    assert render.load_snapshot(whole).time == 1.0  # the folder copied whole reads as before


def test_render_takes_run_h5_where_it_holds_a_nearer_time_than_vtk(tmp_path, caplog):
    """A run restarted with output.vtk = false keeps its later snapshots in run.h5 only: render draws those,
    and the VTK one where both hold the time; a time outside is warned of against the source drawn;
    --time nan is refused."""
    run = tmp_path / "run"
    position = np.stack([np.linspace(0, 1, 50), np.zeros(50), np.full(50, 0.05)], axis=1)
    fields = {"position": position, "velocity": np.zeros_like(position, dtype=np.float32),
              "gid": np.arange(50)}
    vtk = VTKSeriesWriter(run, world())
    h5 = HDF5RunWriter(run, world(), metadata={}, mode="per-rank")
    for step, time in ((5, 0.5), (10, 1.0), (15, 1.5)):
        if time < 1.2:  # the VTK series stops at 1.0 s
            vtk.write(step, time, fields)
        h5.write_snapshot(step, time, fields)
    h5.close()
    assert render.load_snapshot(run).source == "run.h5:/snapshots/00000015"
    assert render.load_snapshot(run, time=1.45).time == pytest.approx(1.5)
    assert render.load_snapshot(run, time=0.5).source.startswith("vtk/")
    assert render.load_snapshot(run, time=1.9).time == pytest.approx(1.5)
    assert "outside the snapshots" not in caplog.text  # 1.9 s lies outside vtk/'s 0.5 to 1 s, not run.h5's
    assert render.load_snapshot(run, time=99.0).time == pytest.approx(1.5)
    assert "time 99 s lies outside the snapshots (t = 0.5 to 1.5 s); drawing t = 1.5 s" in caplog.text
    with pytest.raises(ConfigError, match="--time must be a finite time"):
        render.load_snapshot(run, time=float("nan"))
    shutil.rmtree(run / "h5")  # run.h5 without its pieces: its nearer time cannot be read, vtk/'s is drawn
    caplog.clear()
    assert render.load_snapshot(run).source.startswith("vtk/")
    assert "run.h5's t = 1.5 s is nearer, but " in caplog.text and "drawing vtk/'s t = 1 s" in caplog.text


def test_render_warns_of_a_time_outside_the_snapshots(channel_run, caplog):
    """Snapshots at 0.5 and 1.0 s: 1.3 s is within one output gap (nearest, silent), 99 s is warned of."""
    caplog.set_level(logging.INFO, logger="distsph.io.render")
    assert render.load_snapshot(channel_run, time=1.3).time == pytest.approx(1.0)
    assert "outside the snapshots" not in caplog.text
    assert render.load_snapshot(channel_run, time=99.0).time == pytest.approx(1.0)
    assert "time 99 s lies outside the snapshots (t = 0.5 to 1 s); drawing t = 1 s" in caplog.text


def test_a_run_directory_without_its_files_says_why(tmp_path, capsys):
    """analyze and render of a run's folder (it has config.toml) that lacks run.h5 / vtk/run.pvd name the
    output keys its config switched off, or that the run wrote nothing yet; a folder without config.toml
    is still "not a run directory"."""
    from distsph import cli

    def said(argv):
        assert cli.main(argv) == 2, argv
        return capsys.readouterr().err

    run = tmp_path / "run"
    run.mkdir()
    (run / "config.toml").write_text("[output]\nhdf5 = false\nvtk = true\n")
    assert (f"{run}: a run directory without run.h5: its config.toml sets output.hdf5 = false, so it wrote "
            "none (run the case again with output.hdf5 = true)") in said(["analyze", str(run)])
    assert "without run.h5 or vtk/run.pvd: the run stopped before its first output" in said(["render", str(run)])
    (run / "config.toml").write_text("[output]\nhdf5 = false\nvtk = false\n")
    assert ("its config.toml sets output.hdf5 = false and output.vtk = false, so it wrote none (run the case "
            "again with output.hdf5 = true and output.vtk = true)") in said(["render", str(run)])
    (run / "config.toml").write_text("not = [toml")
    assert "the run stopped before its first output, or the files were moved" in said(["analyze", str(run)])
    (run / "config.toml").unlink()
    assert f"{run}: not a run directory (no run.h5 in it)" in said(["analyze", str(run)])


def test_a_piece_of_another_step_makes_a_checkpoint_damaged(tmp_path):
    """A piece copied in from another checkpoint (same file name, another step): every piece now carries its
    step, checked against the manifest, so the restart cannot step half the particles from another time."""
    from distsph.io.checkpoint import checkpoint_problem, checkpoint_search

    fields = scenario.all_particles(10)
    for step in (1, 2):
        write_checkpoint(tmp_path, world(), step=step, time=0.1 * step, fields=fields, scalars={},
                         config_toml="x = 1", max_piece_bytes=scenario.MAX_PIECE)
    one, two = (tmp_path / "checkpoints" / f"ckpt_0000000{k}" for k in (1, 2))
    assert checkpoint_problem(two) is None
    name = read_manifest(two)["pieces"][0][1]
    shutil.copy(one / name, two / name)
    assert f"piece {name} is not this checkpoint's: step 1," in checkpoint_problem(two)
    assert checkpoint_search(tmp_path) == (one, [(two, checkpoint_problem(two))])
    (two / name).write_bytes((one / name).read_bytes()[:200])  # truncated: found without reading the rows
    assert f"piece {name} cannot be read" in checkpoint_problem(two)
    shutil.copytree(one, tmp_path / "checkpoints" / "ckpt_00000007")  # copied under a newer step's name
    assert "its name says step 7, its manifest step 1" in checkpoint_problem(tmp_path / "checkpoints" / "ckpt_00000007")
