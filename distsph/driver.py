"""One run from start (or checkpoint) to end: the schedule around the solver step.

The driver owns what a run writes into its directory (docs/run_layout.md;
``run_dir.py`` makes or refuses the folder itself), the writers, the
sampling and checkpoint clocks and the progress line; the solver owns the
physics. Events (snapshot, sample, checkpoint) fire at the end of the first
step whose time reaches them: dt is never shortened to hit an output time,
so a restarted run takes exactly the steps of an uninterrupted one.

A run that loses a particle (non-finite, or through a wall) or whose step collapses stops with
``ParticleLost``: nothing more is written, the last checkpoint stays the
newest, and the CLI exits with status 3.
"""

import logging
import math
import signal
import time as wallclock
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from .config import Config
from .decomp.layout import SlabLayout
from .geometry import fill_text, filled_levels
from .provenance import card_name, commit_id
from .run_dir import RunDirError
from .sampling import SurfaceSampler
from .solver import ParticleLost, Solver
from .state import HALO

log = logging.getLogger(__name__)

CHECKPOINT_FIELDS = ("x", "v", "drho", "mass", "gid")


@dataclass
class Clock:
    """Next simulated time of a periodic event; interval 0 disables it."""

    interval: float
    count: int = 0

    def due(self, t: float) -> bool:
        return self.interval > 0 and t >= (self.count + 1) * self.interval * (1 - 1e-12)

    def advance(self, t: float) -> None:
        self.count = int(np.floor(t / self.interval * (1 + 1e-12))) if self.interval > 0 else 0


@dataclass
class RunStats:
    """Wall-time bookkeeping [s]. The run's wall time (``wall``: run.h5 /meta ``wall_time_s``, the cost a
    study compares) is the stepping and its output after this session's first step: it leaves out the
    set-up up to the end of that step (``setup_s``: particles, writers and the kernels' build, where a
    cold Warp cache compiles each kernel variant on its first launch, which would charge a study's first
    point of each physics for it), at the price of one step in a run's thousands. ``session`` and
    ``time.wall_limit`` count the set-up, since a batch slot does."""

    wall_start: float = field(default_factory=wallclock.perf_counter)
    wall_before: float = 0.0  # wall time of earlier sessions (restart)
    setup_s: float = 0.0  # this session's set-up to the end of its first step, kernel builds included
    io_time: float = 0.0
    last_progress: float = field(default_factory=wallclock.perf_counter)
    steps_at_progress: int = 0
    psteps_at_progress: float = 0.0
    psteps_at_setup: float = 0.0  # this session's particle-steps by the end of its first step

    def session(self) -> float:
        return wallclock.perf_counter() - self.wall_start

    def wall(self) -> float:
        return self.wall_before + self.session() - self.setup_s


class Run:
    """A run of one case on this rank."""

    def __init__(self, cfg: Config, dist, device: str, out: Path, *, restart: bool = False,
                 restart_note: str | None = None):
        self.cfg, self.dist, self.out = cfg, dist, Path(out)
        self.devices = dist.allgather(device)
        self.cards = dist.allgather(card_name(device))
        self.commit = dist.bcast(commit_id() if dist.rank == 0 else None)  # rank 0 asks git, once a run
        self.stats = RunStats()
        self.checkpoint = None
        self.snapshot_step = -1    # step of the newest snapshot (-1: none yet)
        self.checkpoint_step = -1  # step of the newest checkpoint (-1: none yet)
        self.restarted = restart
        if restart:
            self._restore(device)
            if restart_note and dist.rank == 0:  # said once the checkpoint it names has been read
                log.warning("%s", restart_note)
        else:
            self.solver = Solver(cfg, dist, device)
            self.solver.populate()
        if dist.rank == 0:  # on restart too: --set overrides (e.g. time.end) are part of the run now
            (self.out / "config.toml").write_text(cfg.to_toml())
            for note in cfg.advisories():
                log.warning("%s", note)
        s = self.solver
        self.snap_clock = Clock(cfg.output.interval)
        self.sample_clock = Clock(cfg.output.sample_interval)
        self.ckpt_clock = Clock(cfg.output.checkpoint_interval)
        for c in (self.snap_clock, self.sample_clock, self.ckpt_clock):
            c.advance(s.time)
        self.last_ckpt_wall = wallclock.perf_counter()
        self.wall_ckpt_due = False  # output.checkpoint_wall passed on some rank (_step_limit)
        self.sampler = SurfaceSampler(cfg.domain.length, cfg.sample_cell, cfg.dx, cfg.output.gauges, device)
        self._open_writers(restart_time=s.time if restart else None)

    # Set-up -----------------------------------------------------------------
    def _restore(self, device: str) -> None:
        from .io._collective import CollectiveIOError
        from .io.checkpoint import read_checkpoint, read_manifest
        from .restart import newest_intact

        path, problem = self.dist.bcast(newest_intact(self.out) if self.dist.rank == 0 else None)
        if problem:  # a piece cut short or of another step: every rank exits 2 before anything is written
            raise RunDirError(problem)

        manifest = self.dist.bcast(read_manifest(path) if self.dist.rank == 0 else None)
        same = manifest["n_ranks"] == self.dist.size
        solver = Solver(self.cfg, self.dist, device, layout=None)
        restored = False  # the checkpoint's own cuts (same rank count), else the case fill's
        if same:
            cuts = tuple(np.atleast_1d(manifest["scalars"].get("cuts", np.array([]))).tolist())[: self.dist.size - 1]
            if len(cuts) == self.dist.size - 1:
                solver.set_layout(SlabLayout(cuts, self.cfg.domain.length))
                restored = True
        lo, hi = solver.layout.bounds(self.dist.rank)
        try:
            fields, scalars, _ = read_checkpoint(path, self.dist.comm,
                                                 select=lambda f: (f["x"][:, 0] >= lo) & (f["x"][:, 0] < hi))
        except CollectiveIOError as exc:  # raised on every rank: exit 2 together, naming what is left
            raise RunDirError(self._unreadable(Path(path), manifest["step"], exc)) from exc
        solver.load(fields)
        solver.time = float(scalars["time"])
        solver.step_count = int(scalars["step"])
        if not restored and self.cfg.decomp.rebalance_every:  # cuts from the case's fill, not today's water
            solver.rebalance()
        solver.particle_steps = float(scalars.get("particle_steps", 0.0))
        self.stats.psteps_at_setup = solver.particle_steps  # a session that steps none rates none
        self.stats.wall_before = float(scalars.get("wall_time", 0.0))
        self.stats.io_time = float(scalars.get("io_time", 0.0))
        # the first progress line's rate and ETA count from here, not from step 0
        self.stats.steps_at_progress, self.stats.psteps_at_progress = solver.step_count, solver.particle_steps
        self.snapshot_step = int(scalars.get("snapshot_step", -1))
        self.checkpoint_step = solver.step_count
        self.solver = solver
        log.info("restarted from %s at t = %.6g s, step %d (%s)", path, solver.time, solver.step_count,
                 "same rank count" if same else f"new rank count: {manifest['n_ranks']} -> {self.dist.size}")

    def _open_writers(self, restart_time) -> None:
        from .io.hdf5 import HDF5RunWriter
        from .io.vtk import VTKSeriesWriter, trim_series

        cfg, comm = self.cfg, self.dist.comm
        compression = None if cfg.output.vtk_compression == "none" else cfg.output.vtk_compression
        self.vtk = VTKSeriesWriter(self.out, comm, restart_time=restart_time,
                                   compression=compression) if cfg.output.vtk else None
        if self.vtk is None and restart_time is not None:  # an earlier session's series: cut as run.h5 is
            trim_series(self.out, comm, restart_time)
        self.h5 = None
        if cfg.output.hdf5:
            meta = {"config_toml": cfg.to_toml(), "version": __version__, "n_ranks": self.dist.size,
                    "devices": ",".join(self.devices), "cards": ",".join(self.cards), "commit": self.commit,
                    "n_particles": self.solver.n_global}
            surface = {"depth_nominal": cfg.physics.depth, "depth_filled": min(filled_levels(cfg)),
                       "dx": cfg.dx, "delta": cfg.resolution.delta, "length": cfg.domain.length,
                       "sample_interval": cfg.output.sample_interval}
            self.h5 = HDF5RunWriter(self.out, comm, metadata=meta, surface_attrs=surface,
                                    surface_x=self.sampler.x, gauge_x=self.sampler.gauge_x,
                                    restart_time=restart_time)

    def _unreadable(self, path: Path, step: int, exc: Exception) -> str:
        """The message for a checkpoint whose pieces passed the search but cannot be read, naming the newest
        older intact one (rank 0's words, on every rank)."""
        from .io.checkpoint import latest_checkpoint
        from .restart import damaged_text

        return self.dist.bcast(damaged_text(self.out, latest_checkpoint(self.out, before=step),
                                            [(path, f"cannot be read ({exc})")]) if self.dist.rank == 0 else None)

    # The loop ---------------------------------------------------------------
    def execute(self) -> dict:
        """Step to the end time; returns the final diagnostics.

        SIGTERM or SIGINT (a batch system's time limit, Ctrl-C) does not kill
        the run: it finishes the step, every rank agrees within 10 steps, the
        state is checkpointed and ``self.signalled`` names the signal (the CLI
        then exits with status 4; continue with ``--restart``).
        """
        self.signalled, self.signal_agreed = None, False
        previous = {sig: signal.signal(sig, self._on_signal) for sig in (signal.SIGTERM, signal.SIGINT)}
        try:
            return self._loop()
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)

    def _device_words(self) -> str:
        """Each rank's device and its card, "cuda:0 NVIDIA H100 80GB HBM3, cuda:1 ..."."""
        return ", ".join(f"{d} {c}" for d, c in zip(self.devices, self.cards))

    def _on_signal(self, signum, frame) -> None:
        self.signalled = signal.Signals(signum).name

    def _loop(self) -> dict:
        s, cfg = self.solver, self.cfg
        log.info("run %s: %d particles on %d rank(s) [%s], dx = %.4g m, c_s = %.4g m/s; commit %s",
                 cfg.case.name, s.n_global, self.dist.size, self._device_words(), cfg.dx, cfg.sound_speed,
                 self.commit)
        self._io_before = self.stats.io_time  # earlier sessions' output time (a restart)
        if s.step_count == 0 and not self.restarted:  # a checkpoint of step 0 was written after these
            _log_fill(cfg)
            self._events(force_snapshot=True)
        try:
            while not self._reached_end() and not self._step_limit():
                s.step()
                if not self.stats.setup_s:
                    self._first_step_done()
                s.maybe_rebalance()
                self._events()
                self._progress()
        except ParticleLost as exc:  # every rank raises it with the same message: said once
            if self.dist.rank == 0:
                log.error("stopping: %s; %s", exc, self._kept())
            self._close()
            raise
        self._late_signal()  # before the last line, which says why the run ended
        final = self._finish()
        self._late_signal()  # one during the final output
        return final

    def _first_step_done(self) -> None:
        """End the session's set-up: the wall time and the progress rate count from here."""
        st = self.stats
        st.setup_s, st.last_progress = st.session(), wallclock.perf_counter()
        st.psteps_at_setup = self.solver.particle_steps
        st.io_time = self._io_before  # t = 0's output (its first writes and kernel builds) was set-up too
        st.steps_at_progress, st.psteps_at_progress = self.solver.step_count, self.solver.particle_steps
        log.info("set-up and first step: %.1f s (kernel builds included; not in the run's wall time)",
                 st.setup_s)

    def _kept(self) -> str:
        """What a stopped run leaves to continue from (rank 0 reads the run directory, to say it)."""
        from .io.checkpoint import latest_checkpoint, read_manifest

        last = latest_checkpoint(self.out)
        if last is None:
            return "no checkpoint had been written yet (start the run again)"
        return (f"the last checkpoint is kept: {last.name} at t = {read_manifest(last)['time']:.6g} s "
                f"(to go on from it with other settings: distsph run --restart {self.out} --set KEY=VALUE)")

    def _step_limit(self) -> bool:
        """True at time.max_steps, at time.wall_limit (this session's wall time) or after SIGTERM/SIGINT.

        Every 10 steps, in one reduction; that reduction also decides whether any rank's
        output.checkpoint_wall has passed, and sets ``self.wall_ckpt_due`` for the next ``_events``.
        """
        cfg, s = self.cfg.time, self.solver
        if cfg.max_steps > 0 and s.step_count >= cfg.max_steps:
            return True
        if s.step_count % 10:
            return False
        over = cfg.wall_limit > 0 and self.stats.session() > cfg.wall_limit
        every = self.cfg.output.checkpoint_wall  # the wall-time checkpoint rides on this check's one reduction
        ckpt = every > 0 and wallclock.perf_counter() - self.last_ckpt_wall > every
        said = self.dist.sum(np.array([over, self.signalled is not None, ckpt], dtype=np.float64)) > 0
        stop, self.wall_ckpt_due = said[:2], bool(said[2])
        if stop[1]:  # every rank stops at the same step; rank 0 says why, once
            self.signalled, self.signal_agreed = self._signals_named(), True
        if self.dist.rank == 0 and stop[0]:
            log.warning("wall limit %.0f s reached at t = %s s (step %d): checkpointing; "
                        "continue with distsph run --restart %s",
                        cfg.wall_limit, sim_time(s.time), s.step_count, self.out)
        if self.dist.rank == 0 and stop[1]:
            log.warning("stopping on %s at t = %s s (step %d): checkpointing; continue with "
                        "distsph run --restart %s",
                        self.signalled, sim_time(s.time), s.step_count, self.out)
        return bool(stop.any())

    def _late_signal(self) -> None:
        """A signal that came after the last stop check, as the run reached time.end or time.max_steps: the
        run ended for that reason on every rank (exit 0, its last line says which), the signal is logged by the
        ranks that got it. Counted, it gave exit 4 beside "done" on those ranks only."""
        if self.signalled and not self.signal_agreed:
            log.warning("%s came as the run ended (%s): it is not what stopped the run", self.signalled,
                        "time.end reached" if self._reached_end() else self._stop_cause())
            self.signalled = None

    def _signals_named(self) -> str:
        """The signals the ranks got, the same words on every rank: "SIGINT", "SIGTERM on rank 1 of 2"."""
        got = self.dist.allgather(self.signalled)
        names = sorted({g for g in got if g})
        if len(names) == 1 and all(got):
            return names[0]
        return ", ".join(f"{n} on rank{'s' if got.count(n) > 1 else ''} "
                         f"{', '.join(str(r) for r, g in enumerate(got) if g == n)} of {len(got)}"
                         for n in names)

    def _events(self, force_snapshot: bool = False) -> None:
        s, t0 = self.solver, wallclock.perf_counter()
        if (force_snapshot and self.snap_clock.interval > 0) or self.snap_clock.due(s.time):
            self.snap_clock.advance(s.time)
            self.snapshot()
        if self.sample_clock.due(s.time) or (force_snapshot and self.sample_clock.interval > 0):
            self.sample_clock.advance(s.time)
            self.sample()
        wall_due, self.wall_ckpt_due = self.wall_ckpt_due, False  # set by _step_limit's reduction
        if self.ckpt_clock.due(s.time) or wall_due:
            self.ckpt_clock.advance(s.time)
            self.write_checkpoint()
        self.stats.io_time += wallclock.perf_counter() - t0

    def _progress(self) -> None:
        st, s = self.stats, self.solver
        now = wallclock.perf_counter()
        if now - st.last_progress < self.cfg.output.progress_interval:
            return
        rate = (s.particle_steps - st.psteps_at_progress) / (now - st.last_progress)
        steps_rate = (s.step_count - st.steps_at_progress) / (now - st.last_progress)
        left = (self.cfg.time.end - s.time) / max(s.last_dt, 1e-30) / max(steps_rate, 1e-30)
        log.info("t = %s s / %.4g  step %d  dt = %.3e s  %.3g particle-steps/s  ETA %s",
                 sim_time(s.time), self.cfg.time.end, s.step_count, s.last_dt, rate, _hms(left))
        st.last_progress, st.steps_at_progress, st.psteps_at_progress = now, s.step_count, s.particle_steps

    # Output -----------------------------------------------------------------
    def fields(self) -> dict[str, np.ndarray]:
        """This rank's owned particles as the point fields of docs/run_layout.md."""
        st, cfg = self.solver.state, self.cfg
        host = st.owned_numpy(HALO)
        drho = host["drho"].astype(np.float64)
        return {"position": host["x"], "velocity": host["v"], "density": cfg.physics.rho0 + drho,
                "pressure": (cfg.sound_speed**2 * drho).astype(host["v"].dtype),
                "rank": np.full(st.n_own, self.dist.rank, dtype=np.int32), "gid": host["gid"].astype(np.int64)}

    def snapshot(self) -> None:
        s, t0 = self.solver, wallclock.perf_counter()
        fields = self.fields()
        if self.vtk:
            self.vtk.write(s.step_count, s.time, fields)
        t_vtk = wallclock.perf_counter()
        if self.h5:
            self.h5.write_snapshot(s.step_count, s.time, fields)
        t_h5 = wallclock.perf_counter()
        self.snapshot_step = s.step_count
        d = s.diagnostics()
        per = "/m" if self.cfg.dim == 2 else ""  # 2D: per metre of width
        bottom = ("n/a (mirrored walls)" if math.isnan(d["bottom_force"])
                  else "n/a (no step yet)" if s.step_count == 0 else f"{d['bottom_force']:.5g} N{per}")
        parts = [f"{name} {t:.4f} s" for name, t, on in (("VTK", t_vtk - t0, self.vtk), ("HDF5", t_h5 - t_vtk, self.h5))
                 if on]
        log.info("output t = %s s step %d: N = %d, mass = %.6g kg%s, momentum = (%.3g, %.3g, %.3g) kg m/s%s, "
                 "KE = %.4g J%s, PE = %.6g J%s, max |v| = %.4g m/s, bottom force = %s; written in %.4f s%s",
                 sim_time(s.time), s.step_count, d["count"], d["mass"], per, d["px"], d["py"], d["pz"], per,
                 d["kinetic"], per, d["potential"], per, d["vmax"], bottom, t_h5 - t0,
                 f" ({', '.join(parts)})" if parts else "")

    def sample(self) -> None:
        height, gauges = self.sampler.sample(self.solver.state, self.dist)
        if self.h5:
            self.h5.append_samples(self.solver.time, height, gauges)

    def write_checkpoint(self) -> None:
        from .io.checkpoint import write_checkpoint

        s = self.solver
        host = s.state.owned_numpy(CHECKPOINT_FIELDS)
        scalars = {"time": s.time, "step": s.step_count, "particle_steps": s.particle_steps,
                   "wall_time": self.stats.wall(), "io_time": self.stats.io_time,
                   "snapshot_step": self.snapshot_step, "cuts": np.array(s.layout.cuts, dtype=np.float64)}
        path = write_checkpoint(self.out, self.dist.comm, step=s.step_count, time=s.time, fields=host,
                                scalars=scalars, config_toml=self.cfg.to_toml())
        self.last_ckpt_wall = wallclock.perf_counter()
        self.checkpoint = path
        self.checkpoint_step = s.step_count

    def _finish(self) -> dict:
        s, t0 = self.solver, wallclock.perf_counter()
        # The final state is written once: not again when the last step's events already did.
        if self.snap_clock.interval > 0 and self.snapshot_step != s.step_count:
            self.snapshot()
        if self.checkpoint_step != s.step_count:
            self.write_checkpoint()
        self.stats.io_time += wallclock.perf_counter() - t0
        final = s.diagnostics()
        wall = self.stats.wall()
        if self.h5:
            self.h5.update_metadata(wall_time_s=wall, particle_steps=s.particle_steps, steps=s.step_count,
                                    io_time_s=self.stats.io_time, time_s=s.time, time_end_s=self.cfg.time.end)
        self._close()
        session = self.stats.session() - self.stats.setup_s
        since = f" since t = 0 ({session:.1f} s in this session)" if self.stats.wall_before > 0 else ""
        stepped = s.particle_steps - self.stats.psteps_at_setup  # the first step is set-up, as in the wall time
        rate = (f"{stepped / session:.3g} per s this session" if stepped > 0 and session > 0
                else "no step timed: the first is set-up")
        log.info("%s: t = %s s, %d steps, %.3g particle-steps in %.1f s wall%s (%s), output %.1f %%",
                 self._ended(), sim_time(s.time), s.step_count, s.particle_steps, wall, since, rate,
                 100 * self.stats.io_time / max(wall, 1e-9))
        final.update(wall=wall, particle_steps=s.particle_steps, steps=s.step_count, io_time=self.stats.io_time)
        return final

    def _reached_end(self) -> bool:
        """Whether the solver's time has reached time.end (to a relative 1e-12)."""
        return self.solver.time >= self.cfg.time.end * (1 - 1e-12)

    def _ended(self) -> str:
        """The last line's first words: done, or what stopped the run before time.end."""
        if self._reached_end():
            return "done"
        more = " --set time.max_steps=0" if self._stop_cause().startswith("time.max_steps") else ""
        # (max_steps counts from t = 0: the restart needs another, 0 for none)
        return f"stopped before time.end by {self._stop_cause()}; distsph run --restart {self.out}{more} continues"

    def _stop_cause(self) -> str:
        """What stopped the run before time.end: the agreed signal, time.max_steps or time.wall_limit."""
        s, cfg = self.solver, self.cfg.time
        if self.signalled and self.signal_agreed:
            return f"{self.signalled}"
        if cfg.max_steps > 0 and s.step_count >= cfg.max_steps:
            return f"time.max_steps = {cfg.max_steps}"
        return f"time.wall_limit = {cfg.wall_limit:g} s"

    def _close(self) -> None:
        if self.h5:
            self.h5.close()
            self.h5 = None


def sim_time(t: float) -> str:
    """A simulated time [s] for the log: 4 decimals, or 4 digits below 1 ms (a first output at
    t = 3e-5 s read 't = 0.0000 s')."""
    return f"{t:.4f}" if t == 0 or abs(t) >= 1e-3 else f"{t:.3e}"


def _hms(seconds: float) -> str:
    if not np.isfinite(seconds):
        return "?"
    seconds = int(seconds)
    return f"{seconds // 3600:d}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


def _log_fill(cfg) -> None:
    """Log how the lattice rounded each block's top and width (geometry.py) and the deltas that fill H exactly."""
    levels, widths, layers = fill_text(cfg)
    log.info("filled levels %s; widths %s; H = %.4g m fills %s", levels, widths, cfg.physics.depth, layers)
