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
    timeout_s = 0                        # SIGTERM a run after this wall time [s] (soft, below); 0: none
    stretch = [9.0, 4.0]                 # solitary metric: speeds from FAR to NEAR m before x = L
                                         # (absent: the paper's 9 4, or 0.9 L 0.4 L where L < 10 m)

    [axes]                               # case key -> list of values (TOML values)
    "physics.density_diffusion" = ["renormalized", "molteni", "off"]
    "numerics.precision" = ["float32", "float64"]

    [set]                                # overrides common to every run
    "time.end" = 0.3

Keys may be quoted (``"time.end" = 0.3``) or nested tables (``[set.time]``).
``name`` (default: the spec file's stem) is one folder name, as ``case.name``
is: the default ``out`` is ``studies/NAME``. ``error`` is a column where a
smaller magnitude is better (``spec.ERRORS``: not ``n_speeds`` or
``mean_A_over_H``), since the Pareto front minimises ``|error|``;
``stretch`` belongs to the solitary metric alone.
The spec is checked like a case file before anything runs or is written: an
unknown key or a bad value is a :class:`ConfigError` naming it (exit status
2), and every point's case is loaded with its overrides, so an axis key that
is not a case key, or a value out of its range, stops the study at once;
so does a point the metric cannot measure that its case already shows (still
water: two still-water levels, no gravity, or no particle in the interior).

Each point K runs ``distsph run CASE --set ... --out OUT/point_K`` in a child
process. ``OUT/point_K.json`` records the child (settings, exit status,
message, wall time [s], peak RSS [MiB]) and ``OUT/point_K.log`` its output. A
point whose record says it finished is not run again (a study resumes where
it stopped); a record made with other settings stops the study (exit 2). A
point stopped before it wrote its record (SIGTERM or SIGHUP to the study ends
the running point, which checkpoints, and waits for it) is continued from its
last checkpoint by the next study, with ``distsph run --restart``, if its
run's ``config.toml`` holds the point's settings.
Failed points (non-zero exit; 3 = a fault of the run: a particle non-finite or through a wall, or
the step collapsed; or exit 0 before ``time.end``, by ``time.max_steps``) are recorded, not run
again unless ``retry_failed``, and never abort the study. A run stopped by its ``time.wall_limit``
with a checkpoint gets no record, as a signalled one: the next study continues it.

``timeout_s`` is soft: the study sends SIGTERM to the point's process group,
which a run still setting up obeys at once (exit 143, no checkpoint), but a
run whose loop has begun obeys only at the end of its step in progress (every
rank agreeing within 10 steps), and then checkpoints; the first step compiles
the kernels on a cold cache, so a point outlives its limit by that (6 s on one
CPU rank ended at 22.9 s: docs/tradeoffs.md). It is recorded "timed out";
``--retry-failed`` continues it from that checkpoint. The study does not SIGKILL
it, which could cut the checkpoint short.

Outputs: ``OUT/study.csv``, ``OUT/study.md`` (the Markdown table),
``OUT/pareto.png`` (error against cost, log axes, Pareto front marked and
labelled with each varied axis' key and value; an error of exactly 0 drawn at
the error axis' floor, marked and named in the legend; every error 0: a linear
error axis) and a copy of the spec, ``OUT/spec.toml`` (its ``case`` made absolute). Metrics are measured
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
  compressible fluid is not included), m = density(t = 0) dx^d per particle (dx^3, or dx^2 in 2D),
  which is exactly the mass ``geometry.build_particles`` gives (snapshots do
  not store mass).
- ``mass_drift``: (M(t_end) - M(0)) / M(0) with the same m per gid: masses are
  constant in this scheme, so it is non-zero only if particles go missing
  from the snapshots (a lost particle fails the run with exit 3 first).
- ``density_drift``: relative change of the mean density from t = 0 to
  t_end (the compression of the column, which the mass cannot show).

Solitary metrics (``metric = "solitary"``): ``sigma_II`` (RMS deviation from
the second-order speed c2), ``rms_c1``, ``n_speeds``, ``n_speeds_fast`` (speeds above 1.5 c0: a crest
track that jumped, kept in sigma_II and named in the row's message with the analysis' other notes) and
``mean_A_over_H`` from ``analysis.report``'s ``load_run``, ``measure_run`` and ``summarize``
(the functions behind ``analyze_runs``, without its figures), the speeds
measured in ``stretch`` = [FAR, NEAR] metres from the right-hand end (by
default the paper's [9, 4], or its proportions of a tank shorter than 10 m,
as ``distsph analyze`` measures; a 20 m channel's waves form before
[14, 9]): a stretch given that reaches past a point's tank stops the study
before anything runs.

Cost columns: ``particle_steps`` and ``run_wall_s`` (the solver's wall time
[s] after each session's first step, so without the set-up and the kernels'
compilation on a cold cache: ``driver.RunStats``) from ``run.h5`` /meta,
``psteps_per_s`` their ratio, ``wall_s`` the
child's whole wall time [s] (start-up and kernel compilation included; of a point continued after a stop,
its last session's: ``run_wall_s`` counts them all),
``peak_rss_mib`` the child's peak resident set size [MiB] (VmHWM, see :func:`launch`; likewise the last session's)
(the largest single process: with several ranks, one rank, not their sum)
and ``peak_mem_mib`` the same on CPU runs, ``n/a`` when a run used a GPU
(device memory is not measured).

Modules: ``spec`` (the spec and its points), ``launch`` (one child process),
``metrics`` (cost and accuracy columns from a run directory), ``report`` (the
Pareto front and the written outputs); this module runs the points.
"""

from __future__ import annotations

import json
import logging
import math
import re
import sys
from pathlib import Path

from ..config import ConfigError, load_case
from ..io.layout import run_meta
from ..schema import toml_value
from .launch import Launch, Stopped, child_env, launch
from .metrics import measure, read_snapshots, run_costs
from .report import markdown_table, pareto_front, write_outputs
from .spec import (METRICS, Point, StudySpec, _flatten, _settings_text, check_device, load_spec, make_points,
                   mpiexec)

__all__ = ["METRICS", "Launch", "Point", "StudySpec", "child_env", "launch", "load_spec", "make_points",
           "markdown_table", "measure", "mpiexec", "pareto_front", "read_snapshots", "run_costs", "run_study",
           "write_outputs"]

log = logging.getLogger(__name__)


def run_command(spec: StudySpec, point: Point, run_dir: Path, resume: bool = False) -> list[str]:
    """The ``distsph run`` command line of one point (under mpiexec when ranks > 1).

    ``resume``: continue ``run_dir`` from its latest checkpoint (``--restart``)
    instead of starting it afresh (``--out ... --overwrite``).
    """
    where = ["--restart", str(run_dir)] if resume else [str(spec.case), "--out", str(run_dir), "--overwrite"]
    cmd = [sys.executable, "-m", "distsph.cli", "run", *where, "--device", spec.device]  # a restart: its config
    for item in spec.overrides(point):
        cmd += ["--set", item]
    if spec.ranks > 1:
        cmd = [str(mpiexec()), "-n", str(spec.ranks)] + cmd
    return cmd


def _record_key(spec: StudySpec, point: Point) -> dict:
    return {"case": str(spec.case), "settings": spec.overrides(point), "ranks": spec.ranks, "device": spec.device}


def previous_record(spec: StudySpec, point: Point) -> dict | None:
    """The record of an earlier run of this point, or None; ConfigError if it was another point: other
    spec settings, or a case file edited since (the run's config.toml against the case loaded today)."""
    path = spec.out / f"{point.name}.json"
    if not path.is_file():
        return None
    record = json.loads(path.read_text())
    key = _record_key(spec, point)
    changed = [f"{k} {record.get(k)!r} -> {v!r}" for k, v in key.items() if record.get(k) != v]
    if not changed and (spec.out / point.name / "config.toml").is_file():
        changed = _case_changes(spec, point)
    if changed:
        raise ConfigError(f"{path} was made with other settings ({'; '.join(changed)}): use another study "
                          f"folder (--out) or delete {spec.out / point.name}*")
    return record


def _case_changes(spec: StudySpec, point: Point) -> list[str]:
    """The case values in which the point's run (its config.toml) differs from its case loaded now: a case file
    edited since the study ran it ("domain.length 0.4 -> 0.6 (the case file changed since the run)")."""
    try:
        ran = _flatten(_settings_of(load_case(spec.out / point.name / "config.toml")))
    except ConfigError as exc:
        return [f"its run's config.toml no longer loads: {exc}"]
    now = _flatten(_settings_of(load_case(spec.case, spec.overrides(point))))
    return [f"{k} {ran.get(k)!r} -> {now.get(k)!r} (the case file changed since the run)"
            for k in sorted(set(ran) | set(now)) if ran.get(k) != now.get(k)][:3]


def resumable(spec: StudySpec, point: Point, run_dir: Path) -> bool:  # run_dir: OUT/point_K
    """True if ``run_dir`` holds a complete checkpoint of a run made with this point's settings.

    That is a point whose run was stopped before it wrote a record (a study
    ended by SIGTERM or a machine's time limit): the next study continues it
    instead of starting it again. Its record's ``wall_s`` is then the last
    session's; the table's run wall time (run.h5 /meta) counts all sessions.
    """
    from ..io.checkpoint import latest_checkpoint

    # the files only: run_point's checkpoint_damage has opened the pieces once already
    if not (run_dir / "config.toml").is_file() or latest_checkpoint(run_dir, warn=False, deep=False) is None:
        return False
    return not _case_changes(spec, point)


def checkpoint_damage(run_dir: Path) -> str | None:
    """Why a stopped point's newest checkpoint cannot be continued (a piece cut short, missing or of another
    step: what ``distsph run --restart`` refuses with), or None. Such a point is not run and gets no record:
    once the damaged folder is moved aside, the next study continues it from the older intact one."""
    from ..io.checkpoint import checkpoint_search
    from ..restart import damaged_text

    intact, damaged = checkpoint_search(run_dir)
    return damaged_text(run_dir, intact, damaged) if damaged else None


def _settings_of(cfg) -> dict:
    """A case's values less ``numerics.device`` (``--device`` sets it; a checkpoint continues on any device)."""
    tree = cfg.as_dict()
    tree["numerics"] = {k: v for k, v in tree["numerics"].items() if k != "device"}
    return tree


def run_point(spec: StudySpec, point: Point, may_resume: bool = True) -> dict:
    """Run one point into ``OUT/point_K``; write and return its record.

    ``may_resume`` (the point has no record): a stopped run of it is continued (:func:`resumable`).
    """
    run_dir = spec.out / point.name
    if may_resume and (damage := checkpoint_damage(run_dir)):
        log.error("%s: %s; not run, no record written: the next distsph study continues it", point.name, damage)
        return {"status": "stopped", "exit_code": -1, "wall_s": math.nan, "peak_rss_mib": math.nan,
                "message": f"not continued: {damage}"}
    resume = may_resume and resumable(spec, point, run_dir)
    log.info("%s: %s %s", point.name, "continuing" if resume else "running", _settings_text(point))
    cmd = run_command(spec, point, run_dir, resume=resume)
    try:
        done = launch(cmd, spec.out / f"{point.name}.log", spec.timeout_s, child_env(), append=resume)
    except (Stopped, KeyboardInterrupt) as stop:
        how = f"a signal (exit {stop.code})" if isinstance(stop, Stopped) else "Ctrl-C"
        log.error("%s: the study was stopped by %s; the run was ended and waited for, no record written: the "
                  "next `distsph study` continues it from its last checkpoint", point.name, how)
        raise
    short = _unfinished(run_dir) if done.exit_code == 0 else None
    if short and _wall_limited(run_dir) and resumable(spec, point, run_dir):
        log.warning("%s: %s by its time.wall_limit: no record written, the next distsph study continues it from "
                    "its last checkpoint", point.name, short.split(" (time.max_steps")[0])
        return {"status": "stopped", "exit_code": 0, "wall_s": done.wall_s, "peak_rss_mib": math.nan,
                "message": "stopped by time.wall_limit with a checkpoint: the next distsph study continues it"}
    ok = done.exit_code == 0 and short is None
    record = {**_record_key(spec, point), "index": point.index, "values": point.values,
              "status": "ok" if ok else "failed", "exit_code": done.exit_code,
              "message": "" if ok else _failure_message(done, spec.out / f"{point.name}.log", short),
              "wall_s": done.wall_s, "peak_rss_mib": done.maxrss_kib / 1024.0}
    (spec.out / f"{point.name}.json").write_text(json.dumps(record, indent=2))
    log.info("%s: %s in %.1f s%s", point.name, record["status"], done.wall_s,
             f" ({record['message']})" if record["message"] else "")
    return record


def _unfinished(run_dir: Path) -> str | None:
    """Why a run that exited 0 did not finish, or None: run.h5 lacks the /meta wall time the driver writes
    at the end, or its /meta ``time_s`` (the time reached) stands before ``time_end_s``: a run stopped by
    time.max_steps or time.wall_limit, whose metrics would be a shorter run's (runs before 2026-12-25 wrote
    neither time: they count as finished)."""
    meta = run_meta(run_dir)
    if "wall_time_s" not in meta:
        return "run.h5 has no final /meta wall_time_s"
    reached, end = meta.get("time_s"), meta.get("time_end_s")
    if reached is not None and end is not None and reached < end * (1 - 1e-12):
        return (f"it stopped at t = {reached:.6g} s, before time.end = {end:g} s (time.max_steps or "
                "time.wall_limit): its metrics would be a shorter run's")
    return None


def _wall_limited(run_dir: Path) -> bool:
    """Whether a run that stopped before time.end was stopped by its time.wall_limit (time.max_steps, which
    counts from t = 0, was not reached): a stop the next session continues, not a failure."""
    try:  # a run without its config.toml is not one to continue
        cfg = load_case(run_dir / "config.toml")
    except ConfigError:
        return False
    steps = int(run_meta(run_dir).get("steps", 0))
    return cfg.time.wall_limit > 0 and not (cfg.time.max_steps > 0 and steps >= cfg.time.max_steps)


def _failure_message(done: Launch, log_path: Path, short: str | None = None) -> str:
    """One line: the exit status and the child's most telling output line (``short``: why a run that exited
    0 did not finish, :func:`_unfinished`)."""
    if done.timed_out:
        return "timed out"
    lines = [ln.strip() for ln in log_path.read_text(errors="replace").splitlines() if ln.strip()]
    tell = [ln for ln in lines if "stopping:" in ln or re.match(r"(\[\d+\] )?distsph:", ln) or "Error" in ln
            or "stopped before time.end" in ln]
    what = {3: "exit 3, a fault of the run", 2: "exit 2, bad case or run directory"}.get(
        done.exit_code, f"exit {done.exit_code}")  # exit 3: a particle lost or the step collapsed (README)
    if done.exit_code == 0:
        what = f"exit 0 but {short}"
    last = (tell or lines or ["no output"])[-1]
    return f"{what}: {last}"  # whole: the point's log line is study.md's bullet and its JSON's message


def run_study(spec: StudySpec, retry_failed: bool = False, report_only: bool = False) -> dict:
    """Run (or resume) every point, measure it, write the CSV, Markdown and Pareto plot.

    ``report_only``: run nothing, tabulate the points that have a record and
    list the others as "not run" (a study cut short by a machine's time limit), or as "stopped", a point
    stopped with a checkpoint, saying that the next study continues it; an
    ``out`` folder that is not there is a ConfigError (a mistyped ``--out``).
    Returns {"rows": [...], "table": Markdown table, "front": [point indices]}.
    """
    if report_only and not spec.out.is_dir():
        from ..schema import ConfigError

        raise ConfigError(f"study --report-only: no study in {spec.out} (no such folder; give the --out the "
                          "study ran with)")
    if not report_only:
        check_device(spec)
    records = [previous_record(spec, p) for p in spec.points]  # all checked before anything runs
    spec.out.mkdir(parents=True, exist_ok=True)
    copy_spec(spec)
    rows = []
    for point, record in zip(spec.points, records):
        if record is not None and (record["status"] == "ok" or not retry_failed or report_only):
            log.info("%s: %s earlier, not run again", point.name, "finished" if record["status"] == "ok" else "failed")
        elif report_only:
            stopped = resumable(spec, point, spec.out / point.name)
            record = {"status": "stopped" if stopped else "not run", "exit_code": -1, "wall_s": math.nan,
                      "peak_rss_mib": math.nan,
                      "message": ("stopped with a checkpoint: the next distsph study continues it" if stopped
                                  else "not run")}
        else:
            record = run_point(spec, point, may_resume=_may_continue(record))
        rows.append(point_row(spec, point, record))
    return write_outputs(spec, rows)


def copy_spec(spec: StudySpec) -> None:
    """``OUT/spec.toml``: the spec as given, its ``case`` line made absolute (the copy sits in another folder,
    and a relative case would resolve against OUT); nothing when the spec given is that copy."""
    target = spec.out / "spec.toml"
    if target.exists() and target.resolve() == spec.path.resolve():
        return
    text, case = spec.path.read_text(), toml_value(str(spec.case))
    head, sep, tables = text.partition("\n[")  # the top-level keys come before the first table
    moved, n = re.subn(r"^(\s*case\s*=\s*)(\"[^\"\n]*\"|'[^'\n]*')", lambda m: m.group(1) + case, head,
                       count=1, flags=re.M)
    text = (moved if n else head) + sep + tables
    if target.exists() and target.read_text() != text:  # another spec on this OUT (a --report-only stretch)
        log.warning("%s: replaced by %s (each point's settings stay in its config.toml)", target, spec.path)
    target.write_text(text)


def _may_continue(record: dict | None) -> bool:
    """Whether a point run again may continue its run's last checkpoint (:func:`resumable` then decides): one
    without a record (stopped by a signal or its wall limit) or a retried one that timed out, whose SIGTERM
    checkpointed it; a run that failed otherwise starts again from t = 0."""
    return record is None or record.get("message") == "timed out"


def point_row(spec: StudySpec, point: Point, record: dict) -> dict:
    """One CSV row: settings, status, costs and metrics (NaN where there are none)."""
    row = {"point": point.index, **{k: _cell(v) for k, v in point.values.items()},
           "status": record["status"], "exit_code": record["exit_code"], "message": record["message"],
           "wall_s": record["wall_s"], "peak_rss_mib": record["peak_rss_mib"]}
    row.update(dict.fromkeys(("n_particles", "steps", "particle_steps", "run_wall_s", "psteps_per_s"), math.nan))
    row.update(peak_mem_mib=math.nan, devices="")  # "n/a" (a GPU's, not measured) only for a run that ran on one
    row.update(dict.fromkeys(METRICS[spec.metric], math.nan))
    if record["status"] == "ok":
        run_dir = spec.out / point.name
        try:  # a finished point whose run.h5 was moved or removed since: a message, not a traceback
            row.update(run_costs(run_dir, record["peak_rss_mib"]))
            row.update(measure(spec.metric, run_dir, spec.stretch))
        except (ValueError, KeyError, OSError) as exc:
            row["message"] = f"metric: {exc}"
            log.warning("%s: no metric: %s", point.name, exc)
    return row


def _cell(value):
    """An axis value as a CSV cell: scalars as they are, lists as TOML text."""
    return value if isinstance(value, (str, int, float)) else toml_value(value)
