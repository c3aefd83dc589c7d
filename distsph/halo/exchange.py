"""x-halo exchange and migration between slab ranks (every MPI call of halo/).

Per derivative evaluation (two per step):

1. ``migrate``: owned particles that left the slab go to their owner with all
   of ``state.MIGRATE`` (the n-state too: migration also happens between
   predictor and corrector). Destinations come from the layout, so a
   particle may jump several slabs (after a rebalance).
2. ``exchange``: each rank sends every neighbour the owned particles within
   delta (1 + ``HALO_MARGIN``) of that neighbour's slab; they become the
   x-halo slots (the margin: the kernels' r^2 < delta^2 in float32 can count
   a pair ~1e-7 delta beyond delta).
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

Messages are NumPy buffers (mpi4py's upper-case ``Isend``/``Irecv``,
``Alltoall``/``Alltoallv``), received straight into arrays of the announced
size, not pickled objects: pickling copies every row twice more (0.84 ms
for a 30,000-row halo of 9 columns on the CPU container, the size of a
slab's face in case e), and a refresh needs no count at all (the rows are
the last exchange's).
"""

from __future__ import annotations

import numpy as np

from ..decomp.layout import SlabLayout
from ..state import MIGRATE, ParticleState
from .pack import (Scratch, compact, flag_range, gather_to_host, pack_rows, put, row_width, select_range, split,
                   unpack_rows)

HALO_MARGIN = 1e-6  # relative: ten times float32's rounding of a pair distance
_TAG_HALO = 11
_TAG_FIELD = 12
_TAG_COUNT = 100  # + the data's tag


class HaloExchange:
    """Halo and migration for one rank; a one-rank run does nothing here."""

    def __init__(self, dist, layout: SlabLayout, delta: float):
        self.dist = dist
        # The halo reaches a hair past delta: the kernels test r^2 < delta^2 in the arithmetic precision, and
        # float32 rounds a pair up to ~1e-7 delta beyond it inside (the selection here is exact, float64)
        self.delta = float(delta) * (1.0 + HALO_MARGIN)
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
        rows, dest = np.empty((0, row_width(True))), np.empty(0, dtype=np.int64)
        if sel.count < sel.n:  # one read-back decides; nobody leaving costs no scatter
            keep, leave = split(sel)
            rows = pack_rows(state.arrays, leave, n_state=True)
            dest = self.layout.owner(rows[:, 0])
            for name in MIGRATE:
                compact(state[name], keep)
            state.n_own = keep.shape[0]
        return self._append_owned(state, self._alltoall_rows(rows, dest))

    def _alltoall_rows(self, rows: np.ndarray, dest: np.ndarray) -> np.ndarray:
        """Every rank's rows for this one, by source rank (each source's in its order): counts, then rows."""
        from mpi4py import MPI  # here, not on import: importing distsph must not initialise MPI

        comm, size, width = self.dist.comm, self.dist.size, rows.shape[1]
        order = np.argsort(dest, kind="stable")  # by destination, each destination's rows in their order
        send = np.ascontiguousarray(rows[order])
        counts = np.bincount(dest, minlength=size).astype(np.int64)
        got = np.empty(size, dtype=np.int64)
        comm.Alltoall(counts, got)
        recv = np.empty((int(got.sum()), width))
        comm.Alltoallv([send, counts * width, _offsets(counts) * width, MPI.DOUBLE],
                       [recv, got * width, _offsets(got) * width, MPI.DOUBLE])
        return recv

    def _append_owned(self, state: ParticleState, rows: np.ndarray) -> int:
        n_new = len(rows)
        state.n_halo = 0
        state.reserve(state.n_own + n_new, state.n_own + n_new)
        unpack_rows(state.arrays, state.n_own, rows, n_state=True)
        state.n_own += n_new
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
        payloads = {r: gather_to_host(state[name], self._send_idx[r]) for r in self.neighbours}
        received = self._swap(payloads, _TAG_FIELD, {r: self._recv_slots[r][1] for r in self.neighbours})
        for r in self.neighbours:
            put(state[name], self._recv_slots[r][0], received[r])

    def _swap(self, payloads: dict[int, np.ndarray], tag: int, counts: dict[int, int] | None = None) -> dict:
        """Send payloads[r] to each neighbour r and receive theirs (symmetric pattern) into arrays of the
        same dtype and row shape; counts[r]: the rows r sends, or None to swap the counts first."""
        from mpi4py import MPI
        from mpi4py.util.dtlib import from_numpy_dtype

        if not self.neighbours:
            return {}
        comm = self.dist.comm
        if counts is None:
            counts = self._swap_counts({r: len(p) for r, p in payloads.items()}, tag)
        like = payloads[self.neighbours[0]]
        received = {r: np.empty((counts[r], *like.shape[1:]), dtype=like.dtype) for r in self.neighbours}
        reqs = [comm.Irecv(received[r], source=r, tag=tag) for r in self.neighbours]
        reqs += [comm.Isend(np.ascontiguousarray(payloads[r]), dest=r, tag=tag) for r in self.neighbours]
        statuses = [MPI.Status() for _ in reqs]
        MPI.Request.Waitall(reqs, statuses)
        kind = from_numpy_dtype(like.dtype)
        for r, st in zip(self.neighbours, statuses):  # a longer message fails in MPI itself; a shorter one here
            if st.Get_count(kind) != received[r].size:
                raise RuntimeError(f"halo message (tag {tag}) from rank {r}: {st.Get_count(kind)} values, "
                                   f"expected {received[r].size} ({counts[r]} rows)")
        return received

    def _swap_counts(self, mine: dict[int, int], tag: int) -> dict[int, int]:
        """Each neighbour's row count for this rank, against this rank's for it."""
        from mpi4py import MPI

        comm = self.dist.comm
        theirs = {r: np.zeros(1, dtype=np.int64) for r in self.neighbours}
        reqs = [comm.Irecv(theirs[r], source=r, tag=_TAG_COUNT + tag) for r in self.neighbours]
        reqs += [comm.Isend(np.array([mine[r]], dtype=np.int64), dest=r, tag=_TAG_COUNT + tag) for r in self.neighbours]
        MPI.Request.Waitall(reqs)
        return {r: int(theirs[r][0]) for r in self.neighbours}


def _offsets(counts: np.ndarray) -> np.ndarray:
    """Exclusive prefix sum: where each rank's block starts."""
    return np.concatenate(([0], np.cumsum(counts)[:-1])).astype(np.int64)
