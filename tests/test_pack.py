"""halo/pack.py on its own: range selection against NumPy and the float64 rows' round trip (no MPI)."""

import numpy as np
import pytest
import warp as wp

from distsph.halo.pack import Scratch, flag_range, pack_rows, row_width, select_range, split, unpack_rows
from distsph.precision import Precision
from distsph.state import HALO, MIGRATE, ParticleState


@pytest.mark.parametrize("n", [0, 1, 9, 1000])
def test_selection_matches_numpy(n):
    xs = np.random.default_rng(n).uniform(0.0, 1.0, (n, 3))
    x = wp.array(xs, dtype=wp.vec3d, device="cpu")
    for lo, hi in ((0.3, 0.6), (-1.0, 2.0), (5.0, 6.0), (0.5, 0.5)):
        inside = (xs[:, 0] >= lo) & (xs[:, 0] < hi)
        sel = flag_range(x, n, lo, hi)
        assert sel.count == inside.sum()
        ins, out = split(sel)
        np.testing.assert_array_equal(ins.numpy(), np.flatnonzero(inside))
        np.testing.assert_array_equal(out.numpy(), np.flatnonzero(~inside))
        np.testing.assert_array_equal(select_range(x, n, lo, hi).numpy(), np.flatnonzero(inside))
    if n:  # only the first n_own slots count: a particle past them is never selected
        assert select_range(x, n - 1, -1.0, 2.0).shape[0] == n - 1


def test_one_scratch_serves_every_selection_and_grows_only_when_short():
    """The exchange's reused flags: selections of several sizes through one Scratch match NumPy; a smaller or
    equal size keeps its arrays, a larger one reallocates them a quarter larger."""
    scratch = Scratch()
    rng = np.random.default_rng(7)
    held = []
    for n in (100, 40, 100, 0, 130, 150, 163, 170):
        xs = rng.uniform(0.0, 1.0, (n, 3))
        x = wp.array(xs, dtype=wp.vec3d, device="cpu")
        for lo, hi in ((0.2, 0.7), (0.0, 1.0)):
            inside = (xs[:, 0] >= lo) & (xs[:, 0] < hi)
            ins, out = split(flag_range(x, n, lo, hi, scratch))
            np.testing.assert_array_equal(ins.numpy(), np.flatnonzero(inside))
            np.testing.assert_array_equal(out.numpy(), np.flatnonzero(~inside))
            np.testing.assert_array_equal(select_range(x, n, lo, hi, scratch).numpy(), np.flatnonzero(inside))
        held.append(scratch.flag.shape[0])
    assert held == [125, 125, 125, 125, 162, 162, 203, 203]


def _state(prec: str, n: int, seed: int) -> tuple[ParticleState, dict]:
    rng = np.random.default_rng(seed)
    p = Precision(prec)
    s = ParticleState("cpu", p, n_own=n, cap_own=n, cap_all=2 * n)
    values = {"x": rng.uniform(-9.0, 9.0, (n, 3)), "gid": rng.permutation(10 * n)[:n].astype(np.int32)}
    for name in ("v", "v0"):
        values[name] = rng.normal(0.0, 3.0, (n, 3)).astype(p.np)
    for name in ("drho", "drho0", "mass"):
        values[name] = rng.normal(0.0, 1.0, n).astype(p.np)
    for name, val in values.items():
        s[name].assign(np.concatenate([val, np.zeros((s[name].shape[0] - n, *val.shape[1:]), val.dtype)]))
    return s, values


@pytest.mark.parametrize("prec", ["float32", "float64"])
@pytest.mark.parametrize("n_state", [False, True])
def test_rows_round_trip_bit_exact(prec, n_state):
    """Packed rows carry every field exactly (float32, float64 and int32 all fit a float64)."""
    n = 50
    src, values = _state(prec, n, 1)
    idx = wp.array(np.arange(n - 1, -1, -3, dtype=np.int32), device="cpu")  # reversed, every third
    rows = pack_rows(src.arrays, idx, n_state=n_state)
    assert rows.shape == (len(idx), row_width(n_state)) and rows.dtype == np.float64
    dst, before = _state(prec, n, 2)
    offset = 7
    unpack_rows(dst.arrays, offset, rows, n_state=n_state)
    sel = idx.numpy()
    for name in MIGRATE:
        got = dst[name].numpy()[: n]
        want = before[name].copy()
        if n_state or name in HALO:  # a halo unpack leaves the n-state alone
            want[offset : offset + len(sel)] = values[name][sel]
        np.testing.assert_array_equal(got, want, err_msg=name)
