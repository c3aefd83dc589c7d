"""What a case's lattice starts that the case did not ask for: the start-up advisories (``Config.advisories``,
``distsph info``), each with what was measured to follow.

A block filled far off its asked top or width (resolution.delta too coarse for it), a soliton cut by its
block's end, an outermost column far from dx/2 of its x wall (and the ``domain.length`` that would fit), a
``level`` off its block's filled top, blocks that overlap (the first block wins), and ``physics.depth``
off the ambient water. The lattice itself is ``geometry.py``'s; lengths in m, gaps in dx.
"""

from __future__ import annotations

import math

import numpy as np

from .geometry import BlockLattice, block_lattices, fitted_length, not_in_earlier, x_wall_gaps
from .schema import ConfigError


def lattice_notes(cfg) -> list[str]:
    """Every note of this module for the case ``cfg``, its block lattices built once."""
    lats = block_lattices(cfg)
    return (coarse_fill_notes(cfg, lats) + soliton_notes(cfg, lats) + wall_gap_notes(cfg) + block_notes(cfg, lats)
            + depth_notes(cfg, lats))


WALL_GAP_RANGE = (0.25, 0.75)  # [dx] outermost column's distance from an x wall past which a note is logged



def wall_gap_text(cfg) -> str:
    """The outermost columns' distances from the x walls, as text (distsph info)."""
    found = x_wall_gaps(cfg)
    gaps = ", ".join(f"block {b} {name} {gap:.2f} dx" for b, name, _, gap in found) or "no block reaches an x wall"
    off = [_fit_hint(cfg, name) for _, name, _, gap in found if name == "x_max" and abs(gap - 0.5) > 1e-3]
    return f"{gaps} (a lattice that fits leaves 0.5 dx{off[0] if off else ''})"



FILL_TOLERANCE = 0.10
"""A block's filled top or width this far (relative) from the asked one is called too coarse (Config.advisories)."""


def coarse_fill_notes(cfg, lats: list[BlockLattice]) -> list[str]:
    """A note for each fluid block whose lattice misses its asked height or width by more than ``FILL_TOLERANCE``.

    The run goes on (the log's "filled levels" line gives the tops in per cent), but a block filled at,
    say, +90 % of its height is not the case that was asked for: resolution.delta is too coarse for it.
    Heights, not tops (a block one layer thick raised off the bottom filled 4.8 mm for 1 mm, its top
    +7 %), against the case file's block (``Config.asked_fluid``: domain.fit_length's moved end hid a
    column filled 10.8 % wider as +4.7 %).
    """
    notes = []
    for b, (lat, (x, z)) in enumerate(zip(lats, cfg.asked_fluid)):
        rows = (("height", z[1] - z[0], (lat.k1 - lat.k0) * lat.dx), ("width", x[1] - x[0], (lat.i1 - lat.i0) * lat.dx))
        off = [f"its {what} as {got:.4g} m against the asked {asked:.4g} m ({100 * (got / asked - 1.0):+.1f} %)"
               for what, asked, got in rows if abs(got / asked - 1.0) > FILL_TOLERANCE]
        if off:
            notes.append(f"fluid block {b}: the lattice (dx = {cfg.dx * 1e3:.4g} mm) fills {' and '.join(off)}, "
                         f"more than {100 * FILL_TOLERANCE:g} % off: resolution.delta = {cfg.resolution.delta:g} m "
                         "is too coarse for this block; lower it")
    return notes


SOLITON_CUT = 0.05
"""A soliton whose elevation at its block's end exceeds this fraction of A is cut there (soliton_notes)."""


def soliton_notes(cfg, lats: list[BlockLattice]) -> list[str]:
    """A note for each ``fluid[].soliton`` whose profile A sech^2(kappa (x - x0)) stands higher than
    ``SOLITON_CUT`` A at an end of its block: the block starts a cut wave, not the solitary one."""
    notes = []
    for b, (block, lat) in enumerate(zip(cfg.fluid, lats)):
        if lat.soliton is None:
            continue
        x0, amp = lat.soliton
        for end in block.x:
            share = float(lat.eta(end)) / amp
            if share > SOLITON_CUT:
                room = math.acosh(math.sqrt(1.0 / SOLITON_CUT)) / lat.kappa
                notes.append(f"fluid block {b}: its soliton at x0 = {x0:g} m is cut by the block's end x = {end:g} m, "
                             f"where it stands {100 * share:.0f} % of A = {amp:g} m: set x0 at least {room:.3g} m "
                             f"from each end (its elevation there {100 * SOLITON_CUT:g} % of A)")
    return notes


def block_notes(cfg, lats: list[BlockLattice]) -> list[str]:
    """Notes on blocks that do not start as asked: a ``level`` off its filled top by more than dx (the
    hydrostatic start of water that is not there, or missing), and a block with points an earlier block
    took (the first block wins: that part keeps the earlier block's level)."""
    notes = []
    for b, (block, lat) in enumerate(zip(cfg.fluid, lats)):
        top = lat.k1 * cfg.dx
        if "level" in block.as_dict() and abs(lat.level - top) > cfg.dx:
            way = "above" if lat.level > top else "below"
            notes.append(f"fluid block {b}: level = {lat.level:g} m stands {abs(lat.level - top):.3g} m {way} "
                         f"its filled top {top:.4g} m: its particles start with the pressure of water up to "
                         f"{lat.level:g} m and will {'rise' if way == 'above' else 'fall'} (leave level out "
                         "for the block's own top)")
        i, k = lat.points()
        taken = int(np.count_nonzero(~not_in_earlier(i, k, lats[:b])))
        if taken:
            firsts = [a for a in range(b) if np.any(lats[a].contains(i, k))]
            whole = "all its" if taken == len(i) else f"{taken:,d} of its {len(i):,d}"
            notes.append(f"fluid block {b} overlaps block{'s' if len(firsts) > 1 else ''} "
                         f"{', '.join(map(str, firsts))}: {whole} lattice points are theirs (the first "
                         "block wins) and start at their level, not this block's; cut the blocks apart to "
                         "start each as asked")
    return notes


DEPTH_OFF = 0.1  # relative: physics.depth this far from the ambient water's still level gets a note


def depth_notes(cfg, lats: list[BlockLattice]) -> list[str]:
    """A note where ``physics.depth`` (H: c_s = sqrt(g H) / M) is more than ``DEPTH_OFF`` off the lowest still
    level of the blocks on the bottom (the ambient water; its default 0.103 m is the paper's)."""
    on_bottom = [lat.level for block, lat in zip(cfg.fluid, lats) if block.z[0] == 0.0]
    depth = cfg.physics.depth
    if not on_bottom or abs(depth - min(on_bottom)) <= DEPTH_OFF * min(on_bottom):  # levels > 0: check_fills
        return []
    role = (f"it sets c_s = sqrt(g H) / M = {cfg.sound_speed:.3g} m/s" if cfg.physics.sound_speed == 0 else
            f"c_s = {cfg.sound_speed:.3g} m/s is physics.sound_speed's; H is the whole-layer deltas' depth")
    return [f"physics.depth = {depth:g} m (H: {role}) is "
            f"{100 * abs(depth / min(on_bottom) - 1):.0f} % off the still level {min(on_bottom):.4g} m of the "
            "lowest block on the bottom: set physics.depth to the ambient depth (the default 0.103 m is the "
            "paper's)"]


def wall_gap_notes(cfg) -> list[str]:
    """A note for each outermost column outside ``WALL_GAP_RANGE`` of its wall (Config.advisories)."""
    lo, hi = WALL_GAP_RANGE
    return [f"fluid block {b} leaves its outermost column {gap:.2f} dx from the wall {name} (x = {x:g} m), where "
            f"a lattice that fits leaves 0.5 dx: {_gap_effect(cfg, gap)}{_fit_hint(cfg, name)}"
            for b, name, x, gap in x_wall_gaps(cfg) if not lo <= gap <= hi]


def _gap_effect(cfg, gap: float) -> str:
    """What a column ``gap`` dx from a wall meets at t = 0, by wall model (walls.py, mirror.py)."""
    if gap > 0.5:
        return f"a gap of {gap - 0.5:.2f} dx more than the lattice's opens there at the start"
    if cfg.physics.wall_model == "mirror":
        return (f"its particles start {2 * gap:.2f} dx from their own mirror images"
                + (", inside the backstop spring" if gap < cfg.walls.mirror_contact else ""))
    return (f"the penalty spring (walls.contact = {cfg.walls.contact:g} dx) pushes it from the start"
            if gap < cfg.walls.contact else "it starts nearer the wall than the lattice spacing")


def _fit_hint(cfg, name: str) -> str:
    """The domain.length that moves the wall x = L to dx / 2 from the last column (none for x = 0)."""
    if name != "x_max":
        return ""
    fits = f"; domain.length = {fitted_length(cfg.domain.length, cfg.dx):.7g} m fits this lattice"
    if problem := fit_length_problem(cfg):
        return f"{fits}, but domain.fit_length = true cannot set it here: {problem}"
    return f"{fits} (domain.fit_length = true sets it)"


def fit_length_problem(cfg) -> str | None:
    """Why ``domain.fit_length = true`` would refuse this case (a block ending short of L but past the fitted
    length: fitting moves only the blocks that end at L), or None."""
    try:
        cfg.with_fit_length()
    except ConfigError as exc:
        return str(exc)
    return None
