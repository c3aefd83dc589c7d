"""Strong and weak scaling over rank counts, with the step split into phases (a benchmark, not a test).

    python benchmarks/scaling.py [--case cases/default.toml] [--mode strong|weak] [--ranks 1,2]
                                 [--steps 100] [--repeats 3] [--device cpu|cuda] [--set KEY=VALUE ...]
                                 [--out FILE.md]

Each rank count runs as ``mpiexec -n R`` (beside sys.executable, else the machine's ``mpirun``) of the worker:
build the case, take 5 warm-up steps (kernel loading, first allocations), then time ``--steps`` whole
steps between barriers (migration, halo exchange, the CFL allreduce and rebalancing included; start-up
and output excluded). The rank counts alternate (1, 2, 1, 2, ...) over ``--repeats`` and the table
gives medians.

- ``strong``: the case as it is on every rank count; efficiency T_1 / (R T_R). The final positions are
  compared with one rank's by global id (largest difference in dx).
- ``weak``: the channel and every fluid block stretched R times along x (``domain.length`` and
  ``fluid.i.x`` overrides), so each rank holds about the particles one rank holds at R = 1 and a slab
  keeps its shape; efficiency T_1 / T_R.

After the timed repeats each rank count runs once more with ``Solver.timer`` on (``distsph/timing.py``:
the device is synchronised around every phase, so this run is a little slower and is not in the
throughput columns). Its table gives each phase's mean over ranks in ms per step; "imbalance" is the
largest rank's compute (forces + cells + integrate) less the mean rank's, the time the others spend
waiting inside migrate, halo and reduce; "other" is the rest of the step (the health read-back, the
rebalance check); "halo, busiest rank" is the halo phase of the rank with the most compute, which
waits least, the nearest to the exchange's own cost. One rank replays a captured graph
(``numerics.graph``) and is not split.

``--independent`` also starts, for each R > 1, R one-rank runs of the one-rank case at once, with no MPI
between them: the speed the machine gives R busy processes (shared caches, memory bandwidth, a host's
hyper-threads), the ceiling of any R-rank efficiency on it.

``--profile DIR`` runs each rank count once more with every rank's timed steps under cProfile
(``DIR/ranksR_rankK.prof``, for ``python -m pstats``): where the host's time goes between launches.

``--device cuda`` puts rank r on cuda:(local rank mod GPUs): on one GPU the ranks share it, which
measures the host side of the multi-rank path, not scaling.
"""

import argparse
import cProfile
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
sys.path.insert(0, str(ROOT))  # benchmarks/ is no package: distsph from this checkout (imports stay lazy: MPI)
COMPUTE = ("forces", "cells", "integrate")


def worker(args) -> None:
    from distsph.runtime import init_warp

    init_warp()
    import time

    from distsph.config import load_case
    from distsph.decomp.distributor import Distributor
    from distsph.provenance import card_name
    from distsph.solver import Solver

    dist = Distributor()
    cfg = load_case(args.case, [f'numerics.device="{args.device}"', *args.set])
    s = Solver(cfg, dist, dist.choose_device(args.device))
    s.populate()
    s.timer.enabled = args.phases and not s.use_graph
    for _ in range(5):
        s.step()
        s.maybe_rebalance()
    s.timer.reset()
    prof = cProfile.Profile() if args.profile else None
    dist.comm.Barrier()
    t0 = time.perf_counter()
    if prof:
        prof.enable()
    for _ in range(args.steps):
        s.step()
        s.maybe_rebalance()
    if prof:
        prof.disable()
    dist.comm.Barrier()
    wall = time.perf_counter() - t0
    if prof:
        prof.dump_stats(Path(args.profile) / f"ranks{dist.size}_rank{dist.rank}.prof")
    host = s.state.owned_numpy(("gid", "x"))
    parts = dist.comm.gather((host, s.timer.totals), root=0)
    if dist.rank == 0:
        gid = np.concatenate([p[0]["gid"] for p in parts])
        x = np.concatenate([p[0]["x"] for p in parts])[np.argsort(gid)]
        np.save(args.worker, x)
        print(json.dumps({"n": s.n_global, "wall": wall, "steps": args.steps, "dx": cfg.dx,
                          "device": card_name(s.device), "phases": [p[1] for p in parts] if s.timer.enabled else None}))


def stretch(case: str, sets: list[str], ranks: int) -> list[str]:
    """The overrides that stretch the channel and its fluid blocks ``ranks`` times along x."""
    from distsph.config import load_case

    cfg = load_case(case, sets)
    out = [f"domain.length={cfg.domain.length * ranks!r}", "domain.fit_length=false"]
    for i, block in enumerate(cfg.fluid):
        lo, hi = block.x
        out.append(f"fluid.{i}.x=[{lo * ranks!r}, {hi * ranks!r}]")
    return out


def run_once(args, ranks: int, out: Path, phases: bool, profile: bool = False) -> dict:
    from distsph.study.spec import launcher

    cmd = [*launcher(), "-n", str(ranks), sys.executable, __file__, "--worker", str(out), "--case", args.case,
           "--steps", str(args.steps), "--device", args.device] + (["--phases"] if phases else [])
    cmd += ["--profile", args.profile] if profile else []
    sets = args.set + (stretch(args.case, args.set, ranks) if args.mode == "weak" else [])
    for s in sets:
        cmd += ["--set", s]
    env = dict(os.environ, PYTHONPATH=f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode:
        raise SystemExit(f"{ranks} rank(s) failed (rc {proc.returncode}):\n{proc.stderr[-3000:]}")
    return json.loads([ln for ln in proc.stdout.splitlines() if ln.startswith("{")][-1])


def run_independent(args, copies: int, tmp: Path) -> float:
    """Mean wall [s] of ``copies`` one-rank runs of the one-rank case started at once (no MPI between them)."""
    cmd = [sys.executable, __file__, "--case", args.case, "--steps", str(args.steps), "--device", args.device]
    for s in args.set:
        cmd += ["--set", s]
    env = dict(os.environ, PYTHONPATH=f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    procs = [subprocess.Popen(cmd + ["--worker", str(tmp / f"i_{k}.npy")], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=env) for k in range(copies)]
    walls = []
    for proc in procs:
        out, err = proc.communicate()
        if proc.returncode:
            raise SystemExit(f"independent one-rank run failed (rc {proc.returncode}):\n{err[-3000:]}")
        walls.append(json.loads([ln for ln in out.splitlines() if ln.startswith("{")][-1])["wall"])
    return statistics.fmean(walls)


def phase_row(ranks: int, info: dict) -> str:
    """One row of the phase table: mean over ranks [ms/step], imbalance, other and the halo share."""
    from distsph.timing import PHASES

    per = info["phases"]
    steps, wall = info["steps"], info["wall"]
    mean = {p: statistics.fmean(r[p] for r in per) for p in PHASES}
    compute = [sum(r[p] for p in COMPUTE) for r in per]
    imb = max(compute) - statistics.fmean(compute)
    other = wall - sum(mean.values())
    comm = mean["migrate"] + mean["halo"] + mean["reduce"] - imb
    busiest = per[compute.index(max(compute))]["halo"]  # the rank the others wait for waits least itself
    cells = " | ".join(f"{1e3 * mean[p] / steps:.2f}" for p in PHASES)
    return (f"| {ranks} | {1e3 * wall / steps:.2f} | {cells} | {1e3 * imb / steps:.2f} | {1e3 * other / steps:.2f} "
            f"| {100 * comm / wall:.0f} % | {1e3 * busiest / steps:.2f} |")


def main() -> int:
    ap = argparse.ArgumentParser(description="Strong and weak scaling over rank counts (module docstring).")
    ap.add_argument("--case", default=str(ROOT / "cases" / "default.toml"), help="case TOML (default: %(default)s)")
    ap.add_argument("--mode", choices=("strong", "weak"), default="strong",
                    help="strong: the case as it is; weak: the channel stretched R times along x (default: strong)")
    ap.add_argument("--ranks", default="1,2", help="comma-separated rank counts (default: 1,2)")
    ap.add_argument("--steps", type=int, default=100, help="timed steps per run, after 5 warm-up steps (default: 100)")
    ap.add_argument("--repeats", type=int, default=3, help="alternating repeats; the table gives medians (default: 3)")
    ap.add_argument("--device", choices=("cpu", "cuda"), default="cpu",
                    help="cuda: rank r on cuda:(local rank mod GPUs) (default: cpu)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="case override, repeatable")
    ap.add_argument("--independent", action="store_true",
                    help="also start R one-rank runs at once: the machine's ceiling without MPI")
    ap.add_argument("--out", metavar="FILE.md", help="also write the tables to this Markdown file")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--profile", metavar="DIR", help="one more run per rank count under cProfile: DIR/ranksR_rankK.prof")
    ap.add_argument("--phases", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        worker(args)
        return 0
    try:
        ranks = [int(r) for r in args.ranks.split(",")]
    except ValueError:
        ranks = [0]
    if min(ranks) < 1 or args.repeats < 1 or args.steps < 1:
        ap.error(f"--ranks {args.ranks!r}, --repeats {args.repeats}, --steps {args.steps}: rank counts are "
                 "whole numbers >= 1, repeats and steps >= 1")
    tmp = Path(tempfile.mkdtemp())
    walls, info, alone = {r: [] for r in ranks}, {}, {r: [] for r in ranks}
    for rep in range(args.repeats):
        for r in ranks:
            info[r] = run_once(args, r, tmp / f"x_{r}.npy", phases=False)
            walls[r].append(info[r]["wall"])
            print(f"repeat {rep + 1}: {r} rank(s): {info[r]['wall']:.3f} s for {args.steps} steps", flush=True)
            if r > 1 and args.independent:
                alone[r].append(run_independent(args, r, tmp))
                print(f"repeat {rep + 1}: {r} independent one-rank runs at once: {alone[r][-1]:.3f} s", flush=True)
    timed = {r: run_once(args, r, tmp / f"p_{r}.npy", phases=True) for r in ranks}
    if args.profile:
        Path(args.profile).mkdir(parents=True, exist_ok=True)
        for r in ranks:
            run_once(args, r, tmp / f"c_{r}.npy", phases=False, profile=True)
    print(report(args, ranks, walls, info, timed, tmp, alone))
    return 0


def report(args, ranks, walls, info, timed, tmp: Path, alone: dict) -> str:
    from distsph.provenance import commit_id
    from distsph.timing import PHASES

    base, r0 = statistics.median(walls[ranks[0]]), ranks[0]
    lines = [f"# {args.mode.capitalize()} scaling over ranks: {info[r0]['device']} "
             f"({platform.processor() or platform.machine()}, {os.cpu_count()} cores), commit {commit_id()}", "",
             f"Case {Path(args.case).name} {args.set or ''}; {args.steps} timed steps after 5 warm-up steps, "
             f"median of {args.repeats} runs per rank count, alternated.", "",
             "| ranks | particles | median wall s | ms/step | particle-steps/s | speed-up | efficiency "
             "| max abs(x - x_1 rank) / dx |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    ref = np.load(tmp / f"x_{r0}.npy")
    for r in ranks:
        med, n = statistics.median(walls[r]), info[r]["n"]
        speed_up = (n / med) / (info[r0]["n"] / base)  # in particle-steps per second
        eff = speed_up * r0 / r
        diff = (f"{float(np.abs(np.load(tmp / f'x_{r}.npy') - ref).max() / info[r]['dx']):.2e}"
                if args.mode == "strong" else "(other case)")
        lines.append(f"| {r} | {n:,d} | {med:.3f} | {1e3 * med / args.steps:.2f} | {n * args.steps / med:.3g} "
                     f"| {speed_up:.2f} | {100 * eff:.0f} % | {diff} |")
    for r in (r for r in ranks if alone[r]):
        ceiling = base / statistics.median(alone[r])
        lines += ["", f"The machine's own ceiling: {r} independent one-rank runs of the one-rank case started at "
                  f"once (no MPI between them) take a median of {statistics.median(alone[r]):.3f} s, "
                  f"{100 * ceiling:.0f} % of one run alone's speed; the {r}-rank run's efficiency is "
                  f"{100 * (info[r]['n'] / statistics.median(walls[r])) / (info[r0]['n'] / base) * r0 / r:.0f} %."]
    lines += ["", "Phases of one more run per rank count with the timer on, ms per step (mean over ranks); "
              "comm = migrate + halo + reduce less the imbalance, as a share of the step:", "",
              "| ranks | ms/step | " + " | ".join(PHASES) + " | imbalance | other | comm | halo, busiest rank |",
              "| --- " * (len(PHASES) + 6) + "|"]
    lines += [phase_row(r, timed[r]) if timed[r]["phases"] else
              f"| {r} | {1e3 * timed[r]['wall'] / args.steps:.2f} | (one captured graph: not split) |"
              for r in ranks]
    text = "\n".join(lines) + "\n"
    if args.out:
        Path(args.out).write_text(text)
    return text


if __name__ == "__main__":
    sys.exit(main())
