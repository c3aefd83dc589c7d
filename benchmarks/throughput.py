"""Throughput of the full solver step (a benchmark, not a test).

    python benchmarks/throughput.py [--device cuda:0] [--sizes 0.25,1,2.5,5] [--steps 20]
                                    [--block-sizes 1] [--sizes-2d 0.27] [--case-2d CASE] [--precision float32]
                                    [--set KEY=VALUE ...] [--no-reference] [--out FILE.md]

For each target size (millions of particles) it builds the paper's quasi-2D
channel (cases/solitary_e.toml with delta scaled to reach the size) and, for
the sizes up to 2.5 M, a 3D block (a wide periodic dam-break block), warms up
(kernel compile, first allocations), then times whole steps (walls, periodic y,
sorting, both neighbour passes of both evaluations, integration and the CFL
reduction included) and prints a table: particles, steps, wall seconds,
particle-steps per second (PSPS), neighbour pairs evaluated per second,
device memory per particle (steady and peak), and the share of each kernel in the step
(CUDA activity timing, on a GPU only: a CPU run prints none).
It also times Warp's own ``example_sph`` at a similar particle count, as a
fixed reference point for the card.
"""

import argparse
import functools
import gc
import math
import platform
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from distsph.runtime import init_warp  # noqa: E402

wp = init_warp()
from distsph.config import load_case  # noqa: E402
from distsph.decomp.distributor import Distributor  # noqa: E402
from distsph.solver import Solver  # noqa: E402
from distsph.provenance import card_name, commit_id  # noqa: E402


def channel_case(n_target: float, precision: str, extra):
    base = load_case(ROOT / "cases" / "solitary_e.toml")
    from distsph.geometry import count_particles

    delta = 0.005 * math.sqrt(count_particles(base) / n_target)
    return load_case(ROOT / "cases" / "solitary_e.toml",
                     [f"resolution.delta={delta}", f'numerics.precision="{precision}"', *extra])


def channel2d_case(n_target: float, precision: str, extra, case=ROOT / "cases" / "solitary_e_2d.toml"):
    """A true 2D channel (cases/solitary_e_2d.toml unless named), delta scaled to reach the size."""
    base = load_case(case, extra)
    from distsph.geometry import count_particles

    delta = base.resolution.delta * math.sqrt(count_particles(base) / n_target)  # 2D: count ~ 1 / delta^2
    return load_case(case, [*extra, f"resolution.delta={delta}", f'numerics.precision="{precision}"'])


def block_case(n_target: float, precision: str, extra):
    """A 3D block: water 0.5 m x W x 0.4 m in a 1 m tank (periodic in y), W from the size."""
    from distsph.config import _apply_override, config_from_dict

    delta = 0.01
    dx = (4 * math.pi * delta**3 / (3 * 70)) ** (1 / 3)
    n_y = max(5, int(round(n_target / ((0.5 / dx) * (0.4 / dx)))))
    tree = load_case(ROOT / "cases" / "solitary_e.toml").as_dict()
    tree["domain"].update(length=1.0, height=0.6, n_y=n_y)
    tree["resolution"]["delta"] = delta
    tree["numerics"]["precision"] = precision
    tree["fluid"] = [{"x": [0.0, 0.5], "z": [0.0, 0.4]}]
    tree["output"]["gauges"] = []
    for item in extra:
        _apply_override(tree, item)
    return config_from_dict(tree)


def mean_neighbours(solver) -> float:
    """Mean count of neighbours within delta of the owned particles (periodic copies included)."""
    from distsph.neighbors import Grid, cell_of, make_row_range

    width, row_range, row_origin = make_row_range(solver.cfg.numerics.cell_reach, "y" in solver.cfg.physics.periodic)

    @wp.kernel(module="unique", enable_backward=False)
    def count(grid: Grid, x: wp.array(dtype=wp.vec3d), delta2: wp.float64, out: wp.array(dtype=wp.int64)):
        i = wp.tid()
        c = cell_of(grid, x[i])
        k_n = int(0)
        for dz in range(width):
            for dy in range(2 * grid.ry + 1):
                rng = row_range(grid, c, dz, dy)
                xr = row_origin(x[i], grid, c, dy)
                for k in range(rng[0], rng[1]):
                    d = xr - x[grid.idx[k]]
                    r2 = wp.dot(d, d)
                    if r2 < delta2 and r2 > wp.float64(0.0):
                        k_n += 1
        wp.atomic_add(out, 0, wp.int64(k_n))

    grid = solver.prepare()
    out = wp.zeros(1, dtype=wp.int64, device=solver.device)
    st = solver.state
    wp.launch(count, dim=st.n_own, inputs=[grid, st["x"], solver.cfg.resolution.delta**2, out], device=solver.device)
    return float(out.numpy()[0]) / max(st.n_own, 1)


def kernel_shares(solver, steps: int = 2) -> dict[str, float]:
    """Share of each kernel (GPU activity timing) or phase (CPU) in a step."""
    if solver.device == "cpu" or not wp.get_device(solver.device).is_cuda:
        return {}
    with wp.ScopedTimer("shares", cuda_filter=wp.TIMING_ALL, synchronize=True, print=False) as timer:
        for _ in range(steps):
            solver.step()
    totals = defaultdict(float)
    for r in timer.timing_results:
        name = r.name.split("_")[0] if r.name.startswith("memcpy") else r.name
        totals[_short(name)] += r.elapsed
    total = sum(totals.values())
    return {k: v / total for k, v in sorted(totals.items(), key=lambda kv: -kv[1])}


def _short(name: str) -> str:
    for key in ("derivatives", "renormalized_gradient", "radix", "lower_bounds", "cell_keys", "_count", "_write_pos",
                "_copy_from_src", "predict", "correct", "gather", "scan", "_wrap", "memset", "memcpy"):
        if key in name:
            return key.strip("_")
    return name[:24]


def timed(step, device: str, *, warm: int, count: int) -> float:
    """Wall seconds of ``count`` calls of ``step`` after ``warm`` untimed ones, device synchronised."""
    for _ in range(warm):
        step()
    wp.synchronize_device(device)
    t0 = time.perf_counter()
    for _ in range(count):
        step()
    wp.synchronize_device(device)
    return time.perf_counter() - t0


def measure(cfg, device: str, steps: int) -> dict:
    """Time ``steps`` whole steps after 3 warm-up steps; device memory of this case alone.

    The step runs as configured (one rank: a captured graph), then the same
    number of steps launched eagerly (``eager_psps``; the kernel shares come
    from eager steps, since a graph replay is one timed item).

    Memory: the mempool's bytes in use after the steps minus before the solver
    existed (the steady footprint), and its high-water mark over the same
    baseline when this case set a new one (Warp cannot reset the mark, so a
    smaller case after a larger one reports no peak). CPU: the state's arrays and the cell list's.
    """
    gpu = device != "cpu"
    gc.collect()
    base = wp.get_mempool_used_mem_current(device) if gpu else 0
    high0 = wp.get_mempool_used_mem_high(device) if gpu else 0
    dist = Distributor()
    s = Solver(cfg, dist, device)
    s.populate()
    wall = timed(s.step, device, warm=3, count=steps)
    eager = float("nan")
    if s.use_graph:  # the same steps launched one by one, for the graph's gain and the kernel shares
        s.use_graph = False
        eager = timed(s.step, device, warm=1, count=steps)
    nbrs = mean_neighbours(s)
    if gpu:
        steady = wp.get_mempool_used_mem_current(device) - base
        high = wp.get_mempool_used_mem_high(device)
        peak = high - base if high > high0 else float("nan")
    else:
        steady = peak = s.state.nbytes() + s.cells.nbytes()
    psps = s.n_global * steps / wall
    out = {"n": s.n_global, "steps": steps, "wall": wall, "psps": psps, "nbrs": nbrs,
           "pairs": psps * nbrs * (4 if s.k_grad is not None else 2), "bytes": steady / s.n_global,
           "peak_bytes": peak / s.n_global, "shares": kernel_shares(s),
           "eager_psps": s.n_global * steps / eager,
           "rows": (2 * s.cells.grid.ry + 1) * (2 * cfg.numerics.cell_reach + 1)}
    del s
    gc.collect()
    return out


def warp_example_sph(n_target: float, device: str, frames: int = 2) -> dict:
    """Warp's example_sph at about n_target particles (its smoothing length patched)."""
    import importlib.util

    import warp.examples.core.example_sph as ex_mod

    src = Path(ex_mod.__file__).read_text()
    h = (32000.0 / n_target) ** (1 / 3)
    src = src.replace("self.smoothing_length = 0.8", f"self.smoothing_length = {h}")
    import tempfile

    path = Path(tempfile.mkdtemp()) / "example_sph_patched.py"
    path.write_text(src)  # Warp compiles from source files, not from exec'd strings
    spec = importlib.util.spec_from_file_location("example_sph_patched", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    with wp.ScopedDevice(device):
        ex = mod.Example(stage_path=None)
        wall = timed(ex.step, device, warm=1, count=frames)
    substeps = ex.sim_step_to_frame_ratio * frames
    return {"n": ex.n, "steps": substeps, "wall": wall, "psps": ex.n * substeps / wall}


def card(device: str) -> str:
    if device == "cpu":
        return f"CPU ({platform.processor() or platform.machine()}, 1 core per process)"
    try:
        drv = subprocess.run(["nvidia-smi", "--query-gpu=driver_version", "--format=csv,noheader"],
                             capture_output=True, text=True).stdout.strip()
    except OSError:
        drv = "?"
    return f"{card_name(device)}, driver {drv}"


def _check_args(ap, args) -> None:
    """Sizes positive numbers, at least one step, a device this machine has: one line (argparse's exit 2)."""
    if args.steps < 1:
        ap.error(f"--steps {args.steps}: must be >= 1")
    for option in ("sizes", "block_sizes", "sizes_2d"):
        for item in (x for x in getattr(args, option).split(",") if x):
            try:
                ok = float(item) > 0
            except ValueError:
                ok = False
            if not ok:
                ap.error(f"--{option.replace('_', '-')} {item!r}: sizes are positive numbers [millions of particles]")
    if args.device.startswith("cuda") and not wp.get_cuda_device_count():
        ap.error(f"--device {args.device}: this machine has no CUDA device (use --device cpu)")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda:0" if wp.get_cuda_device_count() else "cpu")
    ap.add_argument("--sizes", default="0.25,1,2.5,5", help="3D channel sizes [millions of particles]")
    ap.add_argument("--block-sizes", default="1", help="3D block sizes [millions of particles; at least about "
                    "0.065, its n_y >= 5]")
    ap.add_argument("--sizes-2d", default="", help="true 2D channel sizes [millions]")
    ap.add_argument("--case-2d", default=str(ROOT / "cases" / "solitary_e_2d.toml"),
                    help="the 2D case --sizes-2d scales (e.g. cases/solitary_e_2d_wide.toml)")
    ap.add_argument("--steps", type=int, default=20, help="timed steps of each size (>= 1)")
    ap.add_argument("--precision", default="float32")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--y-cells", type=int, default=0,
                    help="force this many cells across a periodic y period (default: the cost model)")
    ap.add_argument("--no-reference", action="store_true")
    ap.add_argument("--out")
    args = ap.parse_args()
    _check_args(ap, args)
    if args.y_cells:
        import distsph.neighbors as nb

        nb.periodic_y_cells = lambda period, delta, reach, neighbours=70.0: (
            args.y_cells, max(1, math.ceil(delta * args.y_cells / period)))
    rows = []
    for kind, maker, sizes in (("channel", channel_case, args.sizes), ("block", block_case, args.block_sizes),
                               ("channel 2D", functools.partial(channel2d_case, case=args.case_2d), args.sizes_2d)):
        for size in [float(x) for x in sizes.split(",") if x]:
            cfg = maker(size * 1e6, args.precision, args.set)
            r = measure(cfg, args.device, args.steps)
            rows.append((kind, r))
            print(f"{kind} {r['n']:,d}: {r['psps']:.3g} PSPS", flush=True)
    ref = None if args.no_reference else warp_example_sph(1e6 if args.device != "cpu" else 2e4, args.device)
    text = table(rows, ref, args)
    print(text)
    if args.out:
        Path(args.out).write_text(text)


def table(rows, ref, args) -> str:
    commit = commit_id()
    lines = [f"# distsph throughput: {card(args.device)}", "",
             f"Warp {wp.__version__}, commit {commit}, {args.precision}, {args.steps} timed steps after 3 warm-up "
             f"steps; options {args.set or 'defaults'}"
             f"{f'; {args.y_cells} y cells per period' if args.y_cells else ''}.", "",
             "| case | particles | stencil rows | steps | wall s | particle-steps/s | eager particle-steps/s | "
             "neighbours | pairs/s | device B/particle (steady) | peak B/particle |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for kind, r in rows:
        lines.append(f"| {kind} | {r['n']:,d} | {r['rows']} | {r['steps']} | {r['wall']:.3f} | {r['psps']:.3g} | "
                     f"{r['eager_psps']:.3g} | "
                     f"{r['nbrs']:.1f} | {r['pairs']:.3g} | {r['bytes']:.0f} | {r['peak_bytes']:.0f} |")
    if ref:
        lines += ["", f"Warp example_sph reference: {ref['n']:,d} particles, {ref['steps']} steps in "
                      f"{ref['wall']:.3f} s: {ref['psps']:.3g} particle-steps/s (one neighbour pass pair per step)."]
    for kind, r in rows:
        if r["shares"]:
            lines += ["", f"Kernel shares, {kind} {r['n']:,d}: " +
                      ", ".join(f"{k} {100 * v:.1f} %" for k, v in list(r["shares"].items())[:10])]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
