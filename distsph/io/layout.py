"""What makes a folder a run directory (docs/run_layout.md), for the commands that read one.

Also a run's ``/meta`` (``run_meta``) and output settings (``output_settings``), and an ``--out``
folder checked and made for the commands that write one (``folder_problem``, ``make_folder``).

``analyze`` needs ``run.h5``; ``render`` needs ``run.h5`` or ``vtk/run.pvd``. Each
names its own prefix and raises the message as a ``ConfigError`` (exit 2).
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path


def run_dir_problem(run_dir: Path, files: tuple[str, ...]) -> str | None:
    """Why ``run_dir`` is not a run directory holding one of ``files`` (paths inside it), or None."""
    if run_dir.is_file():  # e.g. RUN/config.toml or RUN/run.h5 given for RUN
        return f"{run_dir}: a file, not a run directory (give its folder, {run_dir.parent})"
    if not run_dir.is_dir():
        return f"{run_dir}: no such run directory"
    if not any((run_dir / f).is_file() for f in files):
        if (run_dir / "config.toml").is_file():  # a run's folder: say why the file is not there
            return f"{run_dir}: a run directory without {' or '.join(files)}: {_why_absent(run_dir, files)}"
        return f"{run_dir}: not a run directory (no {' or '.join(files)} in it)"
    return None


def folder_problem(folder: Path) -> str | None:
    """Why a folder cannot be made (or written) at ``folder``, or None; makes nothing.

    The nearest part of the path that exists decides: a file there, or a folder this
    process may not write into. (Where the check passes and the making still fails, as
    in ``/proc``, the command says so too: ``make_folder``.)
    """
    for part in (folder, *folder.parents):
        if part.is_symlink() and not part.exists():
            return f"{part} is a link to nothing ({os.readlink(part)})"
        if part.exists():
            if not part.is_dir():
                return f"{part} is a file, not a folder"
            if not os.access(part, os.W_OK | os.X_OK):
                return f"{part} is not writable here"
            return None
    return None


def make_folder(folder: Path, command: str) -> None:
    """mkdir -p ``folder``; an OSError becomes the ``ConfigError`` (exit 2) that names ``command``'s --out."""
    from ..schema import ConfigError

    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{command} --out {folder}: cannot make the folder ({exc.strerror or exc})") from exc


def run_meta(run_dir: Path) -> dict:
    """``RUN_DIR/run.h5`` /meta attributes (str for bytes), {} where the file or the group cannot be read."""
    import h5py

    try:
        with h5py.File(run_dir / "run.h5", "r") as f:
            attrs = dict(f["meta"].attrs)
    except (OSError, KeyError):
        return {}
    return {k: v.decode() if isinstance(v, bytes) else v for k, v in attrs.items()}


def output_settings(run_dir: Path) -> dict:
    """The ``[output]`` table of a run's own config.toml, {} where it has none or cannot be read (what a
    command says of a file the run did not write)."""
    try:
        output = tomllib.loads((run_dir / "config.toml").read_text()).get("output", {})
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError):
        return {}
    return output if isinstance(output, dict) else {}


def _why_absent(run_dir: Path, files: tuple[str, ...]) -> str:
    """The run's own config.toml switched the output off, or the run stopped before writing it."""
    output = output_settings(run_dir)
    off = [f"output.{key} = false" for key, name in (("hdf5", "run.h5"), ("vtk", "vtk/run.pvd"))
           if name in files and output.get(key) is False]
    if off and len(off) == len(files):
        again = " and ".join(o.replace("false", "true") for o in off)
        return f"its config.toml sets {' and '.join(off)}, so it wrote none (run the case again with {again})"
    return "the run stopped before its first output, or the files were moved"
