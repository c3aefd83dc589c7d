"""The run directory (docs/run_layout.md): made, refused or replaced before a run writes into it.

Rank 0 checks the folder and every rank raises the same ``RunDirError`` (exit 2): an existing run is
replaced only with ``--overwrite``, and only if it holds nothing but what distsph writes; a restart needs
the run's own config.toml.
"""

import shutil
from pathlib import Path


class RunDirError(RuntimeError):
    """The run directory cannot be used as asked (exists, or nothing to restart)."""


def prepare_run_dir(out: Path, dist, *, overwrite: bool, restart: bool) -> None:
    """Refuse to clobber an existing run unless asked; all ranks agree."""
    problem = None
    if dist.rank == 0:
        try:
            problem = _run_dir_problem(out, overwrite=overwrite, restart=restart)
        except OSError as exc:  # rank 0 alone would leave the others waiting in the bcast
            problem = f"run directory {out}: {exc}"
    problem = dist.bcast(problem)
    if problem:
        raise RunDirError(problem)


def _run_dir_problem(out: Path, *, overwrite: bool, restart: bool) -> str | None:
    """Rank 0's check (and making) of the run directory: why it cannot be used, or None."""
    if restart:
        from .restart import not_a_run

        return not_a_run(out)
    if out.exists() and any(out.iterdir()):
        if not overwrite:
            return f"run directory {out} exists: pass --overwrite to replace it{_continue_hint(out)}"
        problem = replace_problem(out)
        if problem:
            return problem
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    return None


def _continue_hint(out: Path) -> str:
    """' or --restart to continue it' where ``out`` keeps a complete checkpoint; else why it cannot."""
    from .io.checkpoint import latest_checkpoint

    if latest_checkpoint(out, warn=False) is not None:  # config.toml, if missing, comes back from it
        return f" or distsph run --restart {out} to continue it"
    if not (out / "config.toml").is_file():
        return " (it has no config.toml and no checkpoint, so --restart cannot continue it)"
    return " (it keeps no complete checkpoint to continue from)"


RUN_ENTRIES = ("config.toml", "log.txt", "run.h5", "h5", "vtk", "checkpoints", "analysis")  # docs/run_layout.md


def replace_problem(out: Path) -> str | None:
    """Why ``--overwrite`` may not remove the folder ``out``, or None: it must hold only what a run (or
    ``distsph reference``, ``analyze``, ``render``) writes there, and not the current directory."""
    here = Path.cwd().resolve()
    if out.resolve() == here or out.resolve() in here.parents:
        return f"--overwrite {out}: it holds the current directory; give the run its own --out"
    if not out.is_dir():
        return f"--overwrite {out}: not a folder; choose another --out"
    foreign = sorted(p.name for p in out.iterdir()
                     if p.name not in RUN_ENTRIES and not (p.name.startswith("render_") and p.suffix == ".png"))
    if foreign:
        shown = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
        return (f"--overwrite {out}: not a distsph run directory (it holds {shown}), so nothing in it is "
                "removed; choose another --out")
    return None
