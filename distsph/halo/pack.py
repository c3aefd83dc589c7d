"""Device-side selection, gathering and compaction (no MPI).

``select_range`` finds the particles with ``lo <= x < hi`` (or outside it)
with a flag kernel and an inclusive scan; the host reads one count (its last entry). Packing
for a send is then a gather by those indices; compaction is a gather of the
kept ones.
"""


import functools

import numpy as np
import warp as wp


@wp.kernel(enable_backward=False)
def _flag_range(x: wp.array(dtype=wp.vec3d), lo: wp.float64, hi: wp.float64, inside: int,
                flag: wp.array(dtype=wp.int32)):
    i = wp.tid()
    xi = x[i][0]
    f = int(0)
    if xi >= lo and xi < hi:
        f = 1
    if inside == 0:
        f = 1 - f
    flag[i] = f


@wp.kernel(enable_backward=False)
def _scatter_selected(flag: wp.array(dtype=wp.int32), upto: wp.array(dtype=wp.int32),
                      out: wp.array(dtype=wp.int32)):
    i = wp.tid()
    if flag[i] == 1:
        out[upto[i] - 1] = i  # upto: the inclusive scan, so this is the i-th selected's slot


@functools.cache
def gather_kernel(dtype):
    """The kernel dst[i] = src[idx[i]] for one dtype.

    One kernel per dtype, not one generic kernel: Warp 1.19's CPU graph
    replay runs a generic kernel's overloads wrongly when they alternate in
    one capture (gather of vec3d, float64, vec3d wrote past the float64
    array), which the cell list's per-step gathers do
    (tests/test_neighbors.py checks it).
    """
    @wp.kernel(module="unique", enable_backward=False)
    def gather(src: wp.array(dtype=dtype), idx: wp.array(dtype=wp.int32), dst: wp.array(dtype=dtype)):
        i = wp.tid()
        dst[i] = src[idx[i]]

    return gather


def gather(src: wp.array, idx: wp.array, dst: wp.array, n: int | None = None) -> None:
    """dst[i] = src[idx[i]] for the first n indices (default: all of idx), on the arrays' device."""
    n = idx.shape[0] if n is None else n
    if n:
        wp.launch(gather_kernel(src.dtype), dim=n, inputs=[src, idx, dst], device=src.device)


def select_range(x: wp.array, n: int, lo: float, hi: float, *, inside: bool = True) -> wp.array:
    """Indices (device, int32) of the first n particles with lo <= x < hi (or not)."""
    device = x.device
    if n == 0:
        return wp.zeros(0, dtype=wp.int32, device=device)
    flag = wp.empty(n, dtype=wp.int32, device=device)
    wp.launch(_flag_range, dim=n, inputs=[x, float(lo), float(hi), int(inside), flag], device=device)
    upto = wp.empty(n, dtype=wp.int32, device=device)
    wp.utils.array_scan(flag, upto, inclusive=True)
    count = int(upto[n - 1 : n].numpy()[0])  # one read-back: the inclusive scan's last entry
    out = wp.empty(count, dtype=wp.int32, device=device)
    if count:
        wp.launch(_scatter_selected, dim=n, inputs=[flag, upto, out], device=device)
    return out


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
