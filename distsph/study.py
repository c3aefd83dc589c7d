"""``distsph study SPEC.toml``: the speed-against-accuracy sweep of one case.

A study spec is TOML data (nothing in it is executed)::

    case = "../cases/still_water.toml"   # relative to the spec file
    ranks = 1                            # MPI ranks per run (mpiexec next to sys.executable if > 1)
    device = "cpu"                       # auto | cpu | cuda, passed to `distsph run --device`
    out = "studies/quick_still"          # study folder, relative to the working directory
    metric = "still_water"               # still_water | solitary
    mode = "grid"                        # grid: every combination; axis: one axis at a time
    cost = "wall_time"                   # Pareto abscissa: particle_steps | wall_time
    error = "p_err_max"                  # Pareto ordinate: a column of the metric
    timeout_s = 0                        # kill a run after this wall time [s]; 0: no limit

    [axes]                               # case key -> list of values (TOML values)
    "physics.density_diffusion" = ["renormalized", "molteni", "off"]
    "numerics.precision" = ["float32", "float64"]

    [set]                                # overrides common to every run
    "time.end" = 0.3

Keys may be quoted (``"time.end" = 0.3``) or nested tables (``[set.time]``).
The spec is checked like a case file before anything runs or is written: an
unknown key or a bad value is a :class:`ConfigError` naming it (exit status
2), and every point's case is loaded with its overrides, so an axis key that
is not a case key, or a value out of its range, stops the study at once.

Each point K runs ``distsph run CASE --set ... --out OUT/point_K`` in a child
process. ``OUT/point_K.json`` records the child (settings, exit status,
message, wall time [s], peak RSS [MiB]) and ``OUT/point_K.log`` its output. A
point whose record says it finished is not run again (a study resumes where
it stopped); a record made with other settings stops the study (exit 2).
Failed points (non-zero exit; 3 = a particle was lost) are recorded, not run
again unless ``retry_failed``, and never abort the study.

Outputs: ``OUT/study.csv``, ``OUT/study.md`` (the Markdown table),
``OUT/pareto.png`` (error against cost, log axes, Pareto front marked and
labelled) and a copy of the spec, ``OUT/spec.toml``. Metrics are measured
again from each run directory every time the study is (re)run.

Still-water metrics (``metric = "still_water"``), from the ``run.h5``
snapshots (docs/run_layout.md); the second half is the snapshots with
t >= t_end / 2 (t = 0 excluded):

- ``p_err_max``, ``p_err_rms``: max and RMS over interior particles of
  |p_mean - p_ref| / p_ref, where p_mean is each particle's (by ``gid``)
  time-mean pressure over the second half and p_ref = rho0 g (level - z_mean)
  at its time-mean height; level = the still-water level of the case's
  (single) fluid block as the lattice fills it (``geometry.filled_levels``),
  interior = more than delta from the walls x = 0, x = L, z = 0 and below
  level - delta.
- ``vmax_over_c0``: the largest speed over the second half / sqrt(g H), H =
  ``physics.depth``.
- ``energy_drift``: (E(t_end) - E(0)) / E(0) with E = sum m (|v|^2/2 + g z)
  (kinetic + potential about z = 0; the elastic energy of the weakly
  compressible fluid is not included), m = density(t = 0) dx^3 per particle,
  which is exactly the mass ``geometry.build_particles`` gives (snapshots do
  not store mass).
- ``mass_drift``: (M(t_end) - M(0)) / M(0) with the same m per gid: masses are
  constant in this scheme, so it is non-zero only if particles go missing
  from the snapshots (a lost particle fails the run with exit 3 first).
- ``density_drift``: relative change of the mean density from t = 0 to
  t_end (the compression of the column, which the mass cannot show).

Solitary metrics (``metric = "solitary"``): ``sigma_II`` (RMS deviation from
the second-order speed c2), ``rms_c1``, ``n_speeds`` and ``mean_A_over_H``
from ``analysis.report``'s ``load_run``, ``measure_run`` and ``summarize``
(the functions behind ``analyze_runs``, without its figures).

Cost columns: ``particle_steps`` and ``run_wall_s`` (the solver's wall time
[s]) from ``run.h5`` /meta, ``psteps_per_s`` their ratio, ``wall_s`` the
child's whole wall time [s] (start-up and kernel compilation included),
``peak_rss_mib`` the child's peak resident set size [MiB] (VmHWM, see :func:`launch`)
(the largest single process: with several ranks, one rank, not their sum)
and ``peak_mem_mib`` the same on CPU runs, ``n/a`` when a run used a GPU
(device memory is not measured).
"""

from __future__ import annotations

import csv
import itertools
import json
import logging
import math
import os
import shutil
import signal
import subprocess
import sys
import time as wallclock
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .config import ConfigError, Key, _check, _value, load_case

log = logging.getLogger(__name__)

PACKAGE_ROOT = Path(__file__).resolve().parent.parent

METRICS = {
    "still_water": ("p_err_max", "p_err_rms", "vmax_over_c0", "energy_drift", "mass_drift", "density_drift"),
    "solitary": ("sigma_II", "rms_c1", "n_speeds", "mean_A_over_H"),
}
"""The metric columns of each metric kind; the first is the default Pareto error."""

SPEC_KEYS = {
    "name": Key("", str, "study name (default: the spec file's stem)"),
    "description": Key("", str, "free text"),
    "case": Key("", str, "case TOML, relative to the spec file (required)"),
    "ranks": Key(1, int, "MPI ranks per run", 1, 4096),
    "device": Key("auto", str, "device of every run (distsph run --device)", choices=("auto", "cpu", "cuda")),
    "out": Key("", str, "study folder, relative to the working directory (default studies/<name>)"),
    "metric": Key("", str, "what is measured (required)", choices=tuple(METRICS)),
    "mode": Key("grid", str, "grid: all combinations; axis: one axis at a time about the first values",
                choices=("grid", "axis")),
    "cost": Key("particle_steps", str, "Pareto abscissa", choices=("particle_steps", "wall_time")),
    "error": Key("", str, "Pareto ordinate: a metric column (default: the metric's first)"),
    "timeout_s": Key(0.0, float, "kill a run after this wall time [s]; 0: no limit", 0.0, 1e7),
}
TABLE_KEYS = ("axes", "set")
COST_COLUMNS = {"particle_steps": "particle_steps", "wall_time": "run_wall_s"}


# --------------------------------------------------------------------------- the spec


@dataclass(frozen=True)
class Point:
    """One run of the study: its number and the axis values it takes."""

    index: int
    values: dict

    @property
    def name(self) -> str:
        return f"point_{self.index}"


@dataclass(frozen=True)
class StudySpec:
    """A validated study spec (paths resolved)."""

    path: Path
    name: str
    case: Path
    ranks: int
    device: str
    out: Path
    metric: str
    mode: str
    cost: str
    error: str
    timeout_s: float
    axes: dict
    common: tuple
    points: tuple = field(default=())

    def overrides(self, point: Point) -> list[str]:
        """The ``--set`` items of one point: the common ones, then its axis values."""
        return list(self.common) + [f"{k}={_value(v)}" for k, v in point.values.items()]


def load_spec(path, out=None) -> StudySpec:
    """Read and check a study spec; ``out`` replaces its ``out`` key. Raises ConfigError."""
    path = Path(path)
    raw = _read_toml(path)
    where = f"study spec {path}"
    unknown = sorted(set(raw) - set(SPEC_KEYS) - set(TABLE_KEYS))
    if unknown:
        raise ConfigError(f"{where}: unknown key '{unknown[0]}' "
                          f"(allowed: {', '.join(list(SPEC_KEYS) + list(TABLE_KEYS))})")
    v = {k: _spec_value(where, k, spec, raw.get(k, spec.default)) for k, spec in SPEC_KEYS.items()}
    for k in ("case", "metric"):
        if not v[k]:
            raise ConfigError(f"{where}: '{k}' is required")
    axes, common = _axes(where, raw.get("axes")), _common(where, raw.get("set", {}))
    _check_tables(where, axes, common)
    name = v["name"] or path.stem
    spec = StudySpec(path=path, name=name, case=(path.parent / v["case"]).resolve(), ranks=v["ranks"],
                     device=v["device"], out=Path(out or v["out"] or Path("studies") / name),
                     metric=v["metric"], mode=v["mode"], cost=v["cost"],
                     error=_error_column(where, v["metric"], v["error"]), timeout_s=v["timeout_s"],
                     axes=axes, common=tuple(f"{k}={_value(x)}" for k, x in common.items()))
    spec = _with_points(spec)
    _check_launcher(where, spec.ranks)
    return spec


def _read_toml(path: Path) -> dict:
    if not path.is_file():
        raise ConfigError(f"study spec not found: {path}")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None


def _spec_value(where: str, key: str, spec: Key, value):
    try:
        return _check(key, spec, value)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _flatten(table: dict, prefix: str = "") -> dict:
    """Nested tables to dotted keys: {"time": {"end": 1}} -> {"time.end": 1}."""
    out = {}
    for key, value in table.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _axes(where: str, table) -> dict:
    """[axes]: dotted case key -> non-empty list of distinct values."""
    if not isinstance(table, dict) or not table:
        raise ConfigError(f"{where}: '[axes]' is required: case key -> list of values")
    axes = _flatten(table)
    for key, values in axes.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{where}: axes '{key}' must be a non-empty list of values, got {values!r}")
        if any(values.count(x) > 1 for x in values):
            raise ConfigError(f"{where}: axes '{key}' = {values!r}: values must be distinct")
    return axes


def _common(where: str, table) -> dict:
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: 'set' must be a table of case key = value")
    return _flatten(table)


def _check_tables(where: str, axes: dict, common: dict) -> None:
    for key in list(axes) + list(common):
        if key == "numerics.device":
            raise ConfigError(f"{where}: '{key}': use the spec's 'device' key")
        if key in axes and key in common:
            raise ConfigError(f"{where}: '{key}' is both in [axes] and in [set]")
    for key, value in list(axes.items()) + list(common.items()):
        for item in value if key in axes else [value]:
            try:
                _value(item)
            except TypeError:
                raise ConfigError(f"{where}: '{key}' = {item!r}: not a plain TOML value") from None


def _error_column(where: str, metric: str, error: str) -> str:
    columns = METRICS[metric]
    if error and error not in columns:
        raise ConfigError(f"{where}: 'error' = {error!r} is not allowed for metric {metric!r} "
                          f"(choose from {', '.join(map(repr, columns))})")
    return error or columns[0]


def _check_launcher(where: str, ranks: int) -> None:
    if ranks > 1 and not mpiexec().exists():
        raise ConfigError(f"{where}: 'ranks' = {ranks} needs {mpiexec()}, which does not exist")


def mpiexec() -> Path:
    """The launcher next to sys.executable (the MPI that mpi4py uses)."""
    return Path(sys.executable).parent / "mpiexec"


def make_points(axes: dict, mode: str) -> list[Point]:
    """grid: every combination (first axis slowest); axis: the first values, then one axis at a time."""
    keys, lists = list(axes), list(axes.values())
    if mode == "grid":
        combos = list(itertools.product(*lists))
    else:
        base = [values[0] for values in lists]
        combos = [tuple(base)] + [tuple(base[:i] + [x] + base[i + 1:])
                                  for i, values in enumerate(lists) for x in values[1:]]
    return [Point(i, dict(zip(keys, c))) for i, c in enumerate(combos)]


def _with_points(spec: StudySpec) -> StudySpec:
    """Load the case of every point with its overrides (the check of every axis key and value)."""
    points = make_points(spec.axes, spec.mode)
    for point in points:
        try:
            cfg = load_case(spec.case, spec.overrides(point) + [f'numerics.device="{spec.device}"'])
        except ConfigError as exc:
            raise ConfigError(f"study spec {spec.path}: {point.name} ({_settings_text(point)}): {exc}") from None
        _check_outputs(spec, point, cfg)
    return replace(spec, points=tuple(points))


def _settings_text(point: Point) -> str:
    return ", ".join(f"{k}={_value(v)}" for k, v in point.values.items())


def _check_outputs(spec: StudySpec, point: Point, cfg) -> None:
    """The metric needs the HDF5 file and its snapshots (still water) or surface samples (solitary)."""
    where = f"study spec {spec.path}: {point.name}"
    if not cfg.output.hdf5:
        raise ConfigError(f"{where}: 'output.hdf5' must be true: the metrics read run.h5")
    if spec.metric == "still_water" and not 0 < cfg.output.interval <= cfg.time.end / 4:
        raise ConfigError(f"{where}: 'output.interval' = {cfg.output.interval!r} must be in "
                          f"(0, time.end/4 = {cfg.time.end / 4:g}] for the still-water metric")
    if spec.metric == "solitary" and cfg.output.sample_interval <= 0:
        raise ConfigError(f"{where}: 'output.sample_interval' must be > 0 for the solitary metric")


# --------------------------------------------------------------------------- running


@dataclass
class Launch:
    """What one child process did: exit status, wall time [s], peak RSS [KiB]."""

    exit_code: int
    wall_s: float
    maxrss_kib: int
    timed_out: bool = False


def launch(cmd: list[str], log_path: Path, timeout_s: float = 0.0, env: dict | None = None) -> Launch:
    """Run ``cmd`` with stdout+stderr into ``log_path`` and wait for it.

    Peak memory is the largest ``VmHWM`` (the high-water resident set of one
    process's own address space, /proc/PID/status) of the child and its
    descendants (e.g. the ranks under mpiexec), sampled every 50 ms. Not
    ``ru_maxrss``: on Linux a child's ru_maxrss starts at the parent's
    resident set at fork (measured: a child running ``pass`` from a 500 MB
    parent reported 529 MB), so it would charge this process's memory to every
    point. ``timeout_s`` > 0 ends the child's process group after that many seconds.
    """
    start = wallclock.perf_counter()
    with open(log_path, "w") as sink:
        proc = subprocess.Popen(cmd, stdout=sink, stderr=subprocess.STDOUT, env=env, start_new_session=True)
    try:
        status, usage, timed_out = _wait(proc, start, timeout_s)
    except BaseException:
        _end_group(proc)
        raise
    proc.returncode = os.waitstatus_to_exitcode(status)
    return Launch(proc.returncode, wallclock.perf_counter() - start, int(usage), timed_out)


def _hwm_kib(pid: int) -> int:
    """Largest VmHWM [KiB] of ``pid`` and its descendants (0 where /proc has none)."""
    peak, todo = 0, [pid]
    while todo:
        p = todo.pop()
        try:
            for line in Path(f"/proc/{p}/status").read_text().splitlines():
                if line.startswith("VmHWM:"):
                    peak = max(peak, int(line.split()[1]))
            for task in Path(f"/proc/{p}/task").iterdir():
                todo += [int(c) for c in (task / "children").read_text().split()]
        except (OSError, ValueError):
            continue
    return peak


def _wait(proc, start: float, timeout_s: float):
    """(wait status, peak VmHWM [KiB], timed out) of the child."""
    timed_out, peak = False, 0
    while True:
        peak = max(peak, _hwm_kib(proc.pid))
        pid, status, _ = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            return status, peak, timed_out
        if timeout_s > 0 and not timed_out and wallclock.perf_counter() - start > timeout_s:
            log.warning("pid %d: over %.0f s, ending it", proc.pid, timeout_s)
            _signal_group(proc, signal.SIGTERM)
            timed_out = True
        wallclock.sleep(0.05)


def _signal_group(proc, sig) -> None:
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass


def _end_group(proc) -> None:
    """Stop the child we started (its own process group) and reap it."""
    _signal_group(proc, signal.SIGTERM)
    try:
        os.wait4(proc.pid, 0)
    except ChildProcessError:
        pass


def run_command(spec: StudySpec, point: Point, run_dir: Path) -> list[str]:
    """The ``distsph run`` command line of one point (under mpiexec when ranks > 1)."""
    cmd = [sys.executable, "-m", "distsph.cli", "run", str(spec.case), "--out", str(run_dir),
           "--device", spec.device, "--overwrite"]
    for item in spec.overrides(point):
        cmd += ["--set", item]
    if spec.ranks > 1:
        cmd = [str(mpiexec()), "-n", str(spec.ranks)] + cmd
    return cmd


def child_env() -> dict:
    """The environment of a run: this one, with this package first on PYTHONPATH."""
    path = os.environ.get("PYTHONPATH", "")
    return dict(os.environ, PYTHONPATH=str(PACKAGE_ROOT) + (os.pathsep + path if path else ""))


def _record_key(spec: StudySpec, point: Point) -> dict:
    return {"case": str(spec.case), "settings": spec.overrides(point), "ranks": spec.ranks, "device": spec.device}


def previous_record(spec: StudySpec, point: Point) -> dict | None:
    """The record of an earlier run of this point, or None; ConfigError if it was another point."""
    path = spec.out / f"{point.name}.json"
    if not path.is_file():
        return None
    record = json.loads(path.read_text())
    if {k: record.get(k) for k in _record_key(spec, point)} != _record_key(spec, point):
        raise ConfigError(f"{path} was made with other settings ({', '.join(record.get('settings', []))}): "
                          f"use another study folder (--out) or delete {spec.out / point.name}*")
    return record


def run_point(spec: StudySpec, point: Point) -> dict:
    """Run one point into ``OUT/point_K``; write and return its record."""
    run_dir = spec.out / point.name
    log.info("%s: running %s", point.name, _settings_text(point))
    done = launch(run_command(spec, point, run_dir), spec.out / f"{point.name}.log", spec.timeout_s, child_env())
    ok = done.exit_code == 0 and _finished(run_dir)
    record = {**_record_key(spec, point), "index": point.index, "values": point.values,
              "status": "ok" if ok else "failed", "exit_code": done.exit_code,
              "message": "" if ok else _failure_message(done, spec.out / f"{point.name}.log"),
              "wall_s": done.wall_s, "peak_rss_mib": done.maxrss_kib / 1024.0}
    (spec.out / f"{point.name}.json").write_text(json.dumps(record, indent=2))
    log.info("%s: %s in %.1f s%s", point.name, record["status"], done.wall_s,
             f" ({record['message']})" if record["message"] else "")
    return record


def _finished(run_dir: Path) -> bool:
    """A run finished if run.h5 /meta has the wall time that the driver writes at the end."""
    import h5py

    try:
        with h5py.File(run_dir / "run.h5", "r") as f:
            return "wall_time_s" in f["meta"].attrs
    except (OSError, KeyError):
        return False


def _failure_message(done: Launch, log_path: Path) -> str:
    """One line: the exit status and the child's most telling output line."""
    if done.timed_out:
        return "timed out"
    lines = [ln.strip() for ln in log_path.read_text(errors="replace").splitlines() if ln.strip()]
    tell = [ln for ln in lines if "stopping:" in ln or ln.startswith("distsph:") or "Error" in ln]
    what = {3: "particle lost", 2: "bad case or run directory"}.get(done.exit_code, f"exit {done.exit_code}")
    if done.exit_code == 0:
        what = "exit 0 but run.h5 has no final /meta wall_time_s"
    last = (tell or lines or ["no output"])[-1]
    return f"{what}: {last}"[:300]


def run_study(spec: StudySpec, retry_failed: bool = False) -> dict:
    """Run (or resume) every point, measure it, write the CSV, Markdown and Pareto plot.

    Returns {"rows": [...], "table": Markdown table, "front": [point indices]}.
    """
    records = [previous_record(spec, p) for p in spec.points]  # all checked before anything runs
    spec.out.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(spec.path, spec.out / "spec.toml")
    rows = []
    for point, record in zip(spec.points, records):
        if record is not None and (record["status"] == "ok" or not retry_failed):
            log.info("%s: %s earlier, not run again", point.name, "finished" if record["status"] == "ok" else "failed")
        else:
            record = run_point(spec, point)
        rows.append(point_row(spec, point, record))
    return write_outputs(spec, rows)


# --------------------------------------------------------------------------- measuring


def point_row(spec: StudySpec, point: Point, record: dict) -> dict:
    """One CSV row: settings, status, costs and metrics (NaN where there are none)."""
    row = {"point": point.index, **{k: _cell(v) for k, v in point.values.items()},
           "status": record["status"], "exit_code": record["exit_code"], "message": record["message"],
           "wall_s": record["wall_s"], "peak_rss_mib": record["peak_rss_mib"]}
    row.update(dict.fromkeys(("n_particles", "steps", "particle_steps", "run_wall_s", "psteps_per_s"), math.nan))
    row.update(peak_mem_mib="n/a", devices="")
    row.update(dict.fromkeys(METRICS[spec.metric], math.nan))
    if record["status"] == "ok":
        run_dir = spec.out / point.name
        row.update(run_costs(run_dir, record["peak_rss_mib"]))
        try:
            row.update(measure(spec.metric, run_dir))
        except (ValueError, KeyError, OSError) as exc:
            row["message"] = f"metric: {exc}"
            log.warning("%s: no metric: %s", point.name, exc)
    return row


def _cell(value):
    """An axis value as a CSV cell: scalars as they are, lists as TOML text."""
    return value if isinstance(value, (str, int, float)) else _value(value)


def run_costs(run_dir: Path, peak_rss_mib: float) -> dict:
    """Particle count, steps, particle-steps, solver wall time [s] and rate [1/s] from run.h5 /meta."""
    import h5py

    with h5py.File(run_dir / "run.h5", "r") as f:
        meta = dict(f["meta"].attrs)
    devices = meta.get("devices", b"")
    devices = devices.decode() if isinstance(devices, bytes) else str(devices)
    wall, psteps = float(meta["wall_time_s"]), float(meta["particle_steps"])
    on_cpu = all(d.strip().startswith("cpu") for d in devices.split(","))
    return {"n_particles": int(meta["n_particles"]), "steps": int(meta.get("steps", -1)),
            "particle_steps": psteps, "run_wall_s": wall, "psteps_per_s": psteps / max(wall, 1e-12),
            "peak_mem_mib": peak_rss_mib if on_cpu else "n/a", "devices": devices}


def measure(metric: str, run_dir: Path) -> dict:
    """The metric columns of one finished run."""
    return still_water_metrics(run_dir) if metric == "still_water" else solitary_metrics(run_dir)


def solitary_metrics(run_dir: Path) -> dict:
    """sigma_II, rms vs c1 (dimensionless), speed count and mean A/H of a solitary-wave run."""
    from .analysis.report import load_run, measure_run, summarize

    run = load_run(run_dir)
    s = summarize(run, measure_run(run))
    nan = [k for k in ("sigma_II", "rms_c1") if s[k] is None]
    if nan:
        log.warning("%s: %s", run_dir.name, s["message"] or "no sigma_II")
    out = {k: math.nan if s[k] is None else float(s[k]) for k in ("sigma_II", "rms_c1", "mean_A_over_H")}
    return {**out, "n_speeds": int(s["n_speeds"])}


def read_snapshots(run_dir: Path) -> tuple[np.ndarray, list[dict]]:
    """Times [s] and fields (sorted by gid) of every snapshot in ``run.h5``, one per step."""
    import h5py

    with h5py.File(run_dir / "run.h5", "r") as f:
        steps = f["snapshots/steps"][()]
        times = f["snapshots/times"][()]
        last = {int(s): i for i, s in enumerate(steps)}  # a step written twice: keep the last
        order = sorted(last.values(), key=lambda i: times[i])
        snaps = [_snapshot(f[f"snapshots/{int(steps[i]):08d}"]) for i in order]
    return np.asarray(times[order], dtype=float), snaps


def _snapshot(group) -> dict:
    gid = group["gid"][()]
    order = np.argsort(gid)
    fields = ("position", "velocity", "density", "pressure")
    return {"gid": gid[order], **{k: group[k][()][order].astype(np.float64) for k in fields}}


def still_water_metrics(run_dir: Path) -> dict:
    """Pressure error, spurious speed and drifts of a still-water run (module docstring)."""
    from .geometry import filled_levels

    cfg = load_case(run_dir / "config.toml")
    levels = filled_levels(cfg)
    if max(levels) - min(levels) > 1e-12:
        raise ValueError(f"the still-water metric needs one still-water level, the case has {levels}")
    times, snaps = read_snapshots(run_dir)
    if times[0] != 0.0:
        raise ValueError("the first snapshot is not at t = 0 (was the run restarted from a checkpoint?)")
    late = [s for t, s in zip(times, snaps) if t >= 0.5 * times[-1] and t > 0]
    if len(late) < 2:
        raise ValueError(f"{len(late)} snapshot(s) in the second half: lower output.interval")
    p_max, p_rms = pressure_error(cfg, levels[0], late)
    vmax = max(float(np.max(np.linalg.norm(s["velocity"], axis=1))) for s in late)
    out = {"p_err_max": p_max, "p_err_rms": p_rms,
           "vmax_over_c0": vmax / math.sqrt(cfg.physics.gravity * cfg.physics.depth)}
    out.update(drifts(cfg, snaps[0], snaps[-1]))
    return out


def pressure_error(cfg, level: float, snaps: list[dict]) -> tuple[float, float]:
    """Max and RMS relative error of the time-mean pressure against rho0 g (level - z), interior only."""
    gids = snaps[0]["gid"]
    if any(s["gid"].shape != gids.shape or np.any(s["gid"] != gids) for s in snaps):
        raise ValueError("the particles differ between snapshots (particles lost?)")
    p = np.mean([s["pressure"] for s in snaps], axis=0)
    x = np.mean([s["position"] for s in snaps], axis=0)
    delta, g, rho0 = cfg.resolution.delta, cfg.physics.gravity, cfg.physics.rho0
    inner = ((x[:, 2] > delta) & (x[:, 2] < level - delta)
             & (x[:, 0] > delta) & (x[:, 0] < cfg.domain.length - delta))
    if not np.any(inner):
        raise ValueError(f"no particle more than delta = {delta} m from the walls and the surface")
    ref = rho0 * g * (level - x[inner, 2])
    rel = np.abs(p[inner] - ref) / ref
    return float(np.max(rel)), float(np.sqrt(np.mean(rel**2)))


def drifts(cfg, first: dict, last: dict) -> dict:
    """Relative change of KE + PE, of the mass and of the mean density from ``first`` (t = 0) to ``last``."""
    mass0 = first["density"] * cfg.cell_volume  # geometry.build_particles: m = (rho0 + drho) dx^dim
    where = np.searchsorted(first["gid"], last["gid"])
    if np.any(where >= first["gid"].size) or np.any(first["gid"][np.minimum(where, first["gid"].size - 1)]
                                                    != last["gid"]):
        raise ValueError("a particle at the end was not there at t = 0")
    mass1 = mass0[where]
    g = cfg.physics.gravity
    e0 = float(np.sum(mass0 * g * first["position"][:, 2] + 0.5 * mass0 * np.sum(first["velocity"]**2, axis=1)))
    e1 = float(np.sum(mass1 * g * last["position"][:, 2] + 0.5 * mass1 * np.sum(last["velocity"]**2, axis=1)))
    rho0, rho1 = float(np.mean(first["density"])), float(np.mean(last["density"]))
    return {"energy_drift": (e1 - e0) / e0, "mass_drift": (mass1.sum() - mass0.sum()) / mass0.sum(),
            "density_drift": (rho1 - rho0) / rho0}


# --------------------------------------------------------------------------- outputs


def pareto_front(costs, errors) -> list[int]:
    """Indices of the points that no other point dominates (lower is better in both)."""
    pts = list(zip(costs, errors))
    return [i for i, (c, e) in enumerate(pts)
            if not any(c2 <= c and e2 <= e and (c2 < c or e2 < e) for c2, e2 in pts)]


def _pareto_inputs(spec: StudySpec, rows: list[dict]) -> list[tuple[int, float, float]]:
    """(row index, cost, |error|) of the rows that can be placed on log axes."""
    out = []
    for i, row in enumerate(rows):
        cost, err = row[COST_COLUMNS[spec.cost]], abs(row[spec.error])
        if row["status"] == "ok" and np.isfinite(cost) and np.isfinite(err) and cost > 0 and err > 0:
            out.append((i, float(cost), float(err)))
    return out


def write_outputs(spec: StudySpec, rows: list[dict]) -> dict:
    """Mark the Pareto front, write study.csv, study.md and pareto.png; return rows, table, front."""
    placed = _pareto_inputs(spec, rows)
    front = [placed[j][0] for j in pareto_front([c for _, c, _ in placed], [e for _, _, e in placed])]
    for i, row in enumerate(rows):
        row["pareto"] = i in front
    write_csv(spec.out / "study.csv", rows)
    table = markdown_table(spec, rows)
    (spec.out / "study.md").write_text(study_markdown(spec, rows, table))
    plot_pareto(spec, rows, placed, front, spec.out / "pareto.png")
    log.info("wrote %s, %s and %s", spec.out / "study.csv", spec.out / "study.md", spec.out / "pareto.png")
    return {"rows": rows, "table": table, "front": [rows[i]["point"] for i in front]}


def write_csv(path: Path, rows: list[dict]) -> None:
    """One row per point; floats written exactly (repr), NaN as ``nan``."""
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _short_names(keys: list[str]) -> dict:
    """Axis key -> column title: its last part unless two axes share it."""
    last = [k.rsplit(".", 1)[-1] for k in keys]
    return {k: (s if last.count(s) == 1 else k) for k, s in zip(keys, last)}


def _fmt(value, spec: str = ".3g") -> str:
    if isinstance(value, str):
        return value or "-"
    return "-" if value is None or not np.isfinite(value) else format(value, spec)


def markdown_table(spec: StudySpec, rows: list[dict]) -> str:
    """The study as a Markdown table, one row per point; * marks the Pareto front."""
    names = _short_names(list(spec.axes))
    metrics = METRICS[spec.metric]
    head = (["point"] + list(names.values()) + ["status", "particles", "particle-steps", "run wall [s]",
                                                 "p-steps/s", "peak mem [MiB]"] + list(metrics) + ["Pareto"])
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for r in rows:
        cells = ([str(r["point"])] + [str(r[k]) for k in names] + [r["status"], _fmt(r["n_particles"], ".0f"),
                 _fmt(r["particle_steps"]), _fmt(r["run_wall_s"], ".3g"), _fmt(r["psteps_per_s"]),
                 _fmt(r["peak_mem_mib"], ".0f")] + [_fmt(r[m], ".3e") for m in metrics]
                 + ["*" if r["pareto"] else ""])
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def study_markdown(spec: StudySpec, rows: list[dict], table: str) -> str:
    """study.md: what was varied, the table, failure messages and the Pareto plot."""
    lines = [f"# Study {spec.name}", "",
             f"Case `{spec.case}`, {spec.ranks} rank(s), device {spec.device}, mode {spec.mode}, "
             f"metric {spec.metric}; Pareto front (*) of |{spec.error}| against {COST_COLUMNS[spec.cost]}.",
             "Common overrides: " + (", ".join(f"`{s}`" for s in spec.common) or "none") + ".", "", table, ""]
    lines += [f"- point {r['point']}: {r['message']}" for r in rows if r["message"]]
    lines += ["", "![Pareto front](pareto.png)", ""]
    return "\n".join(lines)


def _label(spec: StudySpec, row: dict) -> str:
    varied = [k for k, v in spec.axes.items() if len(v) > 1]
    return f"{row['point']}: " + ", ".join(str(row[k]) for k in varied)


def plot_pareto(spec: StudySpec, rows: list[dict], placed, front: list[int], path: Path) -> None:
    """Error against cost on log axes; the front joined, marked and labelled with its settings
    (the other points with their number)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.5, 4.5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    xy = {i: (c, e) for i, c, e in placed}
    if xy:
        ax.plot([c for c, _ in xy.values()], [e for _, e in xy.values()], "o", color="0.6", label="points")
        line = sorted((xy[i] for i in front))
        ax.plot(*zip(*line), "s-", color="C3", label="Pareto front")
        for i in xy:
            on = i in front
            ax.annotate(_label(spec, rows[i]) if on else str(rows[i]["point"]), xy[i], textcoords="offset points",
                        xytext=(5, 4), fontsize=7, color="k" if on else "0.5")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no finished point with a finite error", ha="center", transform=ax.transAxes)
    unit = " [s]" if spec.cost == "wall_time" else ""
    ax.set(xlabel=f"{COST_COLUMNS[spec.cost]}{unit}", ylabel=f"|{spec.error}|", title=f"study {spec.name}")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
