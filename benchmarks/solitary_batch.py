"""Several solver runs side by side on one machine, detached, then collected (GPU study runs).

    python benchmarks/solitary_batch.py start ROOT NAME=CASE[@KEY=VALUE@...] ... [--device cuda]
    python benchmarks/solitary_batch.py start ROOT --runs FILE        (one NAME=CASE@... per line)
    python benchmarks/solitary_batch.py start ROOT --runs FILE --serial --deadline SECONDS [--resume] [--only A,B]
    python benchmarks/solitary_batch.py wait ROOT [--for SECONDS] [--ckpt] --out DIR
    python benchmarks/solitary_batch.py unpack ROOT CALL_DIR [CALL_DIR ...] [--only A,B]

``start`` launches one ``distsph run`` per NAME in its own process session (so that
a lent machine's call may return while the runs go on), logging to ROOT/NAME.log,
and returns. ``--serial`` runs them one after another instead (one GPU: several
processes only time-slice it), each with ``time.wall_limit`` set to what is left
of ``--deadline`` so the last one checkpoints in time; ``--resume`` skips runs
whose log says done and continues the others from their checkpoints. ``wait`` polls until every run has ended or it has waited SECONDS, printing each run's last progress line every 30 s, then packs what a
later ``distsph analyze`` needs (run.h5, config.toml, log; the newest checkpoint of
a run still going or stopped at its wall limit) into DIR/results.tar.gz and, per
unfinished run, DIR/ckpt_NAME.tar (kept under 16 MiB a file when it fits).
``unpack`` is the way back, on the machine the results come to: the folders
that calls returned (each with results.tar.gz and ckpt_NAME.tar, or its pieces
ckpt_NAME.tar.part-aa, -ab, ... that benchmarks/device/solitary.sh splits it
into), oldest first, unpacked into ROOT (later calls' files replace earlier
ones; a run's checkpoints are replaced by the newest returned), ready for
``distsph analyze ROOT/NAME`` or to be carried on and resumed.
Many small runs share one GPU well: each is bound by launch latency, not by
the card (benchmarks/results/ notes the measured rates).
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def parse_spec(spec: str) -> tuple[str, str, list[str]]:
    """(name, case file, ["KEY=VALUE", ...]) of one spec NAME=CASE@KEY=VALUE@..."""
    name, _, rest = spec.partition("=")
    case, *sets = rest.split("@")
    return name, case, sets


def read_specs(path: Path) -> list[str]:
    """The specs of a runs file: its lines less blank ones and # comments."""
    return [ln.strip() for ln in path.read_text().splitlines() if ln.strip() and not ln.strip().startswith("#")]


def run_cmd(root: Path, spec: str, device: str, resume: bool) -> tuple[str, list[str]]:
    """(name, the distsph command) of one spec; with ``resume`` a run that has a checkpoint restarts."""
    name, case, sets = parse_spec(spec)
    if resume and (root / name / "checkpoints").is_dir():
        cmd = [sys.executable, "-m", "distsph.cli", "run", "--restart", str(root / name), "--device", device]
    else:
        cmd = [sys.executable, "-m", "distsph.cli", "run", case, "--out", str(root / name), "--device", device,
               "--overwrite"]
    for s in sets:
        cmd += ["--set", s]
    return name, cmd


def done(log: Path) -> bool:
    return log.exists() and "done: t =" in log.read_text(errors="replace")


def chain(root: Path, specs: list[str], device: str, deadline: float, resume: bool) -> None:
    """Run the specs one after another, each stopped (checkpointed) before the deadline [s from now]."""
    t_end = time.time() + deadline
    for spec in specs:
        name, cmd = run_cmd(root, spec, device, resume)
        left = t_end - time.time() - 20.0  # the checkpoint and the exit inside the deadline
        if (resume and done(root / f"{name}.log")) or left < 60.0:
            continue
        with open(root / f"{name}.log", "a") as log:
            subprocess.run([*cmd, "--set", f"time.wall_limit={left:.0f}"], cwd=ROOT, stdout=log,
                           stderr=subprocess.STDOUT, env=dict(os.environ, PYTHONUNBUFFERED="1"))


def start(root: Path, specs: list[str], device: str, serial: bool = False, deadline: float = 540.0,
          resume: bool = False) -> None:
    root.mkdir(parents=True, exist_ok=True)
    procs = {}
    if serial:
        for spec in specs:
            (root / f"{spec.partition('=')[0]}.log").touch()
        cmd = [sys.executable, __file__, "chain", str(root), *specs, "--device", device, "--deadline", str(deadline)]
        cmd += ["--resume"] if resume else []
        p = subprocess.Popen(cmd, cwd=ROOT, start_new_session=True, stdout=subprocess.DEVNULL,
                             stderr=open(root / "chain.err", "a"))
        procs = {spec.partition("=")[0]: {"pid": p.pid, "cmd": cmd} for spec in specs}
        print(f"started the chain: pid {p.pid}: {' '.join(cmd)}", flush=True)
        (root / "batch.json").write_text(json.dumps({"t0": time.time(), "runs": procs}, indent=1))
        return
    for spec in specs:
        name, cmd = run_cmd(root, spec, device, resume=False)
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
        finished = done(root / f"{name}.log")
        print(f"{name}: {'finished' if finished else 'NOT finished'}; {last_line(root / f'{name}.log', 'done') or last_line(root / f'{name}.log', 't = ')}")
        ckpts = sorted((root / name / "checkpoints").glob("ckpt_*")) if (root / name / "checkpoints").exists() else []
        if ckpt and not finished and ckpts:
            with tarfile.open(out / f"ckpt_{name}.tar", "w") as tar:
                tar.add(ckpts[-1], arcname=f"{name}/checkpoints/{ckpts[-1].name}")


def _members(tar: tarfile.TarFile, only: set | None) -> list:
    """The tar's members of the runs in ``only`` (all where None); refuses a path that leaves the folder."""
    picked = []
    for m in tar.getmembers():
        if m.name.startswith(("/", "..")) or "/../" in m.name or not (m.isfile() or m.isdir()):
            raise ValueError(f"{tar.name}: refusing member {m.name!r}")
        run = m.name.split("/")[0].removesuffix(".log")
        if only is None or run in only:
            picked.append(m)
    return picked


def _checkpoint_tar(call: Path, name: str) -> Path:
    """ckpt_NAME.tar of a call folder, or a temporary file joined from its .part-* pieces where it was split."""
    whole = call / f"ckpt_{name}.tar"
    if whole.is_file():
        return whole
    fd, joined = tempfile.mkstemp(suffix=f"_ckpt_{name}.tar")
    with os.fdopen(fd, "wb") as out:
        for p in sorted(call.glob(f"ckpt_{name}.tar.part-*")):
            out.write(p.read_bytes())
    return Path(joined)


_SAFE = {"filter": "data"} if hasattr(tarfile, "data_filter") else {}  # Python >= 3.11.4 checks members too


def unpack(root: Path, calls: list[Path], only: set | None = None) -> dict:
    """Unpack the call folders (oldest first) into ``root``; {run: its newest checkpoint folder, or None}."""
    root.mkdir(parents=True, exist_ok=True)
    runs = set()
    for call in calls:
        if not (call / "results.tar.gz").is_file():
            raise FileNotFoundError(f"{call}: no results.tar.gz (not a folder a call returned)")
        with tarfile.open(call / "results.tar.gz") as tar:
            members = _members(tar, only)
            tar.extractall(root, members=members, **_SAFE)
            runs |= {m.name.split("/")[0] for m in members if "/" in m.name}
        names = {p.name.removeprefix("ckpt_").split(".tar")[0] for p in call.glob("ckpt_*.tar*")}
        for name in sorted(n for n in names if only is None or n in only):
            ckpt = _checkpoint_tar(call, name)
            shutil.rmtree(root / name / "checkpoints", ignore_errors=True)  # the newest returned replaces it
            try:
                with tarfile.open(ckpt) as tar:
                    tar.extractall(root, members=_members(tar, {name}), **_SAFE)
            finally:
                if ckpt.parent != call:
                    ckpt.unlink()
    return {n: max((root / n / "checkpoints").glob("ckpt_*"), default=None) for n in sorted(runs)}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("mode", choices=("start", "wait", "chain", "unpack"))
    ap.add_argument("root", type=Path)
    ap.add_argument("specs", nargs="*", help="run specs; unpack: the call folders, oldest first")
    ap.add_argument("--device", default="cuda")
    ap.add_argument("--runs", type=Path, help="file of run specs, one per line (# comments)")
    ap.add_argument("--for", dest="wait_for", type=float, default=540.0, help="wait at most this long [s]")
    ap.add_argument("--ckpt", action="store_true", help="also pack checkpoints of unfinished runs")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--serial", action="store_true", help="one run after another (one GPU)")
    ap.add_argument("--deadline", type=float, default=540.0, help="serial: all runs stop by then [s]")
    ap.add_argument("--resume", action="store_true", help="serial: skip finished runs, restart the others")
    ap.add_argument("--only", help="comma-separated run names: just these, in this order")
    args = ap.parse_args()
    if args.mode == "unpack":
        for name, ckpt in unpack(args.root, [Path(p) for p in args.specs],
                                 set(args.only.split(",")) if args.only else None).items():
            log = args.root / f"{name}.log"
            state = "done" if done(log) else f"to resume from {ckpt}" if ckpt else "stopped, no checkpoint returned"
            print(f"{name}: {state}; {last_line(log, 't = ') if log.exists() else 'no log'}")
        return 0
    specs = list(args.specs)
    if args.runs:
        specs += read_specs(args.runs)
    if args.only:
        by_name = {spec.partition("=")[0]: spec for spec in specs}
        unknown = [n for n in args.only.split(",") if n not in by_name]
        if unknown:
            ap.error(f"--only: no run named {', '.join(unknown)} (known: {', '.join(by_name)})")
        specs = [by_name[n] for n in args.only.split(",")]
    if args.mode == "start":
        start(args.root, specs, args.device, args.serial, args.deadline, args.resume)
    elif args.mode == "chain":
        chain(args.root, specs, args.device, args.deadline, args.resume)
    else:
        wait(args.root, args.wait_for, args.out or args.root, args.ckpt)
    return 0


if __name__ == "__main__":
    sys.exit(main())
