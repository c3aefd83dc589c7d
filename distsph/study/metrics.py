"""What a finished run cost and how accurate it was: the cost and metric columns of a study row."""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np

from ..config import load_case
from ..io.hdf5 import snapshot_group
from ..io.layout import run_meta
from ..provenance import HISTORY_SEP

log = logging.getLogger(__name__)


def run_costs(run_dir: Path, peak_rss_mib: float) -> dict:
    """Particle count, steps, particle-steps, solver wall time [s] and rate [1/s] from run.h5 /meta."""
    meta = run_meta(run_dir)
    if not meta:
        raise OSError(f"no readable /meta in {run_dir / 'run.h5'}")
    devices = str(meta.get("devices", ""))
    wall, psteps = float(meta["wall_time_s"]), float(meta["particle_steps"])
    on_cpu = all(d.strip().startswith("cpu") for d in devices.replace(HISTORY_SEP, ",").split(","))
    return {"n_particles": int(meta["n_particles"]), "steps": int(meta.get("steps", -1)),
            "particle_steps": psteps, "run_wall_s": wall, "psteps_per_s": psteps / max(wall, 1e-12),
            "peak_mem_mib": peak_rss_mib if on_cpu else "n/a", "devices": devices}


def measure(metric: str, run_dir: Path, stretch: tuple[float, float] | None = None) -> dict:
    """The metric columns of one finished run; ``stretch`` [m]: the solitary metric's (FAR, NEAR) (None:
    analyze's default, wave.default_stretch)."""
    return still_water_metrics(run_dir) if metric == "still_water" else solitary_metrics(run_dir, stretch)


def solitary_metrics(run_dir: Path, stretch: tuple[float, float] | None = None) -> dict:
    """sigma_II, rms vs c1 (dimensionless), speed count and mean A/H of a solitary-wave run, the speeds
    measured ``stretch`` = (FAR, NEAR) metres from the right-hand end (distsph analyze --stretch)."""
    from ..analysis.record import load_run
    from ..analysis.report import measure_run, summarize

    run = load_run(run_dir)
    s = summarize(run, measure_run(run, stretch=stretch))
    nan = [k for k in ("sigma_II", "rms_c1") if s[k] is None]
    if nan:
        log.warning("%s: %s", run_dir.name, s["message"] or "no sigma_II")
    out = {k: math.nan if s[k] is None else float(s[k]) for k in ("sigma_II", "rms_c1", "mean_A_over_H")}
    out.update(n_speeds=int(s["n_speeds"]), n_speeds_fast=int(s["n_speeds_fast"]))
    if s["message"]:  # why no speed, speeds left out or flagged (a crest track's jump): the row says it too
        out["message"] = s["message"]
    return out


def read_snapshots(run_dir: Path) -> tuple[np.ndarray, list[dict]]:
    """Times [s] and fields (sorted by gid) of every snapshot in ``run.h5``, one per step."""
    import h5py

    with h5py.File(run_dir / "run.h5", "r") as f:
        steps = f["snapshots/steps"][()]
        times = f["snapshots/times"][()]
        last = {int(s): i for i, s in enumerate(steps)}  # a step written twice: keep the last
        order = sorted(last.values(), key=lambda i: times[i])
        snaps = [_snapshot(snapshot_group(f, int(steps[i]), run_dir)) for i in order]
    return np.asarray(times[order], dtype=float), snaps


def _snapshot(group) -> dict:
    gid = group["gid"][()]
    order = np.argsort(gid)
    fields = ("position", "velocity", "density", "pressure")
    return {"gid": gid[order], **{k: group[k][()][order].astype(np.float64) for k in fields}}


def still_water_metrics(run_dir: Path) -> dict:
    """Pressure error, spurious speed and drifts of a still-water run (module docstring)."""
    from ..geometry import filled_levels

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
