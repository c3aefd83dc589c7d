"""Several solver runs side by side on one machine, detached, then collected (GPU study runs).

    python benchmarks/solitary_batch.py start ROOT NAME=CASE[@KEY=VALUE@...] ... [--device cuda]
    python benchmarks/solitary_batch.py start ROOT --runs FILE        (one NAME=CASE@... per line)
    python benchmarks/solitary_batch.py wait ROOT [--for SECONDS] [--ckpt] --out DIR

``start`` launches one ``distsph run`` per NAME in its own process session (so that
a lent machine's call may return while the runs go on), logging to ROOT/NAME.log,
and returns. ``wait`` polls until every run has ended or it has waited SECONDS, printing each run's last progress line every 30 s, then packs what a
later ``distsph analyze`` needs (run.h5, config.toml, log; the newest checkpoint of
a run still going or stopped at its wall limit) into DIR/results.tar.gz and, per
unfinished run, DIR/ckpt_NAME.tar (kept under 16 MiB a file when it fits).
Many small runs share one GPU well: each is bound by launch latency, not by
the card (benchmarks/results/ notes the measured rates).
"""

import argparse
import json
import os
import subprocess
import sys
import tarfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def start(root: Path, specs: list[str], device: str) -> None:
    root.mkdir(parents=True, exist_ok=True)
    procs = {}
    for spec in specs:
        name, _, rest = spec.partition("=")
        case, *sets = rest.split("@")
        cmd = [sys.executable, "-m", "distsph.cli", "run", case, "--out", str(root / name), "--device", device,
               "--overwrite"]
        for s in sets:
            cmd += ["--set", s]
        log = open(root / f"{name}.log", "w")
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        p = subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, start_new_session=True, env=env)
        procs[name] = {"pid": p.pid, "cmd": cmd}
        print(f"started {name}: pid {p.pid}: {' '.join(cmd)}", flush=True)
    (root / "batch.json").write_text(json.dumps({"t0": time.time(), "runs": procs}, indent=1))


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except OSError:
        return False
    try:  # a finished child of a session that is gone becomes a zombie: count it as ended
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def last_line(path: Path, key: str = "") -> str:
    lines = [ln for ln in path.read_text(errors="replace").splitlines() if key in ln]
    return lines[-1][:160] if lines else ""


def wait(root: Path, wait_for: float, out: Path, ckpt: bool) -> None:
    batch = json.loads((root / "batch.json").read_text())
    runs, t_wait = batch["runs"], time.time()
    last = 0.0
    while True:
        running = [n for n, r in runs.items() if alive(r["pid"])]
        now = time.time()
        if not running or now - t_wait > wait_for:
            break
        if now - last > 30:
            print(f"[{now - batch['t0']:.0f} s] running: {', '.join(running)}", flush=True)
            for n in running:
                print(f"  {n}: {last_line(root / f'{n}.log', 't = ')}", flush=True)
            last = now
        time.sleep(2)
    pack(root, runs, out, ckpt)


def pack(root: Path, runs: dict, out: Path, ckpt: bool) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with tarfile.open(out / "results.tar.gz", "w:gz") as tar:
        for name in runs:
            tar.add(root / f"{name}.log", arcname=f"{name}.log")
            for f in ("run.h5", "config.toml"):
                if (root / name / f).exists():
                    tar.add(root / name / f, arcname=f"{name}/{f}")
    for name in runs:
        done = "done: t =" in (root / f"{name}.log").read_text(errors="replace")
        print(f"{name}: {'finished' if done else 'NOT finished'}; {last_line(root / f'{name}.log', 'done') or last_line(root / f'{name}.log', 't = ')}")
        ckpts = sorted((root / name / "checkpoints").glob("ckpt_*")) if (root / name / "checkpoints").exists() else []
        if ckpt and not done and ckpts:
            with tarfile.open(out / f"ckpt_{name}.tar", "w") as tar:
                tar.add(ckpts[-1], arcname=f"{name}/checkpoints/{ckpts[-1].name}")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("mode", choices=("start", "wait"))
    ap.add_argument("root", type=Path)
    ap.add_argument("specs", nargs="*")
    ap.add_argument("--device", default="cuda")
    ap.add_argument("--runs", type=Path, help="file of run specs, one per line (# comments)")
    ap.add_argument("--for", dest="wait_for", type=float, default=540.0, help="wait at most this long [s]")
    ap.add_argument("--ckpt", action="store_true", help="also pack checkpoints of unfinished runs")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    if args.mode == "start":
        specs = list(args.specs)
        if args.runs:
            specs += [ln.strip() for ln in args.runs.read_text().splitlines() if ln.strip() and ln[0] != "#"]
        start(args.root, specs, args.device)
    else:
        wait(args.root, args.wait_for, args.out or args.root, args.ckpt)
    return 0


if __name__ == "__main__":
    sys.exit(main())
