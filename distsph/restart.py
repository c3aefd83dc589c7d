"""What ``distsph run --restart RUN_DIR [--set KEY=VALUE ...]`` may change, checked before MPI starts.

A restart steps the particles of RUN_DIR's newest checkpoint on. Keys that
shaped those particles, the scheme or the sampled record (the geometry, the
resolution, the physics, the walls, the precision, the sampling grid and its
interval, the gauges) must stay as the checkpoint's own configuration says:
otherwise the run steps the old particles under another case (a different
case file stepped the default case's 3,634 particles through its walls;
another delta wrote surface rows of the wrong width and ended in a
traceback) and, since a restart rewrites ``config.toml``, the run could not
be restarted again. The stop, output and performance controls in
``RESTART_KEYS`` may change. Each rank reads the same files, so every rank
raises the same ``ConfigError`` (exit 2) and nothing is written.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from .config import Config, ConfigError, config_from_dict, load_case, load_case_text
from .io.layout import run_meta

RESTART_KEYS = {
    "time": ("end", "max_steps", "wall_limit", "cfl", "dt_min_ratio"),
    "output": ("interval", "vtk", "vtk_compression", "checkpoint_interval", "checkpoint_wall",
               "progress_interval"),
    "numerics": ("device", "graph", "cuda_max_registers", "cell_reach", "pair_positions", "fast_math",
                 "reorder_every"),
    "decomp": ("rebalance_threshold", "rebalance_every"),
    "case": ("description",),
}


def restart_config(run_dir: Path, overrides: list[str]) -> tuple[Config, str | None]:
    """The case a restart continues, with the call's ``--set`` items, and what to say of it.

    RUN_DIR/config.toml, or where it is missing the case its newest checkpoint holds (each holds the
    resolved case it stepped; the restart writes it back to config.toml once it starts, as it always
    rewrites it). Nothing is written here: every rank calls it before MPI starts. A ConfigError where
    RUN_DIR holds neither.
    """
    from .io.checkpoint import latest_checkpoint, read_manifest

    run_dir = Path(run_dir)
    if (run_dir / "config.toml").is_file():
        return load_case(run_dir / "config.toml", overrides), None
    if (folder := latest_checkpoint(run_dir, warn=False, deep=False)) is None:
        raise ConfigError(not_a_run(run_dir))
    cfg = load_case_text(read_manifest(folder)["config_toml"], overrides, where=f"{folder / 'manifest.h5'}")
    return cfg, (f"config.toml was missing: continuing with the case {folder.name} holds, written back to "
                 "config.toml")


def not_a_run(run_dir: Path) -> str | None:
    """Why ``--restart RUN_DIR`` has nothing to continue (no config.toml and no checkpoint), or None."""
    from .io.checkpoint import latest_checkpoint

    run_dir = Path(run_dir)
    if (run_dir / "config.toml").is_file() or latest_checkpoint(run_dir, warn=False, deep=False) is not None:
        return None
    return f"--restart {run_dir}: not a run directory (no config.toml)"


def newest_intact(run_dir: Path) -> tuple[str | None, str | None]:
    """(the checkpoint a restart reads, None) or (None, why none): the search that opens every piece, made by
    one rank after MPI starts (:func:`check_restart`, on every rank before, only looks for the files)."""
    from .io.checkpoint import checkpoint_search

    folder, damaged = checkpoint_search(run_dir)
    if damaged:
        return None, damaged_text(run_dir, folder, damaged)
    if folder is None:
        return None, f"--restart {run_dir}: no complete checkpoint in {Path(run_dir) / 'checkpoints'}"
    return str(folder), None


def check_restart(cfg: Config, run_dir: Path) -> str | None:
    """Raise ConfigError if ``cfg`` (RUN_DIR's config.toml with the call's --set items) may not continue
    RUN_DIR's newest checkpoint: a key outside RESTART_KEYS changed, ``time.end`` was moved to before the
    checkpoint, or ``time.max_steps`` (counted from t = 0) is already reached. A finished run restarted
    as it was returns what to say instead of running (nothing is left to do: a batch script may resubmit
    it; a session run anyway rewrote run.h5's /meta for 0 steps)."""
    from .io.checkpoint import checkpoint_search, read_manifest

    folder, damaged = checkpoint_search(run_dir, deep=False)  # on every rank: the pieces' files, not opened
    if damaged:  # never stepped past silently: a rollback would delete the newer folder (the run prunes it)
        raise ConfigError(damaged_text(run_dir, folder, damaged))
    if folder is None and run_meta(run_dir).get("model") == "SGN":
        raise ConfigError(f"--restart {run_dir}: an SGN reference (distsph reference), which keeps no checkpoint: "
                          "make it again with distsph reference CASE ... --overwrite --out " + str(run_dir) +
                          " (its config.toml holds the case it was made from)")
    if folder is None:
        raise ConfigError(f"--restart {run_dir}: no complete checkpoint in {run_dir / 'checkpoints'} (the run "
                          f"stopped before its first): start it again with distsph run {run_dir / 'config.toml'} "
                          f"--out {run_dir} --overwrite")
    info = read_manifest(folder)
    at = f"the checkpoint {folder.name} is at step {info['step']}, t = {info['time']:.6g} s"
    old = config_from_dict(tomllib.loads(info["config_toml"]))
    changed = [key for key in _changed(old, cfg) if key.split(".")[1] not in RESTART_KEYS.get(key.split(".")[0], ())]
    if changed:
        allowed = ", ".join(f"{s}.{k}" for s, keys in RESTART_KEYS.items() for k in keys)
        raise ConfigError(f"--restart {run_dir}: {', '.join(changed)} would differ from the case the "
                          f"checkpoint was run with ({at}); a restart may change only {allowed}; "
                          "start a new run (another --out) for another case")
    if cfg.time.end != old.time.end and cfg.time.end < info["time"]:  # a finished run's last step ends past it
        raise ConfigError(f"--restart {run_dir}: time.end = {cfg.time.end:g} s lies before the checkpoint "
                          f"({at}); give a later time.end")
    if 0 < cfg.time.max_steps <= info["step"]:
        raise ConfigError(f"--restart {run_dir}: time.max_steps = {cfg.time.max_steps} is already reached "
                          f"({at}; max_steps counts from t = 0): add --set time.max_steps=0 (no limit) or a "
                          "larger one")
    if info["time"] >= cfg.time.end * (1 - 1e-12):  # driver.Run._reached_end of the checkpoint
        return (f"--restart {run_dir}: the run already reached time.end = {cfg.time.end:g} s ({at}): nothing "
                "to run, nothing written; --set time.end=T continues it to a later T")
    return None


def damaged_text(run_dir: Path, intact: Path | None, damaged: list) -> str:
    """The refusal of a restart whose newest checkpoint(s) cannot be used: each named with why, and the way on."""
    from .io.checkpoint import read_manifest

    root = Path(run_dir) / "checkpoints"
    said = "; ".join(f"{folder.name}: {why}" for folder, why in damaged)
    names = ", ".join(folder.name for folder, _ in damaged)
    if intact is None:
        return (f"--restart {run_dir}: no checkpoint in {root} can be used ({said}); nothing is left to "
                "continue from: start the case again into another --out (--overwrite would also remove this "
                "run's run.h5 and snapshots)")
    info = read_manifest(intact)
    return (f"--restart {run_dir}: the newest checkpoint{'s' if len(damaged) > 1 else ''} cannot be used ({said}); "
            f"the older {intact.name} (step {info['step']}, t = {info['time']:.6g} s) is intact: move {names} "
            f"out of {root} (to a folder outside the run directory) and restart again to go on from it (the "
            "restart then drops the snapshots and samples written after it)")


def _changed(old: Config, new: Config) -> list[str]:
    """The ``section.key`` names whose values differ (``fluid`` as one key)."""
    a, b = old.as_dict(), new.as_dict()
    keys = []
    for section in sorted(set(a) | set(b)):
        if section == "fluid":
            keys += ["fluid.blocks"] if a.get(section) != b.get(section) else []
            continue
        sa, sb = a.get(section, {}), b.get(section, {})
        keys += [f"{section}.{k}" for k in sorted(set(sa) | set(sb)) if sa.get(k) != sb.get(k)]
    return keys
