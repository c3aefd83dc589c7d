"""x-halo exchange and migration between slab ranks (every MPI call of halo/).

Per derivative evaluation (two per step):

1. ``migrate``: owned particles that left the slab go to their owner with all
   of ``state.MIGRATE`` (the n-state too: migration also happens between
   predictor and corrector). Destinations come from the layout, so a
   particle may jump several slabs (after a rebalance).
2. ``exchange``: each rank sends every neighbour the owned particles within
   delta of that neighbour's slab; they become the x-halo slots.
3. After the gradient pass, ``refresh(state, "grad")`` sends G of the very
   same particles, in the same order, to the same slots.

Why exchange G instead of a 2 delta halo: the density-diffusion term reads
G_j of halo neighbours, and G_j needs j's full support. A 2 delta halo would
let each rank compute G on its halo itself, but would double the halo
(and its neighbour searches) on every evaluation; one extra message of
3 numbers per halo particle is cheaper, and the owner's G is bit-identical
to what a serial run computes.

Counts travel before data and the receiver grows its arrays first, so no
buffer is ever truncated and no step has to be redone. Data are staged
through host memory (the GPU machine's Open MPI is not CUDA-aware), a
particle's fields packed into one float64 row (``pack.pack_rows``: exact for
every field type), so a send is one kernel and one device-to-host copy and a
receive one copy and one kernel, not one of each per field. A rank
with nothing to send still takes part in every exchange.
"""

from __future__ import annotations

import numpy as np

from ..decomp.layout import SlabLayout
from ..state import MIGRATE, ParticleState
from .pack import Scratch, compact, flag_range, gather_to_host, pack_rows, put, select_range, split, unpack_rows

_TAG_HALO = 11
_TAG_FIELD = 12


class HaloExchange:
    """Halo and migration for one rank; a one-rank run does nothing here."""

    def __init__(self, dist, layout: SlabLayout, delta: float):
        self.dist = dist
        self.delta = float(delta)
        self.set_layout(layout)
        self._send_idx: dict[int, object] = {}
        self._recv_slots: dict[int, tuple[int, int]] = {}
        self._scratch = Scratch()  # the range flags of migrate and exchange, reused every evaluation

    def set_layout(self, layout: SlabLayout) -> None:
        self.layout = layout
        self.neighbours = layout.halo_neighbours(self.dist.rank, self.delta)

    def migrate(self, state: ParticleState) -> int:
        """Send away owned particles outside this slab; returns how many arrived."""
        if self.dist.size == 1:
            return 0
        lo, hi = self.layout.bounds(self.dist.rank)
        sel = flag_range(state["x"], state.n_own, lo, hi, self._scratch)
        outgoing = [None] * self.dist.size
        if sel.count < sel.n:  # one read-back decides; nobody leaving costs no scatter
            keep, leave = split(sel)
            rows = pack_rows(state.arrays, leave, n_state=True)
            dest = self.layout.owner(rows[:, 0])
            for r in np.unique(dest):
                outgoing[r] = rows[dest == r]
            for name in MIGRATE:
                compact(state[name], keep)
            state.n_own = keep.shape[0]
        incoming = [p for p in self.dist.comm.alltoall(outgoing) if p is not None]
        return self._append_owned(state, incoming)

    def _append_owned(self, state: ParticleState, parts: list[np.ndarray]) -> int:
        n_new = sum(len(p) for p in parts)
        state.n_halo = 0
        state.reserve(state.n_own + n_new, state.n_own + n_new)
        for part in parts:
            unpack_rows(state.arrays, state.n_own, part, n_state=True)
            state.n_own += len(part)
        return n_new

    def exchange(self, state: ParticleState) -> None:
        """Fill the x-halo slots with the neighbours' particles within delta of this slab."""
        state.n_halo = 0
        if self.dist.size == 1:
            return
        payloads = {}
        for r in self.neighbours:
            lo, hi = self.layout.bounds(r)
            idx = select_range(state["x"], state.n_own, lo - self.delta, hi + self.delta, self._scratch)
            self._send_idx[r] = idx
            payloads[r] = pack_rows(state.arrays, idx)
        received = self._swap(payloads, _TAG_HALO)
        total = sum(len(received[r]) for r in self.neighbours)
        state.reserve(state.n_own, state.n_own + total)
        slot = state.n_own
        for r in self.neighbours:
            count = len(received[r])
            unpack_rows(state.arrays, slot, received[r])
            self._recv_slots[r] = (slot, count)
            slot += count
        state.n_halo = total

    def refresh(self, state: ParticleState, name: str) -> None:
        """Re-send one field of the last exchange's halo particles (e.g. "grad")."""
        if self.dist.size == 1:
            return
        payloads = {r: {name: gather_to_host(state[name], self._send_idx[r])} for r in self.neighbours}
        received = self._swap(payloads, _TAG_FIELD)
        for r in self.neighbours:
            slot, count = self._recv_slots[r]
            if len(received[r][name]) != count:
                raise RuntimeError(f"halo refresh of '{name}' from rank {r}: {len(received[r][name])} rows, expected {count}")
            put(state[name], slot, received[r][name])

    def _swap(self, payloads: dict, tag: int) -> dict:
        """Send payloads[r] to each neighbour r and receive theirs (symmetric pattern)."""
        comm = self.dist.comm
        reqs = [comm.isend(payloads[r], dest=r, tag=tag) for r in self.neighbours]
        received = {r: comm.recv(source=r, tag=tag) for r in self.neighbours}
        for req in reqs:
            req.wait()
        return received
