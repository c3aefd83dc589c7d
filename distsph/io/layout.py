"""What makes a folder a run directory (docs/run_layout.md), for the commands that read one.

``analyze`` needs ``run.h5``; ``render`` needs ``run.h5`` or ``vtk/run.pvd``. Each
names its own prefix and raises the message as a ``ConfigError`` (exit 2).
"""

from __future__ import annotations

from pathlib import Path


def run_dir_problem(run_dir: Path, files: tuple[str, ...]) -> str | None:
    """Why ``run_dir`` is not a run directory holding one of ``files`` (paths inside it), or None."""
    if run_dir.is_file():  # e.g. RUN/config.toml or RUN/run.h5 given for RUN
        return f"{run_dir}: a file, not a run directory (give its folder, {run_dir.parent})"
    if not run_dir.is_dir():
        return f"{run_dir}: no such run directory"
    if not any((run_dir / f).is_file() for f in files):
        return f"{run_dir}: not a run directory (no {' or '.join(files)} in it)"
    return None
