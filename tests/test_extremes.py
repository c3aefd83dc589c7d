"""The solver at the edges of its range: it stays stable, or stops clearly (issue: stability at the extremes).

Coarse CPU cases from tests/helpers.py (a 0.3 m still-water tank, a 0.8 m dam
break whose column stands H' = 0.24 m, the paper's breaking case). Slab
emptying and more ranks than fluid slabs are in test_mpi.py; the long
still-water run (energy must not grow) is test_still_water.py.
"""

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, mpiexec
from distsph.decomp.distributor import Distributor
from distsph.io.checkpoint import latest_checkpoint, read_manifest
from distsph.solver import ParticleLost, Solver
from distsph.study import child_env
from helpers import dam_break, tank


def _solver(cfg, wp):
    s = Solver(cfg, Distributor(), "cpu")
    s.populate()
    return s


def _energy(d) -> float:
    return d["kinetic"] + d["potential"]


def _poke(s, field, index, component, value):
    """Set one owned particle's field component on the device; returns its global id."""
    a = s.state[field].numpy()
    a[index, component] = value
    s.state[field].assign(a)
    return int(s.state["gid"].numpy()[index])


def _press_pair(s, i: int) -> tuple[int, int]:
    """Put particle i's nearest neighbour j 1e-10 m from it along x, closing at 1 cm/s; returns (i, j)."""
    x = s.state["x"].numpy()[: s.state.n_own]
    j = int(np.argsort(np.linalg.norm(x - x[i], axis=1))[1])
    for c in range(3):
        _poke(s, "x", j, c, x[i, c] + (1e-10 if c == 0 else 0.0))
        _poke(s, "v", j, c, float(s.state["v"].numpy()[i, c]) + (1e-2 if c == 0 else 0.0))
    return i, j


def test_particle_through_the_bottom_is_reported_with_its_id(wp):
    s = _solver(tank(), wp)
    s.step()
    gid = _poke(s, "x", 17, 2, -0.05)  # 5 cm below the bottom wall
    with pytest.raises(ParticleLost, match=rf"^1 particle\(s\) .* at the start of step 2 .*global id {gid}\b"):
        s.step()


def test_non_finite_velocity_is_caught_within_one_step(wp):
    s = _solver(tank(), wp)
    gids = [_poke(s, "v", i, 0, np.nan) for i in (3, 40)]
    with pytest.raises(ParticleLost, match=rf"^2 particle\(s\) .* at the start of step 1 .*global id {max(gids)}\b"):
        s.step()


def test_collapsed_step_stops_and_names_the_fastest_particle(wp):
    """A finite but absurd speed (1e5 m/s) drives dt far below time.dt_min_ratio cfl h / c_s: stop, not crawl."""
    s = _solver(tank(), wp)
    s.step()
    assert s.last_dt > s.dt_floor  # the default floor leaves a healthy step alone
    gid = _poke(s, "v", 25, 2, -1e5)
    with pytest.raises(ParticleLost, match=rf"^time step collapsed at step 2 .*time.dt_min_ratio = 0.001 .*"
                                           rf"largest speed 1e\+05 m/s at global id {gid}\b"):
        s.step()


def test_collapsed_step_names_the_pair_that_sets_it(wp):
    """Two particles pressed onto one point (1e-10 m apart, 1 cm/s apart): the message names both and the gap."""
    s = _solver(tank(), wp)
    s.step()
    i, j = _press_pair(s, 25)
    gi, gj = (int(g) for g in s.state["gid"].numpy()[[i, j]])
    pair = rf"(global id {gi} at .* global id {gj}|global id {gj} at .* global id {gi}) closes on it"
    with pytest.raises(ParticleLost, match=rf"^time step collapsed .*the step is set by {pair} at 0.01 m/s "
                                           rf"from [0-9.]+e-10 m \([0-9.]+e-08 dx\) away \(time.closing_softening "
                                           rf"= 0.01, Monaghan's, bounds this term"):
        s.step()


def test_softened_closing_term_keeps_the_step_of_a_pair_pressed_onto_one_point(wp):
    """time.closing_softening = 0.01 (Monaghan's eta^2 = 0.01 h^2): the same pair leaves the step near c_s's."""
    s = _solver(tank(time={"closing_softening": 0.01}), wp)
    s.step()
    before = s.last_dt
    _press_pair(s, 25)
    # bounded by |v_ij| / (2 eta) = 5 |v_ij| / h: 0.05 m/s beside c_s, so the step changes by well under 1 %
    assert s.step() == pytest.approx(before, rel=0.01)


def test_collapsed_step_at_a_mirrored_wall_names_the_particle_and_its_own_image(wp):
    """A bottom particle 1e-10 m above a mirrored bottom, moving down at 1 cm/s: its own image sets the step."""
    s = _solver(tank(physics={"wall_model": "mirror"}), wp)
    s.step()
    x = s.state["x"].numpy()[: s.state.n_own]
    i = int(np.argmin(np.abs(x[:, 0] - 0.15) + x[:, 2]))  # the bottom layer, mid-tank
    gid = _poke(s, "x", i, 2, 1e-10)
    _poke(s, "v", i, 2, -1e-2)
    with pytest.raises(ParticleLost, match=rf"^time step collapsed .*the step is set by global id {gid} at .*: "
                                           r"its own mirror image across the wall z = 0 m closes on it at 0.02 m/s "
                                           r"from [0-9.]+e-10 m \([0-9.]+e-08 dx\) away"):
        s.step()


def test_the_step_floor_can_be_switched_off(wp):
    s = _solver(tank(time={"dt_min_ratio": 0.0}), wp)
    s.step()
    _poke(s, "v", 25, 2, -1e5)
    assert 0.0 < s.step() < 1e-3 * s.cfg.still_water_dt


def test_cfl_past_the_stable_limit_stops_with_exit_3_and_keeps_a_checkpoint(tmp_path):
    """CFL 2.0 (the key's upper end) loses a particle near step 270 of the coarse dam break."""
    cfg = dam_break(time={"cfl": 2.0, "end": 0.3}, output={"interval": 0.0, "sample_interval": 0.0,
                                                        "checkpoint_interval": 0.02})
    case = tmp_path / "cfl2.toml"
    case.write_text(cfg.to_toml())
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "distsph.cli", "run", case, "--out", out, "--device", "cpu"],
                          capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 3, proc.stderr[-2000:]
    ckpt = latest_checkpoint(out)
    assert ckpt is not None
    assert "global id" in proc.stderr and f"the last checkpoint is kept: {ckpt.name} at t = " in proc.stderr
    manifest = read_manifest(ckpt)
    assert 0.0 < manifest["time"] < 0.3 and manifest["n_rows"] == 1614  # every particle, before the loss


def test_a_collapsed_step_on_two_ranks_is_said_once(tmp_path):
    """Every rank raises the stop with the same words (the counters are summed): rank 0 says it, once."""
    proc = subprocess.run([mpiexec(), "-n", "2", sys.executable, "-m", "distsph.cli", "run", "cases/default.toml",
                           "--out", tmp_path / "run", "--device", "cpu", "--set", "time.dt_min_ratio=0.99",
                           "--set", "output.interval=0"],
                          capture_output=True, text=True, cwd=ROOT, env=child_env(), timeout=300)
    assert proc.returncode == 3, proc.stderr[-2000:]
    assert proc.stderr.count("stopping: time step collapsed") == 1, proc.stderr[-3000:]
    assert "[0] stopping: time step collapsed" in proc.stderr and "no checkpoint had been written" in proc.stderr
    dt, floor = re.search(r"dt = (\S+) s is below (\S+) s, time.dt_min_ratio = 0.99", proc.stderr).groups()
    assert float(dt) < float(floor) and dt != floor  # the step and the floor it fell under, told apart


@pytest.mark.parametrize("mach", [0.2, 0.05])
def test_mach_number_sets_the_compression_and_stays_stable(wp, mach):
    """Linear EOS with c_s = sqrt(g H) / M: the bottom is compressed by about M^2 (SCHEME.md)."""
    s = _solver(tank(physics={"mach": mach}), wp)
    e0, rho0, dx, depth = _energy(s.diagnostics()), s.cfg.physics.rho0, s.cfg.dx, s.cfg.physics.depth
    ratios = []  # bottom layer's mean drho / (rho0 g (H - z) / c_s^2), sampled over 0.05 .. 0.2 s
    while s.time < 0.2:
        s.step()
        if s.time > 0.05 and s.step_count % 5 == 0:
            own = s.state.owned_numpy(("drho", "x"))
            z = own["x"][:, 2]
            bottom = z < dx  # the bottom layer, at z ~ dx/2
            ratios.append(own["drho"][bottom].mean() / rho0 / (mach**2 * (depth - z[bottom].mean()) / depth))
    d = s.diagnostics()
    assert np.mean(ratios) == pytest.approx(1.0, abs=0.1)  # the time mean; acoustic ringing about it
    assert d["count"] == 494 and _energy(d) <= e0 * (1 + 1e-4)
    assert d["vmax"] < 0.15 * np.sqrt(9.81 * depth)  # start-up sloshing, no growth


def test_six_particles_over_the_depth_stay_stable(wp):
    """delta = 44 mm: dx = 17 mm, H / dx = 6; half a second of still water."""
    s = _solver(tank(resolution={"delta": 0.044}, time={"end": 0.5}), wp)
    assert round(0.103 / s.cfg.dx) == 6
    e0, n0 = _energy(s.diagnostics()), s.n_global
    while s.time < 0.5:
        s.step()
    d = s.diagnostics()
    assert d["count"] == n0 and _energy(d) <= e0 * (1 + 1e-4)
    assert d["vmax"] < 0.1 * np.sqrt(9.81 * 0.103)


def test_breaking_column_of_0_24_m_runs_and_loses_energy_only(wp):
    """The taller column (H' = 0.24 m) breaks; the inviscid scheme may only dissipate."""
    s = _solver(dam_break(time={"end": 0.35}), wp)
    e0, n0, m0 = _energy(s.diagnostics()), s.n_global, s.diagnostics()["mass"]
    while s.time < 0.35:
        s.step()
    d = s.diagnostics()
    assert d["count"] == n0 and d["mass"] == pytest.approx(m0, rel=1e-12)
    assert _energy(d) < e0 and d["kinetic"] > 0.01 * (e0 - _energy(d))
    x = s.state.owned_numpy(("x",))["x"]
    assert np.max(x[:, 2][x[:, 0] < 0.5]) > 0.103 + 0.01  # the wave has left the column


def _descendants(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        try:
            for task in Path(f"/proc/{p}/task").iterdir():
                kids = [int(c) for c in (task / "children").read_text().split()]
                out += kids
                todo += kids
        except OSError:
            continue
    return out


def _wait_for_stepping(proc, log_path: Path, timeout: float = 180.0) -> None:
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        if proc.poll() is not None:
            pytest.fail(f"run ended early ({proc.returncode}): {proc.stderr.read()[-2000:]}")
        if log_path.exists() and "particle-steps/s" in log_path.read_text():
            return
        time.sleep(0.2)
    pytest.fail("the run did not start stepping")


@pytest.mark.parametrize("ranks", [1, 2])
def test_sigterm_checkpoints_and_the_run_continues(tmp_path, ranks):
    """A batch system's SIGTERM: exit 4 with a checkpoint of the step reached; --restart goes on.

    With two ranks only rank 1's process gets the signal: the ranks must agree to stop together.
    """
    out = tmp_path / "run"
    args = ["-m", "distsph.cli", "run", "cases/default.toml", "--out", str(out), "--device", "cpu",
            "--set", "output.interval=0", "--set", "output.progress_interval=0.2"]
    launcher = [mpiexec(), "-n", str(ranks)] if ranks > 1 else []
    proc = subprocess.Popen([*launcher, sys.executable, *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=child_env())
    _wait_for_stepping(proc, out / "log.txt")
    pythons = [p for p in _descendants(proc.pid) if "python" in Path(f"/proc/{p}/exe").resolve().name]
    target = proc.pid if ranks == 1 else sorted(pythons)[-1]
    os.kill(target, signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 4, err[-2000:]
    said = "SIGTERM" if ranks == 1 else "SIGTERM on rank 1 of 2"  # only rank 1 got it; rank 0 says so, once
    assert err.count("stopping on ") == 1 and f"[0] stopping on {said} at t = " in err, err[-2000:]
    assert f"stopped before time.end by {said}; distsph run --restart" in err
    print(next(line for line in err.splitlines() if "stopping on" in line))
    manifest = read_manifest(latest_checkpoint(out))
    assert manifest["step"] > 0 and 0.0 < manifest["time"] < 1.0 and manifest["n_rows"] == 3634
    more = subprocess.run([*launcher, sys.executable, "-m", "distsph.cli", "run", "--restart", str(out),
                           "--set", f"time.max_steps={manifest['step'] + 10}"], cwd=ROOT, capture_output=True,
                          text=True, env=child_env(), timeout=300)
    assert more.returncode == 0, more.stderr[-2000:]
    assert read_manifest(latest_checkpoint(out))["step"] == manifest["step"] + 10
    last = more.stderr.strip().splitlines()[-1]  # the wall time is the run's since t = 0, and says so
    assert f"stopped before time.end by time.max_steps = {manifest['step'] + 10};" in last, last
    assert "s wall since t = 0 (" in last and "s in this session)" in last, last


def test_the_runs_wall_time_leaves_out_its_set_up_and_kernel_build(tmp_path):
    """On a cold Warp cache the kernels compile for seconds by the end of the first step: that set-up is
    logged apart, and run.h5's wall_time_s (what a study compares) plus it fit in the process's own time."""
    import h5py

    out = tmp_path / "run"
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "distsph.cli", "run", "cases/default.toml", "--out", str(out),
                           "--device", "cpu", "--set", "output.interval=0", "--set", "time.end=0.004"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300,
                          env=dict(child_env(), WARP_CACHE_PATH=str(tmp_path / "cold_cache")))
    elapsed = time.perf_counter() - t0
    assert proc.returncode == 0, proc.stderr[-2000:]
    said = re.search(r"set-up and first step: ([0-9.]+) s \(kernel builds included", proc.stderr)
    assert said, proc.stderr[-2000:]
    setup = float(said[1])
    assert setup > 1.0  # a cold cache compiles every kernel of the case
    with h5py.File(out / "run.h5", "r") as f:
        wall = float(f["meta"].attrs["wall_time_s"])
    assert 0 < wall and wall + setup <= elapsed, (wall, setup, elapsed)


def test_wall_limit_checkpoints_and_stops_cleanly(tmp_path):
    """time.wall_limit: a planned stop (exit 0) with a checkpoint before time.end, then --restart goes on."""
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "distsph.cli", "run", "cases/default.toml", "--out", str(out),
                           "--device", "cpu", "--set", "output.interval=0", "--set", "time.wall_limit=2"],
                          cwd=ROOT, capture_output=True, text=True, env=child_env(), timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "wall limit 2 s reached" in proc.stderr
    assert f"stopped before time.end by time.wall_limit = 2 s; distsph run --restart {out} continues" in proc.stderr
    assert "since t = 0" not in proc.stderr  # a first session's wall time is the run's
    manifest = read_manifest(latest_checkpoint(out))
    assert 0 < manifest["step"] and manifest["step"] % 10 == 0 and manifest["time"] < 1.0


@pytest.mark.parametrize("when", ["_events", "write_checkpoint"])
def test_a_signal_as_the_run_ends_is_no_stop(tmp_path, monkeypatch, when):
    """SIGTERM in the last steps, after the last stop check (every 10 steps), or during the final output:
    the run reached time.end, so it exits 0 and says the signal came as it ended. It gave exit 4 ("continue
    with --restart") beside a last line "done", and a batch script resubmitting on 4 was told there was
    nothing to run."""
    from distsph import cli, driver

    real = getattr(driver.Run, when)

    def hooked(self, *args, **kwargs):
        real(self, *args, **kwargs)
        if self._reached_end():
            self.signalled = "SIGTERM"  # what _on_signal sets, here after the last check

    monkeypatch.setattr(driver.Run, when, hooked)
    out = tmp_path / "run"
    code = cli.main(["run", str(ROOT / "cases" / "default.toml"), "--out", str(out), "--device", "cpu",
                     "--set", "time.end=0.003", "--set", "output.interval=0"])
    text = (out / "log.txt").read_text()
    assert code == 0, text[-2000:]
    assert "SIGTERM came as the run ended (time.end reached): it is not what stopped the run" in text
    assert [ln for ln in text.splitlines() if "done: t = " in ln]  # the last line of the run, said once


def test_sigterm_while_a_run_starts_is_one_line_and_143(tmp_path, monkeypatch, capsys):
    """A batch limit's SIGTERM before the loop takes signals (Warp's start, the set-up): one line saying
    what to run next and exit 143, as Ctrl-C there is 130. The process died silently by the signal."""
    from distsph import cli, driver

    real = driver.Run.__init__

    def init(self, *args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)  # delivered at the next bytecode, inside the set-up
        real(self, *args, **kwargs)

    monkeypatch.setattr(driver.Run, "__init__", init)
    before = signal.getsignal(signal.SIGTERM)
    code = cli.main(["run", str(ROOT / "cases" / "default.toml"), "--out", str(tmp_path / "run"), "--device", "cpu"])
    err = capsys.readouterr().err
    assert code == 143 and "distsph run: interrupted (SIGTERM) while starting, before its first step" in err, err
    assert signal.getsignal(signal.SIGTERM) is before  # the command's handler is gone with it


def test_after_the_loop_sigterm_is_the_callers_again(tmp_path, monkeypatch):
    """The loop restores the handler it found: the caller's, not the start-up's that says "interrupted while
    starting" (exit 143 and MPI_Abort after a finished run, in the moment before the command returns)."""
    from distsph import cli, driver

    seen = []
    real = driver.Run.execute

    def execute(self):
        result = real(self)
        seen.append(signal.getsignal(signal.SIGTERM))
        return result

    monkeypatch.setattr(driver.Run, "execute", execute)
    before = signal.getsignal(signal.SIGTERM)
    assert cli.main(["run", str(ROOT / "cases" / "default.toml"), "--out", str(tmp_path / "run"), "--device", "cpu",
                     "--set", "time.end=0.001", "--set", "output.interval=0"]) == 0
    assert seen == [before] and seen[0] is not cli._terminated


def test_the_last_lines_rate_leaves_out_the_first_step_as_the_wall_time_does(tmp_path):
    """The wall time leaves out the set-up, which ends with the first step; the rate counted that step's
    particle-steps anyway: a two-step run of 406,000 particles read 2.46e6 particle-steps/s on two cores."""
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "distsph.cli", "run", "cases/default.toml", "--out", str(out),
                           "--device", "cpu", "--set", "output.interval=0", "--set", "time.max_steps=1"],
                          cwd=ROOT, capture_output=True, text=True, env=child_env(), timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "(no step timed: the first is set-up)" in proc.stderr.strip().splitlines()[-1]
    proc = subprocess.run([sys.executable, "-m", "distsph.cli", "run", "--restart", str(out),
                           "--set", "time.max_steps=40"], cwd=ROOT, capture_output=True, text=True,
                          env=child_env(), timeout=300)
    last = proc.stderr.strip().splitlines()[-1]
    said = re.search(r"\(([0-9.e+]+) per s this session\)", last)
    session = float(re.search(r"\(([0-9.]+) s in this session\)", last)[1])
    assert said and float(said[1]) <= 3634 * 39 / max(session - 0.05, 1e-3), last  # 39 steps timed, not 40
