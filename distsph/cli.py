"""Command line: ``distsph run | info | analyze | render | reference | study``.

Exit status: 0 done (or stopped at time.max_steps / time.wall_limit, with a
checkpoint); 1 an error on one rank of several (its traceback logged, then
MPI_Abort ends every rank instead of leaving them waiting), or an unexpected
error of a one-rank run; 2 bad case file, bad option (a CUDA device asked
for where some rank sees none: every rank agrees) or unusable run directory
(nothing written); 3 the run stopped because a particle was lost (the last
checkpoint is kept); 4 stopped by SIGTERM or SIGINT, checkpointed (continue
with --restart); 130 interrupted (Ctrl-C) outside a run's loop: a run still
starting (before its loop takes the signal: nothing to continue from), a study
(its running point ended by SIGTERM, checkpointed if stepping; the next study
goes on), or another command; 143 a run ended by SIGTERM while starting (one
line, as for Ctrl-C).
"""

import argparse
import logging
import math
import os
import signal
import sys
from pathlib import Path

from .config import ConfigError, load_case

log = logging.getLogger("distsph.cli")

DEFAULT_CASE = Path(__file__).resolve().parent.parent / "cases" / "default.toml"


def main(argv=None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as exc:  # found alike on every rank (the case, the options): said once
        from .decomp.distributor import launcher_rank

        if launcher_rank() == 0:
            print(f"distsph: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # distsph info CASE | head: the reader left, as a pipe's writer exits on SIGPIPE
        if args.command != "info":  # only info just prints (a run's or a study's pipe is an error of its own)
            raise
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at the interpreter's exit
        return 141
    except KeyboardInterrupt as exc:  # the run's loop turns SIGINT into a checkpoint (status 4); this is before it
        from .decomp.distributor import abort_if_parallel, launcher_rank

        what, code = ("SIGTERM", 143) if isinstance(exc, Terminated) else ("Ctrl-C", 130)
        detail = _interrupted_run(args) if args.command == "run" else _INTERRUPTED.get(args.command, "")
        if launcher_rank() == 0:
            print(f"distsph {args.command}: interrupted ({what}){detail}", file=sys.stderr)
        abort_if_parallel(code, start=True)  # a rank in a collective, or still in MPI_Init, would not hear of it
        return code


class Terminated(KeyboardInterrupt):
    """SIGTERM while a run starts (a batch system's limit before its loop takes the signal): said as Ctrl-C is."""


def _terminated(signum, frame):
    raise Terminated()


def _interrupted_run(args) -> str:
    if args.restart:
        return " while starting, before its first step: its checkpoints are as they were; run the same command again"
    return (" while starting, before its first step: no checkpoint to continue from; start it again "
            "(with --overwrite if its run directory was made)")


_INTERRUPTED = {
    "study": ("; finished points are kept and the running point was ended (checkpointed if it was stepping): "
              "the same distsph study SPEC (and --out) goes on from them"),
    "analyze": "; figures and report may be partly written: analyze again",
    "reference": ("; nothing is written before the solve ends: run the same command again (a folder cut "
                  "while run.h5 was written needs --overwrite)"),
    "info": "; nothing was written",
    "render": "; render again",
}


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="distsph", description="Distributed delta-SPH for free-surface waves")
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a case (under mpiexec -n N for N slabs)")
    run.add_argument("case", nargs="?", help="case TOML (default: the built-in default case)")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a case key")
    run.add_argument("--out", type=Path, help="run directory (default runs/<case name>)")
    run.add_argument("--device", choices=("auto", "cpu", "cuda"), help="override numerics.device")
    run.add_argument("--overwrite", action="store_true", help="replace an existing run directory")
    run.add_argument("--restart", type=Path, metavar="RUN_DIR", help="continue RUN_DIR from its latest checkpoint")
    run.set_defaults(func=cmd_run)
    info = sub.add_parser("info", help="particle count, memory, time step and cost of a case")
    info.add_argument("case")
    info.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    info.set_defaults(func=cmd_info)
    ana = sub.add_parser("analyze", help="wave speed, sigma_II, KdV shape: figures and report")
    ana.add_argument("run_dirs", nargs="+", type=Path, metavar="RUN_DIR",
                     help="run directories; a summary_NAME.json of an earlier analysis joins Fig. 4, Fig. 5 "
                          "and the report's table, re-measured from the crest track it keeps")
    ana.add_argument("--out", type=Path, help="folder for figures and report")
    ana.add_argument("--resample", choices=("filter", "fine"), default="filter",
                     help="speeds on the uniform grid of 20 t_s (filter: the paper's, about seven a run) "
                          "or at every smoothed sample (fine)")
    ana.add_argument("--peak", choices=("crest", "parabola", "cellmax", "none"), default="crest",
                     help="sub-cell peak estimate (none: the paper's highest cell centre)")
    ana.add_argument("--follow", type=float, default=None, metavar="M",
                     help="search the peak within M metres of the previous one (0: global maximum, the paper's; "
                          "default: 0.25 m, or 7.5 m/s times the sample interval where that is more)")
    ana.add_argument("--stretch", type=float, nargs=2, metavar=("FAR", "NEAR"),
                     help="measure speeds from FAR to NEAR metres from the right-hand end (default: the paper's 9 4, "
                     "or its proportions 0.9 L and 0.4 L in a tank shorter than the paper's 10 m channel)")
    ana.add_argument("--t-fit", type=float, default=None, metavar="S",
                     help="time of the KdV shape fit (Fig. 7) [s] (default: the paper's 6.6, or 6.6 L/10 in a tank "
                     "shorter than its 10 m channel, as the stretch is scaled)")
    ana.set_defaults(func=cmd_analyze)
    ref = sub.add_parser("reference", help="the Serre-Green-Naghdi dam break of a case, as a run directory")
    ref.add_argument("case")
    ref.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ref.add_argument("--out", type=Path, required=True, help="run directory to write (run.h5, config.toml)")
    ref.add_argument("--cell", type=float, default=0.005, metavar="M", help="SGN cell width [m] (default 0.005)")
    ref.add_argument("--lattice", action="store_true",
                     help="start from the levels and x ranges the case's SPH lattice fills (distsph info), not the nominal ones")
    ref.add_argument("--overwrite", action="store_true", help="replace an existing run directory")
    ref.set_defaults(func=cmd_reference)
    ren = sub.add_parser("render", help="PNG of a snapshot coloured by speed")
    ren.add_argument("run_dir", type=Path)
    ren.add_argument("--time", type=float, help="simulated time [s] (default: last snapshot)")
    ren.add_argument("--out", help="PNG file (.png added where it does not end so) or a folder (an existing "
                     "one, or a path ending with /) for render_t<time>.png (default: in RUN_DIR)")
    ren.set_defaults(func=cmd_render)
    stu = sub.add_parser("study", help="speed-against-accuracy sweep: runs, CSV, Markdown table, Pareto plot")
    stu.add_argument("spec", type=Path, help="study spec TOML (distsph/study/__init__.py describes it)")
    stu.add_argument("--out", type=Path, help="study folder (default: the spec's out)")
    stu.add_argument("--retry-failed", action="store_true", help="run points that failed before again")
    stu.add_argument("--report-only", action="store_true",
                     help="run nothing: tabulate the points already run, the others as not run")
    stu.set_defaults(func=cmd_study)
    return p


def _overrides(args) -> list[str]:
    overrides = list(args.set)
    if getattr(args, "device", None):
        overrides.append(f'numerics.device="{args.device}"')
    return overrides


def _load(args):
    return load_case(args.case or str(DEFAULT_CASE), _overrides(args))


def cmd_run(args) -> int:
    """``distsph run``; SIGTERM before the run's loop takes signals is :class:`Terminated` (exit 143)."""
    import threading

    if threading.current_thread() is not threading.main_thread():  # signal handlers: the main thread only
        return _run(args)
    previous = signal.signal(signal.SIGTERM, _terminated)
    try:  # the loop installs its own handlers, then restores what it found: the caller's, not _terminated
        return _run(args, looping=lambda: signal.signal(signal.SIGTERM, previous))
    finally:
        signal.signal(signal.SIGTERM, previous)


def _case_of(args):
    """(the validated case, what to say and return 0 instead of running, what the restart says once it has
    read its checkpoint); before MPI starts or anything is written. A restart: RUN_DIR's case
    (restart.restart_config) checked against its newest checkpoint."""
    if not args.restart:
        return _load(args), None, None
    if args.case or args.out or args.overwrite:
        raise ConfigError(f"--restart {args.restart} continues that run with its own config.toml: give no "
                          "CASE, --out or --overwrite (what a restart may change goes in --set)")
    from .restart import check_restart, restart_config

    cfg, note = restart_config(args.restart, _overrides(args))
    return cfg, check_restart(cfg, args.restart), note  # the checkpoint's case, a later time.end, max_steps


def _run(args, looping=lambda: None) -> int:
    from .decomp.distributor import Distributor, launcher_rank, setup_logging
    from .driver import Run
    from .run_dir import RunDirError, prepare_run_dir
    from .io._collective import CollectiveIOError
    from .solver import ParticleLost

    cfg, done, note = _case_of(args)
    if done:  # a finished run restarted as it was: nothing to run
        if launcher_rank() == 0:
            print(f"distsph: {done}", file=sys.stderr)
        return 0
    from .runtime import init_warp

    dist = Distributor()  # MPI before Warp: a rank that failed starting Warp left the others in MPI_Init for good
    out = args.restart or args.out or Path("runs") / cfg.case.name
    setup_logging(dist.rank)
    with dist.abort_on_error():  # one rank's failure (an unwritable kernel cache) ends the job
        init_warp()
    try:  # before anything is written; every rank raises together (one allgather of the device counts)
        with dist.abort_on_error(collective=(ConfigError,)):  # anything else one rank meets ends the job
            device = dist.choose_device(cfg.numerics.device, announce=False)
    except ConfigError as exc:  # cuda asked for where a rank sees no GPU: exit 2 on every rank, said once
        if dist.rank == 0:
            print(f"distsph: {exc}", file=sys.stderr)
        return 2
    from .decomp.balance import rank_count_problem

    if problem := rank_count_problem(cfg, dist.size):  # before --overwrite clears anything
        if dist.rank == 0:
            print(f"distsph: {problem}; the launcher started {dist.size}", file=sys.stderr)
        return 2
    try:
        prepare_run_dir(out, dist, overwrite=args.overwrite, restart=args.restart is not None)
    except RunDirError as exc:
        if dist.rank == 0:
            print(f"distsph: {exc}", file=sys.stderr)
        return 2
    try:
        with dist.abort_on_error(collective=(RunDirError, ParticleLost, CollectiveIOError)):
            setup_logging(dist.rank, out / "log.txt")  # rank 0's file
            if dist.device_warning:  # more ranks on this node than GPUs
                log.warning("%s", dist.device_warning)
            run = Run(cfg, dist, device, out, restart=args.restart is not None, restart_note=note)
            looping()
            run.execute()
    except RunDirError as exc:  # raised on every rank together (a restart's checkpoint): said once, as before MPI
        if dist.rank == 0:
            log.error("distsph: %s", exc)
        return 2
    except ParticleLost:
        return 3
    return 4 if run.signal_agreed else 0  # a signal the ranks stopped on together, not one as the run ended


def _most_ranks_text(cfg) -> str:
    """distsph info's ranks line: how many slabs of at least delta the tank holds."""
    from .decomp.balance import most_slabs
    from .geometry import column_span

    delta = cfg.resolution.delta
    return f"at most {most_slabs(column_span(cfg), delta):,d} (each slab at least delta = {delta * 1e3:.4g} mm wide)"


def cmd_info(args) -> int:
    cfg = _load(args)
    for line in info_lines(cfg):
        print(line)
    return 0


def info_lines(cfg) -> list[str]:
    """What ``distsph info`` prints: counts, memory, step and cost estimates, and the run's advisories."""
    from .case_notes import wall_gap_text
    from .geometry import count_particles, fill_text, same_fill_text

    n = count_particles(cfg)
    levels, widths, layers = fill_text(cfg)
    dt = cfg.still_water_dt  # SCHEME.md cost model: dt ~ 0.2 h / c_s
    steps = math.ceil(cfg.time.end / dt)
    # with s = 4 B (float32) or 8 B (float64) a scalar: shared fields (x 24, v 3s, drho s, mass s, gid 4,
    # G 3s), cell-list keys/values (16) and the cell-sorted neighbour copies (x 24, v, drho, mass, G: 8s)
    # per slot (one slot per particle on one rank: periodic y needs no images), owned-only fields (v0,
    # drho0, acc, ddrho: 8s): 164 B in float32, 260 B in float64; the cell bounds (4 B per cell) come on
    # top (measured in float32 on an H200 at n_y = 5: 175 B steady and peak; benchmarks/results/gpu_notes.md)
    s = 4 if cfg.numerics.precision == "float32" else 8
    per = (28 + 8 * s) + 16 + (24 + 8 * s) + 8 * s
    return [
        f"case            {cfg.case.name}",
        f"delta           {cfg.resolution.delta * 1e3:.4g} mm   dx = {cfg.dx * 1e3:.4g} mm   h = {cfg.h * 1e3:.4g} mm",
        f"tank            L = {cfg.domain.length:.7g} m, W_y = {cfg.width * 1e3:.4g} mm (n_y = {cfg.domain.n_y})",
        f"depth           H = {cfg.physics.depth:.4g} m (H/dx = {cfg.physics.depth / cfg.dx:.4g})",
        f"filled levels   {levels}",
        f"filled widths   {widths}",
        f"whole layers    H fills {layers}",
        f"same fill       {same_fill_text(cfg)}",
        f"wall columns    {wall_gap_text(cfg)}",
        f"sound speed     c_s = {cfg.sound_speed:.4g} m/s",
        f"particles       {n:,d}",
        f"ranks           {_most_ranks_text(cfg)}",
        f"memory          ~{per * n / 2**20:.1f} MiB on the device (~{per:.0f} B/particle, "
        f"plus halo slots on several ranks and 25 % growth headroom)",
        f"time step       ~{dt:.3e} s (CFL {cfg.time.cfl} h / c_s)",
        f"steps           ~{steps:,d} to t = {cfg.time.end:g} s",
        f"particle-steps  ~{n * steps:.3g}",
    ] + [f"advisory        {note}" for note in cfg.advisories()]  # what the run would warn of at its start


def cmd_analyze(args) -> int:
    from .analysis.report import analyze_runs, figure_text

    for option, value in (("--t-fit", 0.0 if args.t_fit is None else args.t_fit),
                          ("--follow", 0.0 if args.follow is None else args.follow)):
        if not (math.isfinite(value) and value >= 0):
            raise ConfigError(f"analyze {option} {value!r}: must be a finite value >= 0 "
                              f"({'a time [s]' if option == '--t-fit' else 'metres; 0 is the global maximum'})")
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    stretch = None if args.stretch is None else tuple(args.stretch)  # None: the paper's, where the tank holds it
    for summary in analyze_runs([str(d) for d in args.run_dirs], str(args.out) if args.out else None,
                                resample=args.resample, refine=args.peak, t_fit=args.t_fit,
                                follow="auto" if args.follow is None else (args.follow or None), stretch=stretch):
        print(f"{summary.get('name', '?')}: sigma_II = {figure_text(summary.get('sigma_II'))}, "
              f"rms vs c1 = {figure_text(summary.get('rms_c1'))}, speeds = {summary.get('n_speeds')}")
        if summary.get("message"):  # why there are no or few speeds: said here, not only in report.md
            print(f"  {summary['message']}")
    return 0


def cmd_reference(args) -> int:
    from .analysis.reference import lattice_overrides, write_reference

    if not 0.0 < args.cell <= 0.1:
        raise ConfigError(f"--cell {args.cell!r}: the SGN cell width must be in (0, 0.1] m")
    cfg = load_case(args.case, args.set)
    if cfg.output.sample_interval <= 0:  # the reference is its surface record (the SGN solve hung without one)
        raise ConfigError(f"reference {args.case}: output.sample_interval = {cfg.output.sample_interval:g}: the "
                          "reference is its surface record, sampled every output.sample_interval; set it > 0 "
                          "(--set output.sample_interval=0.033, the paper's)")
    taken = args.out.is_symlink() or (args.out.exists() and (not args.out.is_dir() or any(args.out.iterdir())))
    if taken and not args.overwrite:  # an SPH run's run.h5 is never replaced silently
        raise ConfigError(f"reference --out {args.out} exists: pass --overwrite to replace it")
    if taken:
        from .run_dir import replace_problem

        problem = replace_problem(args.out)  # a run directory only (a file or other folder is left alone)
        if problem:
            raise ConfigError(problem)
    if args.lattice:
        from .geometry import fill_text

        levels, widths, _ = fill_text(cfg)
        print(f"--lattice: the blocks as dx = {cfg.dx * 1e3:.4g} mm fills them: levels {levels}; widths {widths}")
        cfg = load_case(args.case, args.set + lattice_overrides(cfg))
    write_reference(cfg, args.out, cell=args.cell, replace=taken)  # replaced only once the solve succeeds
    return 0


def cmd_render(args) -> int:
    from .io.render import render_png

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    path = render_png(args.run_dir, time=args.time, out=args.out)
    print(path)
    return 0


def cmd_study(args) -> int:
    from .study import load_spec, run_study

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    spec = load_spec(args.spec, out=args.out)  # every point checked before anything runs
    result = run_study(spec, retry_failed=args.retry_failed, report_only=args.report_only)
    print(result["table"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
