"""Same case, same code, CPU against GPU (a device check, run on the GPU machine).

    python benchmarks/gpu_check.py REF_DIR [--steps 200] [--only CASE,CASE] [--mpirun mpirun ...]

REF_DIR holds ``cpu_{case}_{precision}.npz`` written on a CPU machine by
``tests/mpi_scripts/run_steps.py`` (``python benchmarks/gpu_check.py REF_DIR --make-ref``
writes them). On the GPU machine the script runs the same cases on cuda:0 on one
rank and on two ranks sharing the card, and prints the largest position
difference per particle (by global id) in units of dx, the largest |dt| difference
and whether every particle is there. Float64 differences should stay near
round-off (the summation order differs between CPU and GPU atomics), float32
ones near its epsilon times the step count.
"""

import argparse
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from distsph.study.spec import launcher as spec_launcher  # noqa: E402  (mpiexec of the project, else mpirun)

SCRIPT = ROOT / "tests" / "mpi_scripts" / "run_steps.py"
CASES = (("dam", "float64"), ("dam", "float32"), ("still", "float64"), ("dam_mirror", "float64"),
         ("dam_wide", "float64"))


def run(cmd: list, device: str) -> None:
    env = dict(os.environ, DISTSPH_DEVICE=device, PYTHONPATH=f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    subprocess.run(cmd, check=True, env=env)


def compare(a: dict, b: dict) -> dict:
    same = a["gid"].shape == b["gid"].shape and bool(np.all(a["gid"] == b["gid"]))
    dx = float(a["dx"])
    return {"particles": len(a["gid"]), "same_set": same,
            "max_dx": float(np.abs(a["x"] - b["x"]).max() / dx) if same else float("nan"),
            "max_dv": float(np.abs(a["v"] - b["v"]).max()) if same else float("nan"),
            "max_ddt": float(np.abs(a["dts"][0] - b["dts"][0]).max())}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("ref_dir", type=Path)
    ap.add_argument("--steps", type=int, default=200, help="steps of each run (the reference's and the check's "
                    "must agree)")
    ap.add_argument("--make-ref", action="store_true", help="write the CPU references (run on a CPU machine)")
    ap.add_argument("--mpirun", help="launcher of the 2-rank runs (default: distsph.study.spec.launcher())")
    ap.add_argument("--only", default="", help="comma-separated case names (default: all of CASES)")
    args = ap.parse_args()
    known = sorted({c for c, _ in CASES})
    wanted = set(args.only.split(",")) if args.only else set(known)
    if wanted - set(known):
        ap.error(f"--only: unknown case(s) {sorted(wanted - set(known))}; the cases are {known}")
    cases = [c for c in CASES if c[0] in wanted]
    args.ref_dir.mkdir(parents=True, exist_ok=True)
    py = [sys.executable, str(SCRIPT)]
    if args.make_ref:
        for case, prec in cases:
            run([*py, case, str(args.steps), prec, str(args.ref_dir / f"cpu_{case}_{prec}.npz")], "cpu")
            print(f"{args.ref_dir}/cpu_{case}_{prec}.npz: {args.steps} steps on the CPU", flush=True)
        return 0
    rows = ["| case | precision | ranks | particles | same set | max |dx| / dx | max |dv| [m/s] | max |d dt| [s] |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for case, prec in cases:
        ref = dict(np.load(args.ref_dir / f"cpu_{case}_{prec}.npz"))
        if len(ref["dts"][0]) != args.steps:  # before the GPU runs, not a broadcast error after them
            ap.error(f"{args.ref_dir}/cpu_{case}_{prec}.npz holds {len(ref['dts'][0])} steps, this check runs "
                     f"--steps {args.steps}: give the reference's --steps, or make it again with this one")
        for ranks in (1, 2):
            out = args.ref_dir / f"gpu_{case}_{prec}_{ranks}.npz"
            mpi = args.mpirun.split() if args.mpirun else spec_launcher()
            launcher = [*mpi, "-n", str(ranks)] if ranks > 1 else []
            run([*launcher, *py, case, str(args.steps), prec, str(out)], "cuda:0")
            r = compare(ref, dict(np.load(out)))
            rows.append(f"| {case} | {prec} | {ranks} | {r['particles']} | {r['same_set']} | {r['max_dx']:.2e} "
                        f"| {r['max_dv']:.2e} | {r['max_ddt']:.2e} |")
    print(f"CPU (reference, {args.steps} steps) against cuda:0")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
