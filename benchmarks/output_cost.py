"""What the output costs: bytes per particle and seconds per snapshot, and its share of a run.

    python benchmarks/output_cost.py [--case CASE] [--ranks 2] [--set KEY=VALUE ...]
                                     [--device cpu|cuda|auto] [--synthetic 1000000]
                                     [--out DIR] [--save FILE.md]

Part 1 runs a real case (default: ``cases/default.toml`` at delta = 10 mm, 14 441
particles, 300 steps, a snapshot every 2 ms of simulated time) on ``--ranks`` ranks
with the ``mpiexec`` next to this Python, then reads the run folder: the bytes of
``vtk/`` and of ``run.h5`` + ``h5/`` per particle and snapshot (file sizes), the
write time of each snapshot (the driver's ``output t = ...; written in X s (VTK a s,
HDF5 b s)`` log lines; the first one, which loads meshio and h5py, is shown apart),
and the share of the run's wall time spent in output (``/meta`` ``io_time_s`` /
``wall_time_s``: snapshots, their diagnostics line, samples and checkpoints).

Part 2 calls the writers directly, on one process (size-1 communicator), for
``--synthetic`` particles of synthetic fields with the solver's dtypes, and sets the
time of one snapshot against the time of one solver step of that many particles,
estimated from part 1's particle-steps per second (so on the same machine and rank
count).

Nothing here is a test; the printed Markdown is what ``benchmarks/results/`` keeps.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

DEFAULT_SET = ["resolution.delta=0.01", "time.max_steps=300", "time.end=1.0", "output.interval=0.002",
               "output.checkpoint_interval=0.0"]
WRITE_RE = re.compile(r"output t = (\S+) s step (\d+): N = (\d+).*written in (\S+) s \(VTK (\S+) s, HDF5 (\S+) s\)")


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return f"{cpu}, {cores} usable cores, Python {platform.python_version()}, {platform.system()}"


def folder_bytes(path: Path, pattern: str = "**/*") -> int:
    return sum(p.stat().st_size for p in path.glob(pattern) if p.is_file())


# -- part 1: a real run ---------------------------------------------------------------

def real_run(args, out: Path) -> dict:
    mpiexec = Path(sys.executable).parent / "mpiexec"
    cmd = [str(mpiexec), "-n", str(args.ranks), sys.executable, "-m", "distsph.cli", "run", args.case,
           "--out", str(out), "--overwrite"]
    for item in DEFAULT_SET + args.set:
        cmd += ["--set", item]
    if args.device:
        cmd += ["--device", args.device]
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    start = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(f"run failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    process_wall = time.perf_counter() - start
    with h5py.File(out / "run.h5", "r") as f:
        meta = dict(f["meta"].attrs)
        n_snap = len(f["snapshots/steps"])
        dtypes = {k: f[f"snapshots/{int(f['snapshots/steps'][-1]):08d}/{k}"].dtype.str for k in
                  ("position", "velocity", "density", "pressure", "rank", "gid")}
    writes = [m.groups() for m in WRITE_RE.finditer((out / "log.txt").read_text())]
    total, vtk_t, h5_t = (np.array([float(w[i]) for w in writes]) for i in (3, 4, 5))
    n = int(meta["n_particles"])
    return {
        "n": n, "ranks": args.ranks, "snapshots": n_snap, "steps": int(meta["steps"]),
        "wall": float(meta["wall_time_s"]), "io": float(meta["io_time_s"]), "process_wall": process_wall,
        "psteps": float(meta["particle_steps"]), "devices": meta["devices"], "dtypes": dtypes,
        "vtk_bytes": folder_bytes(out / "vtk"), "h5_bytes": folder_bytes(out, "run.h5") + folder_bytes(out / "h5"),
        "ckpt_bytes": folder_bytes(out / "checkpoints"),
        "write_first": total[0], "write_med": statistics.median(total[1:]) if len(total) > 1 else total[0],
        "vtk_med": statistics.median(vtk_t[1:]) if len(total) > 1 else vtk_t[0],
        "h5_med": statistics.median(h5_t[1:]) if len(total) > 1 else h5_t[0],
    }


# -- part 2: the writers alone -------------------------------------------------------

def synthetic_fields(n: int, precision: str = "float32") -> dict[str, np.ndarray]:
    rng = np.random.default_rng(1)
    real = np.float32 if precision == "float32" else np.float64
    position = np.stack([rng.uniform(0, 10.13, n), rng.uniform(0, 0.005, n), rng.uniform(0, 0.1, n)], axis=1)
    return {"position": position, "velocity": rng.normal(0, 0.1, (n, 3)).astype(real),
            "density": 1000 + rng.normal(0, 1, n), "pressure": rng.normal(500, 100, n).astype(real),
            "rank": np.zeros(n, np.int32), "gid": np.arange(n, dtype=np.int64)}


def time_writers(n: int, repeat: int = 2) -> list[dict]:
    from mpi4py import MPI

    from distsph.io.checkpoint import write_checkpoint
    from distsph.io.hdf5 import HDF5RunWriter
    from distsph.io.vtk import VTKSeriesWriter

    comm = MPI.COMM_SELF
    fields = synthetic_fields(n)
    ckpt = {"x": fields["position"], "v": fields["velocity"], "drho": fields["density"] - 1000,
            "mass": np.full(n, 1e-4, np.float32), "gid": fields["gid"].astype(np.int32)}
    def hdf5(run_dir: Path, repeat: int) -> list[float]:
        seconds = []
        with HDF5RunWriter(run_dir, comm, metadata={}, mode="per-rank") as writer:
            for k in range(1, repeat + 1):
                t0 = time.perf_counter()
                writer.write_snapshot(k, 0.1 * k, fields)
                seconds.append(time.perf_counter() - t0)
        return seconds

    def each(write):
        def run(run_dir: Path, repeat: int) -> list[float]:
            seconds = []
            for k in range(1, repeat + 1):
                t0 = time.perf_counter()
                write(run_dir, k)
                seconds.append(time.perf_counter() - t0)
            return seconds
        return run

    cases = [
        ("VTK .vtu, zlib (default)", each(lambda d, k: VTKSeriesWriter(d, comm).write(k, 0.1 * k, fields))),
        ("VTK .vtu, raw (compression=None)",
         each(lambda d, k: VTKSeriesWriter(d, comm, compression=None).write(k, 0.1 * k, fields))),
        ("HDF5 per-rank + run.h5", hdf5),
        ("checkpoint (x, v, drho, mass, gid)",
         each(lambda d, k: write_checkpoint(d, comm, step=k, time=0.1 * k, fields=ckpt, scalars={"dt": 1e-5},
                                            config_toml="", keep=repeat + 1))),
    ]
    rows = []
    with tempfile.TemporaryDirectory(prefix="distsph_output_cost_") as tmp:
        for i, (label, fn) in enumerate(cases):
            run_dir = Path(tmp) / f"case_{i}"
            run_dir.mkdir()
            seconds = fn(run_dir, repeat)
            rows.append({"label": label, "seconds": min(seconds), "bytes_pp": folder_bytes(run_dir) / (repeat * n)})
    return rows


# -- report ---------------------------------------------------------------------------

def report(args, run: dict, synth: list[dict]) -> str:
    n, snaps = run["n"], run["snapshots"]
    step_s = run["wall"] / run["steps"]
    rate = run["psteps"] / run["wall"]  # particle-steps per second of wall time, output included
    lines = [
        f"# Output cost ({args.label})",
        "",
        f"Machine: {machine()}. Devices: {run['devices']}.",
        f"Command: `python benchmarks/output_cost.py {' '.join(sys.argv[1:])}`".rstrip() + ".",
        f"Case: `{Path(args.case).relative_to(ROOT) if Path(args.case).is_relative_to(ROOT) else args.case}` with "
        + ", ".join(f"`{s}`" for s in DEFAULT_SET + args.set) + f", {run['ranks']} ranks.",
        "",
        "## A real run",
        "",
        "| particles | ranks | steps | snapshots | VTK B/particle/snapshot | HDF5 B/particle/snapshot "
        "| write s/snapshot: total (VTK, HDF5) | first write s | step s | snapshot / step | output share of wall |",
        "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        f"| {n:,d} | {run['ranks']} | {run['steps']} | {snaps} | {run['vtk_bytes'] / (n * snaps):.1f} "
        f"| {run['h5_bytes'] / (n * snaps):.1f} | {run['write_med']:.4f} ({run['vtk_med']:.4f}, {run['h5_med']:.4f}) "
        f"| {run['write_first']:.3f} | {step_s:.4f} | {run['write_med'] / step_s:.2f} "
        f"| {100 * run['io'] / run['wall']:.1f} % ({run['io']:.2f} of {run['wall']:.1f} s) |",
        "",
        "Snapshot dtypes: " + ", ".join(f"{k} {v}" for k, v in run["dtypes"].items())
        + f". Raw field bytes: {sum(np.dtype(v).itemsize * (3 if k in ('position', 'velocity') else 1) for k, v in run['dtypes'].items())} B/particle."
        f" Checkpoints on disk at the end: {run['ckpt_bytes'] / n:.1f} B/particle (one final checkpoint)."
        f" Wall time of the whole `mpiexec` process (start-up, kernel loading): {run['process_wall']:.1f} s.",
        "",
        f"## The writers alone, {args.synthetic:,d} particles, one process",
        "",
        f"One solver step of {args.synthetic:,d} particles at this run's rate ({rate:.3g} particle-steps/s "
        f"on {run['ranks']} ranks, output included): {args.synthetic / rate:.2f} s.",
        "",
        "| writer | s/snapshot | B/particle | snapshot / step |",
        "| --- | ---: | ---: | ---: |",
    ]
    for row in synth:
        lines.append(f"| {row['label']} | {row['seconds']:.3f} | {row['bytes_pp']:.1f} "
                     f"| {row['seconds'] / (args.synthetic / rate):.2f} |")
    lines += ["", *conclusion(args, run, synth, rate)]
    return "\n".join(lines) + "\n"


def conclusion(args, run: dict, synth: list[dict], rate: float) -> list[str]:
    """Set the synthetic snapshot against a paper case's output interval (cases/solitary_e.toml)."""
    from distsph.config import load_case
    from distsph.geometry import count_particles

    cfg = load_case(ROOT / "cases" / "solitary_e.toml")
    n_e = count_particles(cfg)
    dt = cfg.still_water_dt  # distsph info's estimate
    steps_between = cfg.output.interval / dt
    snap_pp = sum(r["seconds"] for r in synth if r["label"].startswith(("VTK .vtu, zlib", "HDF5"))) / args.synthetic
    snap_e = snap_pp * n_e  # s per snapshot of case e, one process writing everything
    step_e = n_e / rate
    share = snap_e / (snap_e + steps_between * step_e)
    breakeven = snap_e / steps_between  # step time at which output would take half the wall time
    return [
        "## Reading",
        "",
        f"A default snapshot (VTK zlib + HDF5) costs {snap_pp * 1e6:.2f} s per million particles when one "
        f"process writes them all (each rank writes only its own rows, so R ranks divide this by about R), "
        f"that is {snap_pp * args.synthetic / (args.synthetic / rate):.2f} of one solver step of as many particles here. "
        f"The zlib-compressed .vtu is {100 * synth[0]['seconds'] / (snap_pp * args.synthetic):.0f} % of it "
        f"(raw .vtu: {synth[0]['seconds'] / synth[1]['seconds']:.1f} times faster, "
        f"{synth[1]['bytes_pp'] / synth[0]['bytes_pp']:.1f} times larger on random data; a real run's fields "
        f"compress better, see the first table); HDF5 and checkpoints write at about disk speed.",
        "",
        f"Paper case e (`cases/solitary_e.toml`: {n_e:,d} particles, a snapshot every "
        f"{cfg.output.interval:g} s, dt ~ {dt:.3g} s, so ~{steps_between:,.0f} steps between snapshots): "
        f"a snapshot of {snap_e:.1f} s against ~{steps_between * step_e / 3600:.0f} h of stepping at this "
        f"machine's rate is {100 * share:.3f} % of the run. Snapshots would reach half of the wall time only "
        f"if one step of case e took less than {1e3 * breakeven:.2f} ms (GPU step times are not measured here; "
        f"two force evaluations over ~70 neighbours of 1.4 M particles take far longer than that), so million-particle snapshots do not dominate a step at the cases' output "
        f"intervals; only an output interval of a few steps would make them matter.",
    ]


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--case", default=str(ROOT / "cases" / "default.toml"))
    p.add_argument("--ranks", type=int, default=2)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help=f"more overrides, after the defaults {DEFAULT_SET}")
    p.add_argument("--device", choices=("auto", "cpu", "cuda"))
    p.add_argument("--synthetic", type=int, default=1_000_000, help="particles for the direct writer timing")
    p.add_argument("--out", type=Path, help="run folder (default: a temporary one, removed)")
    p.add_argument("--label", default="2-core CPU container")
    p.add_argument("--save", type=Path, help="also write the Markdown here")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="distsph_output_run_") as tmp:
        run = real_run(args, args.out or Path(tmp) / "run")
    synth = time_writers(args.synthetic)
    text = report(args, run, synth)
    print(text)
    if args.save:
        args.save.parent.mkdir(parents=True, exist_ok=True)
        args.save.write_text(text)


if __name__ == "__main__":
    main()
