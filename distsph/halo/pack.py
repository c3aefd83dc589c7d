"""Device-side selection, gathering and compaction (no MPI).

``flag_range`` marks the particles with ``lo <= x < hi`` with a flag kernel
and an inclusive scan; the host reads one count (its last entry), and
``split`` scatters the indices inside (and, if asked, outside); a ``Scratch``
keeps the flags and their scan between calls, so the exchange does not
allocate them at every evaluation. Packing
for a send is then a gather by those indices; compaction is a gather of the
kept ones.
"""


import functools
from typing import NamedTuple

import numpy as np
import warp as wp

from ..state import HALO, MIGRATE


@wp.kernel(enable_backward=False, grid_stride=False)
def _flag_range(x: wp.array(dtype=wp.vec3d), lo: wp.float64, hi: wp.float64, flag: wp.array(dtype=wp.int32)):
    i = wp.tid()
    xi = x[i][0]
    f = int(0)
    if xi >= lo and xi < hi:
        f = 1
    flag[i] = f


@wp.kernel(enable_backward=False, grid_stride=False)
def _scatter_split(flag: wp.array(dtype=wp.int32), upto: wp.array(dtype=wp.int32), with_out: int,
                   inside: wp.array(dtype=wp.int32), outside: wp.array(dtype=wp.int32)):
    i = wp.tid()
    if flag[i] == 1:
        inside[upto[i] - 1] = i  # upto: the inclusive scan, so this is the i-th selected's slot
    elif with_out == 1:
        outside[i - upto[i]] = i  # i + 1 - upto[i] unselected up to i


@functools.cache
def gather_kernel(dtype):
    """The kernel dst[i] = src[idx[i]] for one dtype.

    One kernel per dtype, not one generic kernel: Warp 1.19's CPU graph
    replay runs a generic kernel's overloads wrongly when they alternate in
    one capture (gather of vec3d, float64, vec3d wrote past the float64
    array), which the cell list's per-step gathers do
    (tests/test_neighbors.py checks it).
    """
    @wp.kernel(module="unique", enable_backward=False, grid_stride=False)
    def gather(src: wp.array(dtype=dtype), idx: wp.array(dtype=wp.int32), dst: wp.array(dtype=dtype)):
        i = wp.tid()
        dst[i] = src[idx[i]]

    return gather


def gather(src: wp.array, idx: wp.array, dst: wp.array, n: int | None = None) -> None:
    """dst[i] = src[idx[i]] for the first n indices (default: all of idx), on the arrays' device."""
    n = idx.shape[0] if n is None else n
    if n:
        wp.launch(gather_kernel(src.dtype), dim=n, inputs=[src, idx, dst], device=src.device)


class Selection(NamedTuple):
    """Which of the first n particles lie in [lo, hi): flags, their inclusive scan, the count inside."""

    flag: wp.array
    upto: wp.array
    n: int
    count: int


class Scratch:
    """flag_range's work arrays (the flags and their inclusive scan), kept between calls and reallocated
    a quarter larger only when a call needs more than they hold."""

    def __init__(self):
        self.flag = self.upto = None

    def arrays(self, n: int, device) -> tuple:
        if self.flag is None or self.flag.shape[0] < n or self.flag.device != device:
            size = max(n + n // 4, 1)
            self.flag = wp.empty(size, dtype=wp.int32, device=device)
            self.upto = wp.empty(size, dtype=wp.int32, device=device)
        return self.flag[:n], self.upto[:n]


def flag_range(x: wp.array, n: int, lo: float, hi: float, scratch: Scratch | None = None) -> Selection:
    """Flag the first n particles with lo <= x < hi: one kernel, one scan, one read-back (the count).

    The flags live in ``scratch`` (a fresh one where None) until the next call with it."""
    device = x.device
    flag, upto = (scratch or Scratch()).arrays(n, device)
    count = 0
    if n:
        wp.launch(_flag_range, dim=n, inputs=[x, float(lo), float(hi), flag], device=device)
        wp.utils.array_scan(flag, upto, inclusive=True)
        count = int(upto[n - 1 : n].numpy()[0])  # the inclusive scan's last entry
    return Selection(flag, upto, n, count)


def split(sel: Selection, *, outside: bool = True) -> tuple:
    """(inside, outside) indices (device, int32, ascending) of a selection; outside is None unless asked."""
    device = sel.flag.device
    ins = wp.empty(sel.count, dtype=wp.int32, device=device)
    out = wp.empty(sel.n - sel.count if outside else 0, dtype=wp.int32, device=device)
    written = sel.n if outside else sel.count  # the slots the scatter fills
    if written:
        wp.launch(_scatter_split, dim=sel.n, inputs=[sel.flag, sel.upto, int(outside), ins, out], device=device)
    return ins, (out if outside else None)


def select_range(x: wp.array, n: int, lo: float, hi: float, scratch: Scratch | None = None) -> wp.array:
    """Indices (device, int32, ascending) of the first n particles with lo <= x < hi."""
    return split(flag_range(x, n, lo, hi, scratch), outside=False)[0]


# Rows: a particle's travelling fields as one float64 row (exact for float32, float64 and int32 values), so
# a send is one kernel and one device-to-host copy, not one of each per field.
ROW_FIELDS = ("x", "v", "drho", "mass", "gid")  # state.HALO; the columns 0-2, 3-5, 6, 7, 8
N_STATE = ("v0", "drho0")  # with them, state.MIGRATE; columns 9-11, 12
assert ROW_FIELDS == HALO and ROW_FIELDS + N_STATE == MIGRATE, "the row layout must follow state.py"


def row_width(n_state: bool) -> int:
    """Columns of a row: 9 for the halo, 13 with the n-state (migration)."""
    return 13 if n_state else 9


@functools.cache
def row_kernels(scalar, n_state: bool):
    """(pack, unpack) between the fields of ROW_FIELDS (+ N_STATE if n_state) and float64 rows."""
    S, V = scalar, wp.types.vector(3, scalar)

    @wp.kernel(module="unique", enable_backward=False, grid_stride=False)
    def pack(idx: wp.array(dtype=wp.int32), x: wp.array(dtype=wp.vec3d), v: wp.array(dtype=V),
             drho: wp.array(dtype=S), mass: wp.array(dtype=S), gid: wp.array(dtype=wp.int32),
             v0: wp.array(dtype=V), drho0: wp.array(dtype=S), rows: wp.array2d(dtype=wp.float64)):
        i = wp.tid()
        j = idx[i]
        for c in range(3):
            rows[i, c] = x[j][c]
            rows[i, 3 + c] = wp.float64(v[j][c])
        rows[i, 6] = wp.float64(drho[j])
        rows[i, 7] = wp.float64(mass[j])
        rows[i, 8] = wp.float64(gid[j])
        if wp.static(n_state):
            for c in range(3):
                rows[i, 9 + c] = wp.float64(v0[j][c])
            rows[i, 12] = wp.float64(drho0[j])

    @wp.kernel(module="unique", enable_backward=False, grid_stride=False)
    def unpack(rows: wp.array2d(dtype=wp.float64), offset: int, x: wp.array(dtype=wp.vec3d),
               v: wp.array(dtype=V), drho: wp.array(dtype=S), mass: wp.array(dtype=S),
               gid: wp.array(dtype=wp.int32), v0: wp.array(dtype=V), drho0: wp.array(dtype=S)):
        i = wp.tid()
        k = offset + i
        x[k] = wp.vec3d(rows[i, 0], rows[i, 1], rows[i, 2])
        v[k] = V(S(rows[i, 3]), S(rows[i, 4]), S(rows[i, 5]))
        drho[k] = S(rows[i, 6])
        mass[k] = S(rows[i, 7])
        gid[k] = wp.int32(rows[i, 8])
        if wp.static(n_state):
            v0[k] = V(S(rows[i, 9]), S(rows[i, 10]), S(rows[i, 11]))
            drho0[k] = S(rows[i, 12])

    return pack, unpack


def pack_rows(arrays: dict, idx: wp.array, n_state: bool = False) -> np.ndarray:
    """The rows (host float64, len(idx) x row_width) of the particles idx of ``arrays`` (state fields)."""
    n = idx.shape[0]
    device = arrays["x"].device
    rows = wp.empty((n, row_width(n_state)), dtype=wp.float64, device=device)
    if n:
        pack, _ = row_kernels(arrays["drho"].dtype, n_state)
        wp.launch(pack, dim=n, inputs=[idx, *(arrays[f] for f in MIGRATE), rows], device=device)
    return rows.numpy()


def unpack_rows(arrays: dict, offset: int, rows: np.ndarray, n_state: bool = False) -> None:
    """Write host rows into slots offset, offset + 1, ... of ``arrays`` (room already reserved)."""
    n = len(rows)
    if n == 0:
        return
    device = arrays["x"].device
    src = wp.array(np.ascontiguousarray(rows, dtype=np.float64), dtype=wp.float64, device=device)
    _, unpack = row_kernels(arrays["drho"].dtype, n_state)
    wp.launch(unpack, dim=n, inputs=[src, offset, *(arrays[f] for f in MIGRATE)], device=device)


def gather_to_host(arr: wp.array, idx: wp.array) -> np.ndarray:
    """arr[idx] as a host NumPy array."""
    out = wp.empty(idx.shape[0], dtype=arr.dtype, device=arr.device)
    gather(arr, idx, out)
    return out.numpy()


def compact(arr: wp.array, idx: wp.array) -> None:
    """arr[:len(idx)] = arr[idx] (idx ascending, so a temporary is needed)."""
    n = idx.shape[0]
    if n == 0:
        return
    tmp = wp.empty(n, dtype=arr.dtype, device=arr.device)
    gather(arr, idx, tmp)
    wp.copy(arr, tmp, count=n)


def put(arr: wp.array, offset: int, data: np.ndarray) -> None:
    """Write host rows into arr[offset : offset + len(data)]."""
    if len(data) == 0:
        return
    src = wp.array(np.ascontiguousarray(data), dtype=arr.dtype, device=arr.device)
    wp.copy(arr, src, dest_offset=offset, count=len(data))
