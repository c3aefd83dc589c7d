"""``distsph reference``: the Serre-Green-Naghdi answer for a case, as a run directory.

Runs :func:`sgn.dam_break` on a case's tank (``domain.length``), still
water (``[[fluid]]`` blocks: x range and top, or ``level``; a block's
``soliton`` as the SGN solitary wave on it), gravity, end
time and sample interval, and writes ``RUN_DIR/run.h5`` with the groups that
``distsph analyze`` reads (docs/run_layout.md): ``/surface`` (the depth on the
SGN cells every ``output.sample_interval``; the attribute ``delta`` is the
cell width, ``dx`` is absent, since there are no particles and so no dx
shift, and ``depth_filled`` is the ambient depth, the lowest block's top:
:func:`ambient_level`),
``/gauges`` (the depth at the case's gauges, their own x: :func:`gauge_heights`) and ``/meta`` (the case's TOML,
the wall time, ``devices = "numpy (SGN)"``, ``model = "SGN"``, which the
summaries carry and Fig. 5 leaves out). The still level is then the
ambient depth itself, and the SGN record can stand beside SPH runs in
Figs. 4 to 7 and the sigma_II table. ``--lattice`` (:func:`lattice_overrides`)
starts it from the levels an SPH lattice of the case fills instead of the
nominal ones and the x ranges it fills, the reference of that run's own
experiment.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import numpy as np

from ..provenance import commit_id
from . import sgn


def gauge_heights(x, height, gauges):
    """The depth [m] in the SGN cell that holds each gauge x [m], (nt, ng), from ``height`` (nt, nc) [m] on the
    cells centred at ``x`` [m] (uniform, from x = 0): the cell floor(x / cell) that an SPH run's sampler reads
    its gauge in (sampling.SurfaceSampler), the last cell for a gauge at x = L. The record names the gauges'
    own x, as an SPH run's does (it named the cell's centre, up to half a cell off)."""
    x, height, gauges = np.asarray(x, float), np.asarray(height, float), np.asarray(gauges, float)
    cell = 2.0 * x[0]  # the first centre is half a cell from x = 0
    return height[:, np.clip(np.floor(gauges / cell).astype(int), 0, x.size - 1)]


def fluid_blocks(cfg) -> list[tuple[float, float, float]]:
    """[(x0, x1, top)] [m] of the case's [[fluid]] blocks (top: ``level`` when given)."""
    return [(b.x[0], b.x[1], b.as_dict().get("level") or b.z[1]) for b in cfg.fluid]


def ambient_level(cfg) -> float:
    """The still level [m] the SGN starts from away from the column: the lowest block's top (the SPH run
    records the lowest filled level alike, driver.py); ``physics.depth`` where the case has no block.

    ``physics.depth`` only sets an SPH run's sound speed: recorded as the depth, a case that left it at the
    base's 0.103 m over 0.15 m of water was measured with c0 = sqrt(g 0.103) and A/H 0.26 for 0.17.
    """
    tops = [top for _, _, top in fluid_blocks(cfg)]
    return float(min(tops)) if tops else float(cfg.physics.depth)


def solitons(cfg) -> list[tuple[float, float, float]]:
    """[(x0, A, H)] [m] of the case's blocks that carry a solitary wave (H: the block's depth)."""
    out = []
    for b in cfg.fluid:
        spec = b.as_dict()
        if "soliton" in spec:
            out.append((spec["soliton"][0], spec["soliton"][1], (spec.get("level") or b.z[1]) - b.z[0]))
    return out


def lattice_overrides(cfg) -> list[str]:
    """``--set`` items that move each block's x range and top, and ``physics.depth``, to what the lattice fills.

    An SPH lattice rounds a block's edges to whole particle cells of dx
    (geometry.py: the 0.13 m column fills 0.1308 m at dx = 3.96 mm); with
    these the SGN reference is the dam break of that lattice's experiment,
    not the nominal one (``distsph reference --lattice``), and the SGN cell
    an edge falls in is filled in part (:func:`sgn.cell_means`), so a block
    holds the lattice's volume. The lattice's last cell may end up to dx/2
    past the right-hand wall or short of it; the range that reaches the wall
    (the block does, or its lattice ends within dx/2 of it: a block a fitted
    ``domain.length`` left a sliver short, as in the default case) is moved
    to end on it, keeping its width: inward, it overlaps the block
    before it, whose top is lower (the higher top wins there), and the
    ambient water loses a sliver (0.27 mm of its 10 m at dx = 3.96 mm);
    outward, the block before it is extended to meet it (3.2 mm at dx =
    7.93 mm), as the SGN has no dry bed. Either way the column keeps the
    volume that launches the wave. A block with ``level`` keeps it (the SGN
    already starts from it). ``domain.length`` is set to the config's, which
    ``domain.fit_length`` may have moved from the case file's.
    """
    from ..geometry import block_lattices

    items, levels = [], []
    lats, length = block_lattices(cfg), cfg.domain.length
    ranges = [[lat.i0 * lat.dx, lat.i1 * lat.dx] for lat in lats]
    for b, (block, lat) in enumerate(zip(cfg.fluid, lats)):
        if block.x[1] < length and ranges[b][1] < length - 0.5 * lat.dx:
            continue  # neither the block nor its lattice reaches the right-hand wall
        start, shift = ranges[b][0], ranges[b][1] - length  # > 0: past the wall, < 0: short of it
        ranges[b] = [max(0.0, start - shift), length]
        if shift < 0:  # close the gap it leaves: the block that ended where it began meets it
            for other in ranges[:b] + ranges[b + 1:]:
                if abs(other[1] - start) <= 1e-12 * length:
                    other[1] = ranges[b][0]
    for b, (block, lat) in enumerate(zip(cfg.fluid, lats)):
        items.append(f"fluid.{b}.x=[{ranges[b][0]!r}, {ranges[b][1]!r}]")
        level, top = block.as_dict().get("level"), lat.k1 * lat.dx
        if level is None:
            items.append(f"fluid.{b}.z=[{block.z[0]!r}, {top!r}]")
        levels.append(top if level is None else level)
    # the wall too: a fitted length (domain.fit_length) is not the raw tree's, and the blocks now end on it
    return [f"domain.length={length!r}"] + items + [f"physics.depth={min(levels)!r}"]


def write_reference(cfg, out: Path, *, cell: float = 0.005, smooth: float | None = None,
                    progress=print, replace: bool = False) -> Path:
    """Run the SGN dam break of ``cfg`` on cells of ``cell`` [m] and write ``out/run.h5``.

    ``replace``: remove whatever ``out`` holds, once the solve has succeeded (a
    refused case or an interrupted solve leaves it as it was)."""
    import h5py

    t0 = time.perf_counter()
    x, times, height = sgn.dam_break(fluid_blocks(cfg), cfg.domain.length, cell, cfg.time.end,
                                     cfg.output.sample_interval, smooth=smooth, solitons=solitons(cfg),
                                     g=cfg.physics.gravity)
    wall = time.perf_counter() - t0
    if replace and (out.exists() or out.is_symlink()):
        shutil.rmtree(out) if out.is_dir() and not out.is_symlink() else out.unlink()
    out.mkdir(parents=True, exist_ok=True)
    path = out / "run.h5"
    with h5py.File(path, "w") as f:
        s = f.create_group("surface")
        s["x"], s["time"], s["height"] = x, times, height
        attrs = {"delta": float(x[1] - x[0]), "depth_filled": ambient_level(cfg),
                 "depth_nominal": cfg.physics.depth, "length": cfg.domain.length,
                 "sample_interval": cfg.output.sample_interval}
        s.attrs.update(attrs)
        gauges = np.asarray(cfg.output.gauges, dtype=float)
        if gauges.size:
            f["gauges/x"], f["gauges/height"] = gauges, gauge_heights(x, height, gauges)
        m = f.create_group("meta")
        m.attrs.update({"config_toml": cfg.to_toml(), "devices": "numpy (SGN)", "wall_time_s": wall,
                        "commit": commit_id(), "n_particles": 0, "model": "SGN",
                        "sgn_cell_m": float(x[1] - x[0])})
    (out / "config.toml").write_text(cfg.to_toml())
    progress(f"SGN reference {cfg.case.name}: {x.size} cells of {x[1] - x[0]:.4g} m to t = {times[-1]:.3f} s "
             f"in {wall:.1f} s wall -> {path}")
    return path
