"""The cell list, with periodic y wrapped in the loop, against brute force."""

import numpy as np
import warp as wp

from distsph.decomp.distributor import Distributor
from distsph.neighbors import Grid, cell_of, make_row_range
from distsph.solver import Solver

from helpers import dam_break, tank


def _make_count(reach, periodic_y):
    width, row_range, row_origin = make_row_range(reach, periodic_y)

    @wp.kernel(module="unique")
    def count_kernel(grid: Grid, x: wp.array(dtype=wp.vec3d), gid: wp.array(dtype=wp.int32), delta2: wp.float64,
               count: wp.array(dtype=wp.int32), gsum: wp.array(dtype=wp.float64)):
        i = wp.tid()
        c = cell_of(grid, x[i])
        for dz in range(width):
            for dy in range(2 * grid.ry + 1):
                rng = row_range(grid, c, dz, dy)
                xr = row_origin(x[i], grid, c, dy)
                for k in range(rng[0], rng[1]):
                    j = grid.idx[k]
                    d = xr - x[j]
                    r2 = wp.dot(d, d)
                    if r2 < delta2 and r2 > wp.float64(0.0):
                        count[i] += 1
                        gsum[i] += wp.float64(gid[j])

    return count_kernel


def _brute(x, gid, width, delta):
    kmax = int(np.ceil(delta / width)) if width > 0 else 0
    count = np.zeros(len(x), dtype=int)
    gsum = np.zeros(len(x))
    for k in range(-kmax, kmax + 1):
        shifted = x + np.array([0.0, k * width, 0.0])
        d = np.linalg.norm(x[:, None, :] - shifted[None, :, :], axis=2)
        hit = (d < delta) & (d > 0)
        count += hit.sum(axis=1)
        gsum += (hit * gid[None, :]).sum(axis=1)
    return count, gsum


def _check(cfg, wp_module, reach=2):
    s = Solver(cfg, Distributor(), "cpu")
    s.populate()
    rng = np.random.default_rng(7)
    x = s.state["x"].numpy()[: s.state.n_own]
    x += rng.uniform(-0.3, 0.3, size=x.shape) * cfg.dx * (np.array([1.0, 0.0, 1.0]) if cfg.dim == 2 else 1.0)
    s.state["x"].assign(np.concatenate([x, s.state["x"].numpy()[s.state.n_own:]]))
    grid = s.prepare()
    st = s.state
    n = st.n_own
    count = wp.zeros(n, dtype=wp.int32)
    gsum = wp.zeros(n, dtype=wp.float64)
    assert cfg.numerics.cell_reach == reach
    wp.launch(_make_count(reach, "y" in cfg.physics.periodic), n, inputs=[grid, st["x"], st["gid"], cfg.resolution.delta ** 2, count, gsum])
    xo = st["x"].numpy()[:n]
    width = cfg.width if "y" in cfg.physics.periodic else 0.0
    ref_count, ref_gsum = _brute(xo, st["gid"].numpy()[:n].astype(float), width, cfg.resolution.delta)
    assert st.n_total == n  # no image slots
    np.testing.assert_array_equal(count.numpy(), ref_count)
    np.testing.assert_allclose(gsum.numpy(), ref_gsum)
    return ref_count


def test_cell_list_equals_brute_force_with_images_narrow_slab(wp):
    counts = _check(tank(domain={"length": 0.2, "n_y": 1}, fluid=[{"x": [0.0, 0.2], "z": [0.0, 0.1]}]), wp)
    assert counts.max() > 40  # a narrow slab sees a full support through several images


def test_cell_list_equals_brute_force_wide_slab(wp):
    """W_y above 2 delta: several y cells, each neighbour seen at most once per shift."""
    cfg = tank(domain={"length": 0.1, "n_y": 14}, fluid=[{"x": [0.0, 0.1], "z": [0.0, 0.06]}])
    assert cfg.width > 2 * cfg.resolution.delta
    _check(cfg, wp)


def test_cell_list_equals_brute_force_2d(wp):
    cfg = tank(domain={"length": 0.2, "dimension": 2}, physics={"walls": [], "periodic": []},
               resolution={"neighbours": 20}, fluid=[{"x": [0.04, 0.16], "z": [0.02, 0.12]}])
    s = _check(cfg, wp)
    assert s.max() > 15


def test_cell_list_equals_brute_force_paper_slab(wp):
    _check(tank(domain={"length": 0.12, "n_y": 5}, fluid=[{"x": [0.0, 0.12], "z": [0.0, 0.08]}]), wp)


def test_cell_list_equals_brute_force_delta_cells(wp):
    cfg = tank(domain={"length": 0.12, "n_y": 5}, numerics={"cell_reach": 1}, fluid=[{"x": [0.0, 0.12], "z": [0.0, 0.08]}])
    _check(cfg, wp, reach=1)


def test_sorted_copies_follow_the_sort_in_a_captured_build(wp):
    """The neighbour side's sorted copies equal the fields permuted by idx, also when the build
    is replayed from a CPU capture (the gathers alternate dtypes: vec3d, vec3f, float32, vec3f)."""
    s = Solver(tank(domain={"length": 0.12, "n_y": 5}, fluid=[{"x": [0.0, 0.12], "z": [0.0, 0.08]}]),
               Distributor(), "cpu")
    s.populate()
    st, n = s.state, s.state.n_own
    rng = np.random.default_rng(3)
    names = ("x", "v", "drho", "mass", "grad")

    def scramble():
        for name in names[1:]:
            arr = st[name].numpy()
            arr[:n] = rng.normal(size=arr[:n].shape)
            st[name].assign(arr)
        x = st["x"].numpy()
        x[:n] += rng.uniform(-0.4, 0.4, size=x[:n].shape) * s.cfg.dx
        st["x"].assign(x)

    scramble()
    s.cells.reserve(4 * n)  # room past n: a gather of the wrong element size would write there
    with wp.ScopedCapture(device="cpu") as capture:
        s.cells.build({name: st[name] for name in names[:4]}, n)
        s.cells.gather("grad", st["grad"], n)
    for _ in range(2):  # new values each time: the replay must gather them, not what was captured
        scramble()
        wp.capture_launch(capture.graph)
        idx = s.cells.vals.numpy()[:n]
        assert sorted(idx) == list(range(n))
        for name in names:
            copy = getattr(s.cells.sorted, name).numpy()
            np.testing.assert_array_equal(copy[:n], st[name].numpy()[:n][idx], err_msg=name)
            assert not copy[n:].any(), f"{name}: written past the {n} sorted slots"


def test_relative_pair_positions_match_float64_ones(wp):
    """numerics.pair_positions = "relative" (positions relative to the grid origin packed with drho):
    the same dam break to round-off in float64, to a few float32 ulps of the tank's extent in float32."""
    def run(prec, mode, mirror):
        cfg = dam_break(numerics={"precision": prec, "pair_positions": mode},
                        **({"physics": {"wall_model": "mirror"}} if mirror else {}))
        s = Solver(cfg, Distributor(), "cpu")
        s.populate()
        for _ in range(30):
            s.step()
        st = s.state
        order = np.argsort(st["gid"].numpy()[: st.n_own])
        return st["x"].numpy()[: st.n_own][order] / cfg.dx, st.n_own

    for mirror in (False, True):
        ref, n = run("float64", "float64", mirror)
        rel64, n64 = run("float64", "relative", mirror)
        rel32, n32 = run("float32", "relative", mirror)
        assert n == n64 == n32
        assert np.abs(rel64 - ref).max() < 1e-12
        assert 0.0 < np.abs(rel32 - ref).max() < 1e-5


def test_fast_math_builds_the_two_pair_kernels_so_and_the_cpu_build_ignores_it(wp, caplog):
    """numerics.fast_math reaches the module options of exactly the two neighbour kernels (nvcc's
    --use_fast_math on a GPU); Warp's CPU build ignores the option, so there the dam break is bit for bit."""
    def run(fast):
        s = Solver(dam_break(numerics={"fast_math": fast}), Distributor(), "cpu")
        s.populate()
        for _ in range(10):
            s.step()
        order = np.argsort(s.state["gid"].numpy()[: s.state.n_own])
        flags = (s.k_deriv.module.options["fast_math"], s.k_grad.module.options["fast_math"],
                 s.k_predict.module.options["fast_math"])
        return s.state["x"].numpy()[: s.state.n_own][order], flags

    off, flags_off = run(False)
    on, flags_on = run(True)
    assert flags_off == (False, False, False) and flags_on == (True, True, False)
    np.testing.assert_array_equal(on, off)
    assert sum("fast_math is set, but Warp's CPU build ignores it" in r.getMessage() for r in caplog.records) == 1


def test_every_distsph_kernel_is_written_without_the_grid_stride_loop():
    """Every ``wp.kernel`` decorator under distsph/ says grid_stride=False (a lean launch: one thread per
    element, no grid-stride loop; 1.055 times on an H100, docs/design.md), including the kernels that only
    some runs build (relative pair positions, the halo's migration rows)."""
    import ast
    from pathlib import Path

    found, wide = 0, []
    for path in sorted((Path(__file__).resolve().parent.parent / "distsph").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and ast.unparse(node.func) == "wp.kernel":
                found += 1
                flag = [k.value for k in node.keywords if k.arg == "grid_stride"]
                if not (flag and isinstance(flag[0], ast.Constant) and flag[0].value is False):
                    wide.append(f"{path.name}:{node.lineno}")
            elif isinstance(node, (ast.FunctionDef, ast.ClassDef)):
                wide += [f"{path.name}:{d.lineno} (bare)" for d in node.decorator_list
                         if ast.unparse(d) == "wp.kernel"]
    assert found >= 17 and not wide, f"kernels with the grid-stride loop: {wide}"


def test_the_lean_flag_reaches_the_kernels_warp_builds(wp):
    """The flag is what Warp resolves for the kernels a run builds, module-level or made per run: the 3D
    periodic tank with mirrored walls, its diagnostics and the halo's and sampling's module kernels."""
    import importlib

    from warp._src.context import user_modules  # Warp's registry of kernel modules (no public accessor)

    for name in ("distsph.halo.pack", "distsph.halo.periodic", "distsph.sampling", "distsph.integrator"):
        importlib.import_module(name)
    s = Solver(tank(domain={"length": 0.3, "height": 0.3, "n_y": 4}, physics={"wall_model": "mirror"}),
               Distributor(), "cpu")
    s.populate()
    s.step()
    s.diagnostics()
    kernels = [k for m in list(user_modules.values()) for k in list(m.kernels.values())
               if getattr(k.func, "__module__", "").startswith("distsph")]
    names = {k.func.__module__ for k in kernels}
    assert {"distsph.forces", "distsph.gradient", "distsph.neighbors", "distsph.integrator", "distsph.walls",
            "distsph.diagnostics", "distsph.halo.pack", "distsph.halo.periodic", "distsph.sampling"} <= names
    wide = sorted(f"{k.func.__module__}.{k.key}" for k in kernels if k.options.get("grid_stride") is not False)
    assert not wide, f"kernels built with the grid-stride loop: {wide}"


def test_support_options_set_the_neighbour_count_and_the_smoothing_length(wp):
    """resolution.neighbours N sets the lattice (an interior particle counts N to 1.2 N within delta: fewer
    neighbours, fewer pairs to evaluate) and resolution.support = delta/h the kernel's width, which stays
    normalised on that lattice (the Shepard sum of an interior particle near 1)."""
    from distsph.kernel import w_numpy

    pairs = {}
    for neighbours, support in ((50, 3.0), (70, 3.0), (70, 2.5)):
        cfg = tank(domain={"length": 0.12, "n_y": 5}, resolution={"neighbours": neighbours, "support": support},
                   fluid=[{"x": [0.0, 0.12], "z": [0.0, 0.08]}])
        assert abs(cfg.h - cfg.resolution.delta / support) < 1e-15
        _check(cfg, wp)  # the cell list finds exactly these neighbours (jittered lattice)
        s = Solver(cfg, Distributor(), "cpu")
        s.populate()
        x = s.state["x"].numpy()[: s.state.n_own]
        delta = cfg.resolution.delta
        count, _ = _brute(x, np.zeros(len(x)), cfg.width, delta)
        inner = (x[:, 0] > delta) & (x[:, 0] < 0.12 - delta) & (x[:, 2] > delta) & (x[:, 2] < x[:, 2].max() - delta)
        assert inner.sum() > 20
        assert neighbours <= count[inner].mean() <= 1.2 * neighbours  # a cubic lattice: 56 for 50, 80 for 70
        i = np.flatnonzero(inner)[0]
        shifts = [x + np.array([0.0, k * cfg.width, 0.0]) for k in (-1, 0, 1)]
        r = np.concatenate([np.linalg.norm(xs - x[i], axis=1) for xs in shifts])
        shepard = np.sum(cfg.dx**3 * w_numpy(r[r < delta], cfg.h, support, 3))
        assert abs(shepard - 1.0) < 0.03, (neighbours, support, shepard)  # 1.019, 1.005, 1.0002
        pairs[(neighbours, support)] = count.sum()
    assert pairs[(50, 3.0)] < 0.75 * pairs[(70, 3.0)]
