"""The solver step: orchestration only, over rank-local arrays.

The step never asks how many ranks there are: it calls the halo exchange
(which does nothing on one rank) and the distributor's reductions (which are
trivial on one rank), so a serial run is the degenerate case of the
distributed code path. One derivative evaluation is::

    wrap y -> migrate -> x-halo -> cell list
           -> gradient pass -> refresh G on the halo -> derivative pass

(periodic y is wrapped inside the neighbour loops, ``neighbors.py``, so there
are no image copies), and a step is two evaluations around the predictor and
the corrector (``integrator.py``), with one global CFL minimum taken from the
first.
"""

from __future__ import annotations

import logging

import numpy as np
import warp as wp

from .decomp.balance import cuts_from_histogram, imbalance
from .decomp.layout import SlabLayout
from .diagnostics import global_diagnostics, make_diagnostics_kernel
from .forces import make_derivative_kernel
from .geometry import build_particles, column_counts, column_edges
from .gradient import make_gradient_kernel
from .halo.exchange import HaloExchange
from .halo.periodic import PeriodicY
from .integrator import make_integrator, step_size
from .limiter import limiting_particle
from .mirror import build_mirrors, mirror_reflections
from .neighbors import CellList
from .params import make_params
from .precision import Precision
from .halo.pack import gather
from .state import MIGRATE, ParticleState
from .timing import PhaseTimer
from .walls import make_wall_force_kernel

log = logging.getLogger(__name__)


class ParticleLost(RuntimeError):
    """A particle went non-finite or crossed a wall, or the step collapsed; the run must stop."""


class Solver:
    """Owns one rank's state, kernels and step."""

    def __init__(self, cfg, dist, device: str, layout: SlabLayout | None = None):
        self.cfg, self.dist, self.device = cfg, dist, device
        self.prec = Precision(cfg.numerics.precision)
        self.params = make_params(cfg, self.prec)
        self._build_kernels()
        self.timer = PhaseTimer(device)  # off: benchmarks/scaling.py switches it on (timing.py)
        self.state = ParticleState(device, self.prec)
        self.cells = CellList(device, 1024, self.prec.scalar, packed=self.packed_pairs)
        delta = cfg.resolution.delta
        self.periodic_y = PeriodicY(cfg.width) if "y" in cfg.physics.periodic else None
        self.layout = layout or self.initial_layout()
        self.halo = HaloExchange(dist, self.layout, delta)
        self._set_grid_box()
        self.dt_min = wp.zeros(1, dtype=self.prec.scalar, device=device)
        self.dt = wp.zeros(2, dtype=wp.float64, device=device)  # [CFL candidate, dt used] [s]
        self._no_dt_each = wp.zeros(0, dtype=self.prec.scalar, device=device)  # per-particle brackets: not kept
        # one rank: the whole step is captured once and replayed (no MPI inside, no host reads)
        self.use_graph = cfg.numerics.graph and dist.size == 1
        self._graph, self._captured_key, self._layout_version = None, None, 0
        self.captures = 0  # how many times the step was (re)captured
        self.health = wp.zeros(4, dtype=wp.int32, device=device)
        pinned = wp.get_device(device).is_cuda
        self._host_health = wp.zeros(4, dtype=wp.int32, device="cpu", pinned=pinned)
        self._host_dt = wp.zeros(2, dtype=wp.float64, device="cpu", pinned=pinned)
        self._scratch_bufs: dict = {}
        self.n_fallback = wp.zeros(1, dtype=wp.int32, device=device)
        self.time = 0.0
        self.step_count = 0
        self.particle_steps = 0.0
        self.n_global = 0
        self.last_dt = 0.0
        # [s] below this the step has collapsed (a particle's force or closing speed blew up)
        self.dt_floor = cfg.time.dt_min_ratio * cfg.still_water_dt

    def _build_kernels(self) -> None:
        S, cfg = self.prec.scalar, self.cfg
        walls = tuple(cfg.physics.walls)
        mode = cfg.physics.density_diffusion if cfg.physics.xi > 0 else "off"  # xi = 0: the term is zero, not run
        reach = cfg.numerics.cell_reach
        periodic_y = "y" in cfg.physics.periodic
        mirror = cfg.physics.wall_model == "mirror" and bool(walls)
        penalty = walls if cfg.wall_contact > 0.0 else ()  # with mirrored walls: the backstop (walls.py)
        regs = cfg.numerics.cuda_max_registers
        packed = self.packed_pairs = cfg.numerics.pair_positions == "relative"
        fast = cfg.numerics.fast_math
        if fast and not str(self.device).startswith("cuda") and self.dist.rank == 0:
            log.warning("numerics.fast_math is set, but Warp's CPU build ignores it: "
                        "the kernels are built as with it off")
        self.k_deriv = make_derivative_kernel(S, walls=penalty, diffusion=mode, reach=reach, periodic_y=periodic_y,
                                              mirror=mirror, max_registers=regs, packed=packed,
                                              viscosity=cfg.physics.viscosity == "artificial", fast_math=fast)
        self.k_grad = (make_gradient_kernel(S, reach=reach, dim=cfg.dim, periodic_y=periodic_y, mirror=mirror,
                                            max_registers=regs, packed=packed, fast_math=fast)
                       if mode == "renormalized" else None)
        self.k_predict, self.k_correct = make_integrator(S, walls)
        self.k_wall = make_wall_force_kernel(S, penalty)
        self.mirrored = mirror
        self.mirrors = build_mirrors(cfg, self.device)
        self.k_diag = make_diagnostics_kernel(S)

    # Set-up -----------------------------------------------------------------
    def initial_layout(self) -> SlabLayout:
        """Cuts that give every rank the same share of the initial particles."""
        counts, edges = column_counts(self.cfg)
        cuts = cuts_from_histogram(counts, edges, self.dist.size, self.cfg.resolution.delta)
        return SlabLayout(cuts, self.cfg.domain.length)

    def populate(self) -> None:
        """Build this rank's initial particles from the case's fluid blocks."""
        lo, hi = self.layout.bounds(self.dist.rank)
        self.load(build_particles(self.cfg, lo, hi))

    def load(self, fields: dict[str, np.ndarray]) -> None:
        """Take host rows (x, v, drho, mass, gid) as this rank's owned particles."""
        self.state.load_owned({k: fields[k] for k in ("x", "v", "drho", "mass", "gid")})
        self.n_global = int(self.dist.sum(np.array([self.state.n_own]))[0])

    def _set_grid_box(self) -> None:
        cfg, delta = self.cfg, self.cfg.resolution.delta
        lo, hi = self.layout.extent(self.dist.rank)
        reach = cfg.numerics.cell_reach
        if self.periodic_y:  # exactly one period: the loops wrap y
            y_lo, y_hi = 0.0, cfg.width
        elif cfg.dim == 2:  # one y cell: the stencil has no y rows
            y_lo, y_hi = 0.0, 0.0
        else:
            y_lo, y_hi = -delta, cfg.width + delta
        box_lo = np.array([lo - 2 * delta, y_lo, -delta])
        box_hi = np.array([max(hi, lo) + 2 * delta, y_hi, cfg.domain.height + delta])
        self.cells.set_box(box_lo, box_hi, delta / reach, reach,
                           period_y=cfg.width if self.periodic_y else 0.0, neighbours=cfg.resolution.neighbours)

    def set_layout(self, layout: SlabLayout) -> None:
        """Adopt new slab cuts; particles move to their owners at the next evaluation."""
        self.layout = layout
        self._layout_version += 1  # a captured step holds the old grid
        self.halo.set_layout(layout)
        self._set_grid_box()

    # One evaluation and one step --------------------------------------------
    def prepare(self):
        """Wrap y, migrate, fill the x-halo, build the cell list."""
        st, phase = self.state, self.timer.phase
        with phase("migrate"):
            if self.periodic_y:
                self.periodic_y.wrap(st)
            self.halo.migrate(st)
        with phase("halo"):
            self.halo.exchange(st)
        with phase("cells"):
            return self.cells.build({name: st[name] for name in ("x", "v", "drho", "mass")}, st.n_total)

    def gradient_pass(self, grid) -> None:
        """Renormalised density gradient G on owned particles, then on the halo, then sorted."""
        st, phase = self.state, self.timer.phase
        with phase("forces"):
            wp.launch(self.k_grad, dim=st.n_own, device=self.device,
                      inputs=[self.params, grid, self.cells.sorted, st["x"], st["drho"], st["grad"],
                              self.n_fallback, self.mirrors])
        with phase("halo"):
            self.halo.refresh(st, "grad")
        with phase("cells"):
            self.cells.gather("grad", st["grad"], st.n_total)

    def evaluate(self, brackets: bool = False) -> wp.array | None:
        """Derivatives (acc, ddrho) and the CFL minimum at the current state.

        ``brackets``: also return each owned particle's CFL bracket [s] (sized after
        the migration inside ``prepare``; the failure path of a collapsed step).
        """
        st, dev = self.state, self.device
        grid = self.prepare()
        if self.k_grad is not None:
            self.gradient_pass(grid)
        self.dt_min.fill_(self.prec.big)
        each = wp.zeros(st.n_own, dtype=self.prec.scalar, device=dev) if brackets else self._no_dt_each
        with self.timer.phase("forces"):
            wp.launch(self.k_deriv, dim=st.n_own, device=dev,
                      inputs=[self.params, grid, self.cells.sorted, st["x"], st["v"], st["drho"], st["grad"],
                              st["acc"], st["ddrho"], self.dt_min, self.mirrors, each])
        return each if brackets else None

    def reorder(self) -> None:
        """Sort the owned particles by cell so neighbours sit close in memory.

        Threads of a warp then read nearby particles and the neighbour ranges are
        contiguous. Deterministic, so restarts and rank counts are unaffected.
        In place (gather to scratch, copy back): the arrays keep their
        addresses, so a captured step stays valid. The scratch is the cell
        list's sorted copies where the type matches (rebuilt before they are
        read again): the reorder keeps a buffer of its own only for gid.
        """
        st, n = self.state, self.state.n_own
        if n == 0:
            return
        self.cells.reserve(st.n_total)
        _, order = self.cells.sort_keys(st["x"], n)
        for name in MIGRATE:
            arr = st[name]
            tmp = self._scratch(arr.dtype, n)
            gather(arr, order, tmp, n)
            wp.copy(arr, tmp, count=n)

    def _scratch(self, dtype, n: int) -> wp.array:
        """A device buffer of at least n elements of dtype: a sorted copy, else one kept here (grown by 25 %)."""
        for arr in self.cells.sorted_arrays():
            if arr.dtype == dtype and arr.shape[0] >= n:
                return arr[:n]
        buf = self._scratch_bufs.get(dtype)
        if buf is None or buf.shape[0] < n:
            buf = wp.empty(max(n, int(1.25 * (buf.shape[0] if buf is not None else 0))), dtype=dtype,
                           device=self.device)
            self._scratch_bufs[dtype] = buf
        return buf[:n]

    def _advance(self, host_dt: bool):
        """Launch one step's work: evaluation, dt, predictor, evaluation, corrector.

        ``host_dt``: the global CFL minimum goes through the host (several
        ranks) and (candidate, dt used) [s] are returned; otherwise dt stays
        on the device, nothing here reads back and None is returned, so the
        sequence can be captured. On a bad dt the host path stops after the
        predictor (which names the bad particles); the device path runs on
        with dt = 0, which moves nothing.
        """
        st = self.state
        self.n_fallback.zero_()
        self.evaluate()
        if host_dt:
            with self.timer.phase("reduce"):
                raw = self.cfg.time.cfl * self.dist.min(float(self.dt_min.numpy()[0]) if st.n_own else np.inf)
            dts = (raw, raw if np.isfinite(raw) and raw > 0.0 else 0.0)
            self.dt.assign(np.array(dts))
        else:
            wp.launch(step_size, dim=1, inputs=[self.dt_min, wp.float64(self.cfg.time.cfl), self.dt],
                      device=self.device)
        self.health.zero_()
        self._integrate(self.k_predict)
        if host_dt and dts[1] == 0.0:
            return dts
        self.n_fallback.zero_()  # the diagnostic counts the particles of one evaluation, the corrector's
        self.evaluate()
        self._integrate(self.k_correct)
        return dts if host_dt else None

    def _integrate(self, kernel) -> None:
        """Launch the predictor or the corrector (same arguments) on the owned particles."""
        st = self.state
        with self.timer.phase("integrate"):
            wp.launch(kernel, dim=st.n_own, device=self.device,
                      inputs=[self.params, st["x"], st["v"], st["drho"], st["acc"], st["ddrho"], self.dt,
                              st["v0"], st["drho0"], st["gid"], self.health])

    def _graph_key(self) -> tuple:
        """What a captured step depends on: array addresses, counts, the grid."""
        st, c = self.state, self.cells
        # keys.ptr stands for every cell-list buffer: CellList._alloc replaces them together
        return (tuple(a.ptr for a in st.arrays.values()), st.n_own, st.n_total,
                c.keys.ptr, c.lb.ptr, self._layout_version)

    def _replay(self) -> None:
        """Run the step as a captured graph, capturing it when what it depends on changed."""
        self.cells.reserve(self.state.n_total)  # no allocation inside the capture
        key = self._graph_key()
        if key != self._captured_key:
            with wp.ScopedCapture(device=self.device) as capture:
                self._advance(host_dt=False)
            self._graph, self._captured_key = capture.graph, key
            self.captures += 1
        wp.capture_launch(self._graph)

    def step(self) -> float:
        """Advance one predictor-corrector step; returns dt [s]."""
        every = self.cfg.numerics.reorder_every
        if every and self.step_count % every == 0:
            with self.timer.phase("cells"):
                self.reorder()
        graph = self.use_graph and self.state.n_own
        if graph:
            self._replay()
        else:
            dts = self._advance(host_dt=True)
        # one synchronisation per step: the health counters (and a captured step's dt) come back together
        wp.copy(self._host_health, self.health)
        if graph:
            wp.copy(self._host_dt, self.dt)
        wp.synchronize_device(self.device)
        raw, dt = (float(v) for v in self._host_dt.numpy()) if graph else dts
        if dt == 0.0:
            self._check_health()
            raise ParticleLost(f"time step is not finite at t = {self.time:.6g} s (CFL candidate {raw:.3g} s): "
                               "the state is no longer finite")
        self._check_health()
        if dt < self.dt_floor:
            raise ParticleLost(self._collapse_message(dt))
        self.time += dt
        self.step_count += 1
        self.particle_steps += self.n_global
        self.last_dt = dt
        return dt

    def _collapse_message(self, dt: float) -> str:
        """Why the run stops on a collapsed step: the particle that sets it, the fastest, the most accelerated."""
        (vmax, gv), (amax, ga) = self._largest("v"), self._largest("acc")
        return (f"time step collapsed at step {self.step_count + 1} (t = {self.time:.6g} s): dt = {dt:.6g} s is "
                f"below {self.dt_floor:.6g} s, time.dt_min_ratio = {self.cfg.time.dt_min_ratio:g} times the "
                f"still-water step cfl h / c_s = {self.cfg.still_water_dt:.4g} s; {self._limiter()}; largest speed "
                f"{vmax:.3g} m/s "
                f"at global id {gv}, largest acceleration {amax:.3g} m/s^2 at global id {ga}")

    def _limiter(self) -> str:
        """The sentence naming the particle whose CFL bracket is the smallest (one more evaluation; all ranks)."""
        st, cfg = self.state, self.cfg
        each = self.evaluate(brackets=True)
        fields = {k: st[k].numpy()[: st.n_total] for k in ("x", "v", "gid")}
        fields["acc"] = st["acc"].numpy()
        local = limiting_particle(each.numpy(), fields, st.n_own, h=cfg.h, cs=cfg.sound_speed,
                                  delta=cfg.resolution.delta, dx=cfg.dx,
                                  period_y=cfg.width if self.periodic_y else 0.0,
                                  reflections=mirror_reflections(cfg) if self.mirrored else None,
                                  eta2=cfg.closing_eta2)
        return min(self.dist.allgather(local))[1]

    def _largest(self, name: str) -> tuple[float, int]:
        """(largest |field| over all ranks' owned particles, its global id); copies to the host (failure path only)."""
        st = self.state
        norm = np.linalg.norm(st[name].numpy()[: st.n_own], axis=1) if st.n_own else np.zeros(0)
        i = int(np.argmax(norm)) if norm.size else -1
        local = float(norm[i]) if norm.size else -1.0
        top = self.dist.max(local)
        gid = int(st["gid"].numpy()[i]) if norm.size and local == top else -1
        return top, int(self.dist.max(float(gid)))

    def _check_health(self) -> None:
        """Raise ParticleLost naming the particles the step found bad (all ranks agree).

        Reads the host copy of the health counters that ``step`` fetched.
        """
        count, gid, count_in, gid_in = self._host_health.numpy()
        with self.timer.phase("reduce"):
            bad = self.dist.sum(np.array([count, count_in], dtype=np.float64))
        if bad.sum() == 0:
            return
        where, n, g = ("at the start of", bad[1], gid_in if count_in else -1) if bad[1] else \
            ("during", bad[0], gid if count else -1)
        worst = int(self.dist.max(float(g)))
        raise ParticleLost(f"{int(n)} particle(s) non-finite or through a wall {where} step {self.step_count + 1} "
                           f"(t = {self.time:.6g} s), e.g. global id {worst}")

    # Load balance -----------------------------------------------------------
    def maybe_rebalance(self) -> bool:
        """Move the cuts if the owned counts are off by more than the threshold."""
        dec = self.cfg.decomp
        if self.dist.size == 1 or dec.rebalance_every == 0 or self.step_count % dec.rebalance_every:
            return False
        return self.rebalance()

    def rebalance(self) -> bool:
        """Cut at the owned particles' present x if their counts are off by more than the threshold (all ranks)."""
        counts = self.dist.allgather(self.state.n_own)
        if imbalance(counts) <= self.cfg.decomp.rebalance_threshold:
            return False
        length, edges = self.cfg.domain.length, column_edges(self.cfg)  # the bins of the initial cut's histogram
        x = self.state["x"].numpy()[: self.state.n_own, 0]
        hist = self.dist.sum(np.histogram(np.clip(x, 0, edges[-1] - 1e-12), bins=edges)[0].astype(float))
        cuts = cuts_from_histogram(hist, edges, self.dist.size, self.cfg.resolution.delta)
        self.set_layout(SlabLayout(cuts, length))
        log.info("rebalanced at step %d: counts %s -> cuts %s", self.step_count, counts,
                 ", ".join(f"{c:.4f}" for c in cuts))
        return True

    # Diagnostics ------------------------------------------------------------
    def diagnostics(self) -> dict[str, float]:
        """Global count, mass, momentum, energies, largest speed, mean density, wall forces [N].

        Wall forces are the penalty forces; with mirrored walls they are NaN
        (not measured: the ghost pairs act through the pressure sum).
        """
        cfg = self.cfg
        out = global_diagnostics(self.k_diag, self.state, self.dist, cfg.physics.gravity, cfg.physics.rho0)
        lower = wp.zeros(3, dtype=wp.float64, device=self.device)
        upper = wp.zeros(3, dtype=wp.float64, device=self.device)
        if self.state.n_own:
            st = self.state
            wp.launch(self.k_wall, dim=st.n_own, inputs=[self.params, st["x"], st["v"], st["mass"], lower, upper],
                      device=self.device)
        forces = self.dist.sum(np.concatenate([lower.numpy(), upper.numpy()]))
        if self.mirrored:  # the ghost pairs carry the wall load inside the pressure sum: not a separate force
            forces[:] = np.nan
        out.update(bottom_force=forces[2], left_force=forces[0], right_force=forces[3])
        out["fallback"] = self.dist.sum(self.n_fallback.numpy().astype(float))[0]  # particles at L = I, last evaluation
        return out
