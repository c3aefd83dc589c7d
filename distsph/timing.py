"""Wall time of the step's phases, per rank (for benchmarks; off in runs).

``PhaseTimer`` adds up the wall time [s] spent in each named phase of the
eager step (the multi-rank path: several ranks, or ``numerics.graph =
false``). Switched on, it synchronises the device when a phase starts and
when it ends, so a GPU's queued kernels are charged to the phase that
launched them, not to the next host read; that synchronisation is why it is
off by default (``Solver.timer`` is then a timer whose ``phase`` returns one
shared null context: no clock read, no synchronisation). A captured one-rank
step replays as one graph and is not split.

The phases the solver names (``solver.py``):

- ``migrate``: particles that left the slab sent to their owner;
- ``halo``: the x-halo exchange and the refresh of G on it;
- ``cells``: the cell list (sort, lower bounds, sorted copies) and the reorder;
- ``forces``: the gradient and derivative kernels;
- ``integrate``: predictor and corrector;
- ``reduce``: the global CFL minimum (allreduce) and the health counters' sum.

Time spent waiting for a slower rank falls inside ``migrate``, ``halo`` and
``reduce``, where the ranks meet; ``benchmarks/scaling.py`` separates it as
the spread of the other phases across ranks.
"""

from __future__ import annotations

import contextlib
import time

import warp as wp

PHASES = ("migrate", "halo", "cells", "forces", "integrate", "reduce")


class PhaseTimer:
    """Accumulated wall time per phase [s]; ``enabled = False`` makes ``phase`` free."""

    def __init__(self, device: str, enabled: bool = False):
        self.device, self.enabled = device, enabled
        self.totals = dict.fromkeys(PHASES, 0.0)
        self._null = contextlib.nullcontext()

    def phase(self, name: str):
        """Context manager charging the time inside it to ``name`` (one of PHASES)."""
        if not self.enabled:
            return self._null
        return self._timed(name)

    @contextlib.contextmanager
    def _timed(self, name: str):
        wp.synchronize_device(self.device)
        t0 = time.perf_counter()
        try:
            yield
        finally:
            wp.synchronize_device(self.device)
            self.totals[name] += time.perf_counter() - t0

    def reset(self) -> None:
        self.totals = dict.fromkeys(PHASES, 0.0)
