"""Still-water measurement shared by the test and the benchmark notes."""

import numpy as np

from distsph.decomp.distributor import Distributor
from distsph.solver import Solver


def still_water_figures(cfg, samples: int = 20) -> dict:
    """Run cfg to its end time; return the still-water error figures of its second half."""
    s = Solver(cfg, Distributor(), "cpu")
    s.populate()
    d0 = s.diagnostics()
    level = cfg.fluid[0].as_dict().get("level") or _filled_level(cfg)
    delta, g, rho0 = cfg.resolution.delta, cfg.physics.gravity, cfg.physics.rho0
    times = np.linspace(0.5, 1.0, samples + 1)[1:] * cfg.time.end
    rec = {"t": [], "ke": [], "bottom": [], "vmax": [], "p": [], "z": [], "surf": [], "rho": [], "top": []}
    k = 0
    while s.time < cfg.time.end:
        s.step()
        if k < len(times) and s.time >= times[k]:
            _record(s, rec, level, delta, g, rho0, cfg)
            k += 1
    d1 = s.diagnostics()
    weight = d0["mass"] * g
    ke = np.array(rec["ke"])
    half = len(ke) // 2
    p_err, p_bottom = _pressure_errors(rec, cfg, float(np.mean(rec["top"])), delta, g, rho0)
    return {
        "p_err_interior": p_err,
        "p_err_bottom_layer": p_bottom,
        "surface_level": float(np.mean(rec["top"])),
        "bottom_force_over_weight": float(np.mean(rec["bottom"]) / weight),
        "vmax_over_c0": float(np.max(rec["vmax"]) / np.sqrt(g * cfg.physics.depth)),
        "ke_first": float(ke[:half].mean()),
        "ke_second": float(ke[half:].mean()),
        "surface_range_over_dx": float(np.max(rec["surf"]) / cfg.dx),
        "count_change": d1["count"] - d0["count"],
        "mass_change": abs(d1["mass"] - d0["mass"]) / d0["mass"],
        "density_drift": abs(d1["mean_density"] - d0["mean_density"]) / d0["mean_density"],
        "steps": s.step_count,
    }


def _filled_level(cfg):
    from distsph.geometry import filled_levels

    return filled_levels(cfg)[0]


def _record(s, rec, level, delta, g, rho0, cfg):
    st = s.state
    n = st.n_own
    x = st["x"].numpy()[:n]
    p = cfg.sound_speed**2 * st["drho"].numpy()[:n]
    d = s.diagnostics()
    rec["ke"].append(d["kinetic"])
    rec["bottom"].append(d["bottom_force"])
    rec["vmax"].append(d["vmax"])
    order = np.argsort(st["gid"].numpy()[:n])
    rec["p"].append(p[order])
    rec["z"].append(x[order])
    top = _column_tops(x, cfg)
    rec["top"].append(top.mean() + 0.5 * cfg.dx)
    rec["surf"].append(top.max() - top.min())
    rec["rho"].append(d["mean_density"])


def _pressure_errors(rec, cfg, level, delta, g, rho0):
    """Largest relative error of the time-mean pressure more than delta from walls and
    surface, against rho_0 g (level - z) below the measured surface; and the bottom
    layer's mean error relative to the bottom pressure rho_0 g level."""
    p = np.mean(rec["p"], axis=0)
    x = np.mean(rec["z"], axis=0)
    ref = rho0 * g * (level - x[:, 2])
    inner = (x[:, 2] > delta) & (x[:, 2] < level - delta) & (x[:, 0] > delta) & (x[:, 0] < cfg.domain.length - delta)
    bottom = x[:, 2] < cfg.dx
    err = float(np.max(np.abs(p[inner] - ref[inner]) / ref[inner]))
    return err, float(np.mean(p[bottom] - ref[bottom]) / (rho0 * g * level))


def _column_tops(x, cfg):
    cells = np.floor(x[:, 0] / cfg.resolution.delta).astype(int)
    return np.array([x[cells == c, 2].max() for c in np.unique(cells)])
