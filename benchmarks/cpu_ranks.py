"""CPU throughput on 1 and 2 (or more) ranks, side by side (a benchmark, not a test).

    python benchmarks/cpu_ranks.py [--case cases/default.toml] [--ranks 1,2] [--steps 100]
                                   [--repeats 3] [--set KEY=VALUE ...] [--out FILE.md]

For each repeat it runs every rank count in turn (1, 2, 1, 2, ...), each as
``mpiexec -n R`` (the launcher next to sys.executable) of this script's worker:
build the case, take 5 warm-up steps (kernel loading, first allocations), then
time ``--steps`` whole steps between barriers (halo exchange, migration, the
CFL allreduce included; start-up and output excluded). It prints a Markdown
table of the median step time, particle-steps per second and the speed-up over
one rank, with the 1-against-N agreement of the final states (largest position
difference by global id, in units of dx).
"""

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def worker(args) -> None:
    sys.path.insert(0, str(ROOT))
    from distsph.runtime import init_warp

    init_warp()
    import time

    from distsph.config import load_case
    from distsph.decomp.distributor import Distributor
    from distsph.solver import Solver

    cfg = load_case(args.case, ['numerics.device="cpu"', *args.set])
    dist = Distributor()
    s = Solver(cfg, dist, "cpu")
    s.populate()
    for _ in range(5):
        s.step()
        s.maybe_rebalance()
    dist.comm.Barrier()
    t0 = time.perf_counter()
    for _ in range(args.steps):
        s.step()
        s.maybe_rebalance()
    dist.comm.Barrier()
    wall = time.perf_counter() - t0
    host = s.state.owned_numpy(("gid", "x"))
    parts = dist.comm.gather(host, root=0)
    if dist.rank == 0:
        gid = np.concatenate([p["gid"] for p in parts])
        x = np.concatenate([p["x"] for p in parts])[np.argsort(gid)]
        np.save(args.worker, x)
        print(json.dumps({"n": s.n_global, "wall": wall, "steps": args.steps, "dx": cfg.dx}))


def run_once(args, ranks: int, out: Path) -> dict:
    mpiexec = Path(sys.executable).parent / "mpiexec"
    cmd = [str(mpiexec), "-n", str(ranks), sys.executable, __file__, "--worker", str(out), "--case", args.case,
           "--steps", str(args.steps)]
    for s in args.set:
        cmd += ["--set", s]
    env = dict(os.environ, PYTHONPATH=f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
    return json.loads([ln for ln in proc.stdout.splitlines() if ln.startswith("{")][-1])


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--case", default=str(ROOT / "cases" / "default.toml"))
    ap.add_argument("--ranks", default="1,2")
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        worker(args)
        return 0
    ranks = [int(r) for r in args.ranks.split(",")]
    tmp = Path(tempfile.mkdtemp())
    walls = {r: [] for r in ranks}
    info = {}
    for rep in range(args.repeats):
        for r in ranks:
            info[r] = run_once(args, r, tmp / f"x_{r}.npy")
            walls[r].append(info[r]["wall"])
            print(f"repeat {rep + 1}: {r} rank(s): {info[r]['wall']:.3f} s for {args.steps} steps", flush=True)
    ref = np.load(tmp / f"x_{ranks[0]}.npy")
    n, dx = info[ranks[0]]["n"], info[ranks[0]]["dx"]
    base = statistics.median(walls[ranks[0]])
    lines = [f"# CPU throughput against rank count: {platform.processor() or platform.machine()}, "
             f"{os.cpu_count()} cores", "",
             f"Case {Path(args.case).name} {args.set or ''}: {n:,d} particles, {args.steps} timed steps after 5 "
             f"warm-up steps, median of {args.repeats} runs per rank count, alternated.", "",
             "| ranks | median wall s | ms/step | particle-steps/s | speed-up | max abs(x - x_1 rank) / dx |",
             "| --- | --- | --- | --- | --- | --- |"]
    for r in ranks:
        med = statistics.median(walls[r])
        diff = float(np.abs(np.load(tmp / f"x_{r}.npy") - ref).max() / dx)
        lines.append(f"| {r} | {med:.3f} | {1e3 * med / args.steps:.2f} | {n * args.steps / med:.3g} | "
                     f"{base / med:.2f} | {diff:.2e} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
