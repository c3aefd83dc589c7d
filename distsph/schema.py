"""The configuration schema: every key, its one default, its range; validation.

:data:`SCHEMA` lists each section's keys (:class:`Key`: default, type,
allowed range or choices, doc string with SI units); :func:`validate` fills in
the defaults and raises :class:`ConfigError`, whose message names the bad key
and the allowed range, for an unknown key, a wrong type, a value out of range
or a combination the solver does not support (the cross checks).
:func:`describe_schema` writes the README's case-file reference from it.
Reading case files (``extends``, ``--set``) and the frozen :class:`Config`
live in :mod:`distsph.config`, which re-exports ConfigError, validate and
describe_schema.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

WALL_NAMES = ("x_min", "x_max", "z_min", "z_max")
"""The walls a case may name; y has none: it is the quasi-2D slab's periodic axis, and a 2D case has no y."""
NOT_IMPLEMENTED = {"physics.walls": (("y_min", "y_max"), "y walls are not implemented (y is the 3D slab's "
                                                         "periodic axis, and a 2D case has no y)")}
"""Values a key refuses with the reason, before its generic 'items must be from' message."""


class ConfigError(ValueError):
    """A case file or override is invalid; the message names the key."""


@dataclass(frozen=True)
class Key:
    """One configuration key: default, type, allowed range or choices, doc."""

    default: Any
    kind: type | tuple
    doc: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple | None = None
    subset_of: tuple | None = None


SCHEMA: dict[str, dict[str, Key]] = {
    "case": {
        "name": Key("case", str, "short name of the case, used for run folders"),
        "description": Key("", str, "free text"),
    },
    "domain": {
        "length": Key(2.0, float, "tank length L along x [m]; walls at x=0 and x=L", 0.0, 1e4, True),
        "height": Key(0.4, float, "top of the neighbour grid [m]; particles above are still handled", 0.0, 1e3, True),
        "n_y": Key(1, int, "spanwise lattice count; periodic slab width = n_y*dx", 1, 4096),
        "dimension": Key(3, int, "3: the paper's quasi-2D periodic slab; 2: a true x-z plane "
                         "(2D kernel, no y, masses per metre of width)", choices=(2, 3)),
        "fit_length": Key(False, bool, "move the wall x = L, and the fluid blocks that end there, by under dx/2 so "
                          "the last lattice column sits dx/2 from it, as at x = 0 (distsph info's 'wall columns')"),
    },
    "resolution": {
        "delta": Key(0.02, float, "kernel support radius delta [m]", 0.0, 1.0, True),
        "neighbours": Key(70, int, "mean neighbour count N: dx = (4 pi delta^3/(3N))^(1/3); 2D: (pi delta^2/N)^(1/2)", 8, 1000),
        "support": Key(3.0, float, "delta/h", 1.5, 5.0),
    },
    "physics": {
        "gravity": Key(9.81, float, "gravitational acceleration, along -z [m/s^2]", 0.0, 100.0),
        "rho0": Key(1000.0, float, "reference density [kg/m^3]", 0.0, 1e5, True),
        "depth": Key(0.103, float, "ambient depth H for c_s = sqrt(gH)/M [m]", 0.0, 1e3, True),
        "mach": Key(0.1, float, "Mach number M", 0.0, 1.0, True),
        "sound_speed": Key(0.0, float, "c_s [m/s] if > 0, else sqrt(g H)/M", 0.0, 1e5),
        "walls": Key(["x_min", "x_max", "z_min"], list, "walls of the box", subset_of=WALL_NAMES),
        "wall_model": Key("penalty", str, "penalty: the paper's penalty force; mirror: mirrored ghost walls "
                          "(full kernel support at the wall, free slip by reflection, hydrostatic ghost density)",
                          choices=("penalty", "mirror")),
        "periodic": Key(["y"], list, "periodic axes", subset_of=("y",)),
        "density_diffusion": Key("renormalized", str, "delta-SPH term",
                                 choices=("off", "molteni", "renormalized")),
        "xi": Key(0.1, float, "density diffusion coefficient", 0.0, 1.0),
        "viscosity": Key("off", str, "momentum viscosity: off (the paper's inviscid scheme) or artificial "
                         "(Monaghan's, approaching pairs only; viscosity.py)", choices=("off", "artificial")),
        "alpha": Key(0.01, float, "artificial viscosity coefficient alpha (nu of order alpha h c_s / 8 in 2D, "
                     "/ 10 in 3D)", 0.0, 1.0, True),
        "kernel_normalization": Key("exact", str, "C1 of the Gaussian (SCHEME.md)", choices=("exact", "paper")),
    },
    "walls": {
        "contact": Key(0.5, float, "contact distance d_c in units of dx", 0.0, 2.0, True),
        "stiffness": Key(1.0, float, "spring k in units of (c_s/dx)^2", 0.0, 100.0, True),
        "damping": Key(2.0, float, "damper c in units of sqrt(k) (2 = critical)", 0.0, 100.0),
        "mirror_contact": Key(0.15, float, "with mirrored walls: the same spring as a backstop within this "
                              "distance [dx] of a wall (0: none)", 0.0, 0.5),
    },
    "time": {
        "end": Key(1.0, float, "simulated end time [s]", 0.0, 1e5),
        "cfl": Key(0.2, float, "CFL number of the adaptive step", 0.0, 2.0, True),
        "max_steps": Key(0, int, "stop at this step number, counted from t = 0 across restarts "
                         "(0: no limit)", 0, 10**10),
        "wall_limit": Key(0.0, float, "checkpoint and stop after this much wall time [s] (0: no limit); "
                          "continue with --restart", 0.0, 1e8),
        "closing_softening": Key(0.0, float, "eta^2 / h^2 in the step's closing term h abs(v_ij . r_ij) / (r_ij^2 "
                                 "+ eta^2); 0: the paper's eq. 20 (SCHEME.md); 0.01: Monaghan's (1992), with which a "
                                 "pair pressed onto one point no longer collapses the step (timestep.py)", 0.0, 1.0),
        "dt_min_ratio": Key(1e-3, float, "stop when dt falls below this fraction of the still-water step "
                            "cfl h / c_s (a collapsed step: the run would crawl); 0: never", 0.0, 1.0),
    },
    "output": {
        "interval": Key(0.1, float, "snapshot interval (VTK, HDF5) [s]; 0: none", 0.0, 1e5),
        "sample_interval": Key(0.033, float, "surface/gauge sampling interval t_s [s]; 0: off", 0.0, 1e5),
        "sample_cell": Key(0.0, float, "width of the surface sampling cells [m]; 0: delta (the paper's); a wide "
                           "kernel's delta is coarser than the wave needs", 0.0, 1.0),
        "gauges": Key([], list, "x positions of wave gauges [m]"),
        "vtk": Key(True, bool, "write VTK pieces for ParaView"),
        "vtk_compression": Key("zlib", str, "VTK piece compression (none: 1.7x larger, 4x faster to write)",
                               choices=("zlib", "none")),
        "hdf5": Key(True, bool, "write the HDF5 run file"),
        "checkpoint_interval": Key(0.0, float, "checkpoint every this much simulated time [s]; 0: off (a run still checkpoints when it stops or ends)", 0.0, 1e5),
        "checkpoint_wall": Key(1800.0, float, "checkpoint every this much wall time [s]; 0: off (a run still checkpoints when it stops or ends)", 0.0, 1e7),
        "progress_interval": Key(5.0, float, "progress line every this much wall time [s]", 0.0, 1e5),
    },
    "numerics": {
        "precision": Key("float32", str, "arithmetic precision (positions are always float64)",
                         choices=("float32", "float64")),
        "device": Key("auto", str, "Warp device: auto picks cuda:<local rank> when present",
                      choices=("auto", "cpu", "cuda")),
        "cell_reach": Key(2, int, "neighbour stencil: cells of edge delta/reach, (2 reach + 1)^3 of them", 1, 3),
        "graph": Key(True, bool, "one rank: capture the step once and replay it (a CUDA graph on a GPU, "
                      "Warp's recorded replay on CPU); several ranks always launch eagerly"),
        "cuda_max_registers": Key(64, int, "register cap per thread of the two neighbour kernels on a GPU "
                                  "(0: the compiler's choice; fewer registers, more resident warps)", 0, 255),
        "pair_positions": Key("float64", str, "neighbour side of the pair loops: float64 positions, or positions "
                              "relative to the rank's grid origin packed with drho in the arithmetic precision "
                              "(one load per candidate; in float32 differences good to ~6e-8 of the slab's extent)",
                              choices=("float64", "relative")),
        "fast_math": Key(False, bool, "build the two neighbour kernels with nvcc's --use_fast_math on a GPU "
                         "(approximate division, sqrt and exp; its speed and accuracy: benchmarks/results/"
                         "gpu_notes.md); the CPU build ignores it"),
        "reorder_every": Key(20, int, "sort owned particles by cell every this many steps (0: never)", 0, 10**9),
        "det_threshold": Key(0.01, float, "renormalisation fallback: det(M_i) below this uses L_i = I "
                             "(a full support has det(M) ~ 1, a free surface ~ 0.5, a fluid corner 0.03-0.1)", 0.0, 1.0),
    },
    "decomp": {
        "rebalance_threshold": Key(0.2, float, "rebalance when max/mean particle count - 1 exceeds this", 0.0, 100.0),
        "rebalance_every": Key(200, int, "check the balance every this many steps (0: never)", 0, 10**9),
    },
}

FLUID_KEYS = {
    "x": "x range [x0, x1] of the block [m]",
    "z": "z range [z0, z1] of the block [m]",
    "level": "still-water level of the block for the hydrostatic start [m], above its bottom (default: top of its filled lattice; more than dx off it gets an advisory)",
    "soliton": "[x0, A]: a solitary wave of amplitude A [m] centred at x0 [m] on the block's surface, travelling "
               "towards -x (Serre-Green-Naghdi profile and depth-averaged velocity; geometry.py)",
}


# Validation ---------------------------------------------------------------------


def validate(raw: dict) -> dict:
    """Return the full tree with defaults filled in, or raise ConfigError."""
    raw = deepcopy(raw)
    unknown = set(raw) - set(SCHEMA) - {"fluid"}
    if unknown:
        name = sorted(unknown)[0]
        raise ConfigError(f"unknown section or key '{name}' (allowed: {', '.join(list(SCHEMA) + ['fluid'])})")
    tree = {}
    for section, keys in SCHEMA.items():
        given = raw.get(section, {})
        if not isinstance(given, dict):
            raise ConfigError(f"'{section}' must be a table")
        extra = set(given) - set(keys)
        if extra:
            name = sorted(extra)[0]
            raise ConfigError(f"unknown key '{section}.{name}' (allowed: {', '.join(keys)})")
        tree[section] = {k: check_value(f"{section}.{k}", spec, given.get(k, spec.default)) for k, spec in keys.items()}
    tree["fluid"] = _check_fluid(raw.get("fluid", []), tree)
    _check_cross(tree)
    return tree


def check_value(name: str, spec: Key, value):
    value = _coerce(name, spec, value)
    if spec.choices is not None and value not in spec.choices:
        raise ConfigError(f"'{name}' = {value!r} is not allowed (choose from {', '.join(map(repr, spec.choices))})")
    if spec.subset_of is not None:
        bad = [v for v in value if v not in spec.subset_of]
        refused, why = NOT_IMPLEMENTED.get(name, ((), ""))
        if any(v in refused for v in bad):
            raise ConfigError(f"'{name}' = {value!r}: {why}; choose from {', '.join(spec.subset_of)}")
        if bad:
            raise ConfigError(f"'{name}' = {value!r}: {bad[0]!r} is not allowed (choose from "
                              f"{', '.join(spec.subset_of)})")
        if len(set(value)) != len(value):
            raise ConfigError(f"'{name}' = {value!r}: items must be distinct, from {', '.join(spec.subset_of)}")
        value = [v for v in spec.subset_of if v in value]  # one order: the same walls are the same case
    if spec.lo is not None and spec.kind in (int, float):
        if value < spec.lo or (spec.lo_open and value == spec.lo) or value > spec.hi:
            left = "(" if spec.lo_open else "["
            raise ConfigError(f"'{name}' = {value!r} is out of range {left}{spec.lo}, {spec.hi}]")
    return value


def _coerce(name: str, spec: Key, value):
    kind = spec.kind
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if kind is bool and not isinstance(value, bool):
        raise ConfigError(f"'{name}' = {value!r}: expected true or false (TOML's, lower case)")
    if kind is int and (isinstance(value, bool) or not isinstance(value, int)):
        raise ConfigError(f"'{name}' = {value!r}: expected an integer")
    if kind is float and not isinstance(value, float):
        raise ConfigError(f"'{name}' = {value!r}: expected a number")
    if kind is str and not isinstance(value, str):
        raise ConfigError(f"'{name}' = {value!r}: expected a string (quoted where it reads as a number or "
                          f"boolean; with --set, inside the shell's quotes: --set '{name}=\"...\"')")
    if kind is list and not isinstance(value, list):
        raise ConfigError(f"'{name}' = {value!r}: expected a list")
    if kind is float and not math.isfinite(value):
        raise ConfigError(f"'{name}' = {value!r}: must be finite")
    return value


def _check_fluid(blocks, tree) -> list[dict]:
    if isinstance(blocks, dict):
        raise ConfigError("'fluid' is written as one table, [fluid]: write each block as [[fluid]] (double "
                          "brackets, an array of tables)")
    if not isinstance(blocks, list) or not blocks:
        got = "" if blocks in (None, []) else f" (got {blocks!r})"
        raise ConfigError(f"'fluid': at least one [[fluid]] block is required{got}")
    out = []
    for n, block in enumerate(blocks):
        name = f"fluid[{n}]"
        if not isinstance(block, dict):
            raise ConfigError(f"'{name}' must be a table")
        extra = set(block) - set(FLUID_KEYS)
        if extra:
            raise ConfigError(f"unknown key '{name}.{sorted(extra)[0]}' (allowed: {', '.join(FLUID_KEYS)})")
        clean = {}
        for axis, top in (("x", tree["domain"]["length"]), ("z", tree["domain"]["height"])):
            rng = block.get(axis)
            if (not isinstance(rng, list) or len(rng) != 2
                    or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in rng)):
                raise ConfigError(f"'{name}.{axis}' must be [lo, hi] in metres")
            lo, hi = float(rng[0]), float(rng[1])
            if not (0.0 <= lo < hi <= top):
                raise ConfigError(f"'{name}.{axis}' = {rng}: need 0 <= lo < hi <= {top}")
            clean[axis] = [lo, hi]
        level = block.get("level")
        if level is not None:
            height = tree["domain"]["height"]  # water standing above the tank's top is not in the tank
            if isinstance(level, bool) or not isinstance(level, (int, float)) or not math.isfinite(level) \
                    or not clean["z"][0] < level <= height:
                raise ConfigError(f"'{name}.level' = {level!r}: must be a height in metres above the block's "
                                  f"bottom z = {clean['z'][0]:g} m and at most domain.height = {height:g} m "
                                  "(its still-water level)")
            clean["level"] = float(level)
        if "soliton" in block:
            clean["soliton"] = _check_soliton(name, block["soliton"], clean)
        out.append(clean)
    return out


def _check_soliton(name: str, value, block: dict) -> list[float]:
    """[x0, A] of a block's solitary wave: x0 inside the block, 0 < A <= 0.6 of its depth."""
    if (not isinstance(value, list) or len(value) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise ConfigError(f"'{name}.soliton' = {value!r}: must be [x0, A] in metres")
    x0, amp = float(value[0]), float(value[1])
    depth = block.get("level", block["z"][1]) - block["z"][0]
    if not block["x"][0] <= x0 <= block["x"][1]:
        raise ConfigError(f"'{name}.soliton' x0 = {x0:g} m must lie in the block, [{block['x'][0]:g}, "
                          f"{block['x'][1]:g}] m")
    if not 0.0 < amp <= 0.6 * depth:
        raise ConfigError(f"'{name}.soliton' A = {amp:g} m is out of range (0, {0.6 * depth:g}] m "
                          f"(0.6 of the block's depth)")
    return [x0, amp]


def _check_cross(tree) -> None:
    name = tree["case"]["name"]
    if not name or name in (".", "..") or "/" in name or "\\" in name:  # runs/NAME: one folder, inside runs/
        raise ConfigError(f"'case.name' = {name!r}: must be a folder name, without '/' or '\\' "
                          "(the run goes to runs/NAME unless --out says otherwise)")
    gauges = tree["output"]["gauges"]
    length = tree["domain"]["length"]
    for g in gauges:
        if isinstance(g, bool) or not isinstance(g, (int, float)):
            raise ConfigError(f"'output.gauges' item {g!r} is not a number (x positions [m] in [0, {length}])")
        if not 0.0 <= g <= length:
            raise ConfigError(f"'output.gauges' item {g!r} is out of range [0, {length}]")
    if len(set(map(float, gauges))) < len(gauges):  # one gauge's series and plot twice, under one name
        twice = sorted({float(g) for g in gauges if list(map(float, gauges)).count(float(g)) > 1})
        raise ConfigError(f"'output.gauges' lists x = {', '.join(f'{g:g}' for g in twice)} m more than once")
    if tree["physics"]["gravity"] == 0 and tree["physics"]["sound_speed"] == 0:
        raise ConfigError("'physics.sound_speed' must be > 0 when physics.gravity = 0 (c_s = sqrt(gH)/M would be 0)")
    if tree["physics"]["kernel_normalization"] == "paper" and (tree["domain"]["dimension"] != 3
                                                                or tree["resolution"]["support"] != 3.0):
        raise ConfigError("'physics.kernel_normalization' = 'paper': the paper's C1 = pi^1.5 h^3 (1 - 10 C0) is "
                          "for the 3D kernel at delta/h = 3 (SCHEME.md); this case has domain.dimension = "
                          f"{tree['domain']['dimension']}, resolution.support = {tree['resolution']['support']:g}: "
                          "use 'exact'")
    periodic = tree["physics"]["periodic"]
    if tree["domain"]["dimension"] == 2:
        if periodic:
            raise ConfigError("'physics.periodic': a 2D case (domain.dimension = 2) has no y axis: set periodic = []")
        if tree["domain"]["n_y"] != 1:
            raise ConfigError("'domain.n_y': must be 1 in 2D (domain.dimension = 2)")
    elif "y" not in periodic:
        raise ConfigError("'physics.periodic': the quasi-2D slab needs 'y' periodic (y walls are not implemented)")


def deepcopy(v):
    """A copy of a tree of dicts and lists (the leaves are immutable)."""
    if isinstance(v, dict):
        return {k: deepcopy(x) for k, x in v.items()}
    if isinstance(v, list):
        return [deepcopy(x) for x in v]
    return v


_TOML_ESCAPES = {"\\": "\\\\", '"': '\\"', "\n": "\\n", "\t": "\\t", "\r": "\\r"}


def _toml_char(ch: str) -> str:
    """One character of a TOML basic string: a control character raw (the newline of a multi-line description) is
    not TOML, and config.toml and the checkpoints were unreadable."""
    if ch in _TOML_ESCAPES:
        return _TOML_ESCAPES[ch]
    return f"\\u{ord(ch):04x}" if ord(ch) < 0x20 or ord(ch) == 0x7F else ch


def toml_value(v) -> str:
    """One value (bool, number, string, flat list) written as TOML."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + "".join(map(_toml_char, v)) + '"'
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


def describe_schema() -> str:
    """The case-file reference as Markdown (used for the README)."""
    rows = ["| key | default | allowed | meaning |", "| --- | --- | --- | --- |"]
    for section, keys in SCHEMA.items():
        for k, spec in keys.items():
            if spec.choices:
                allowed = ", ".join(map(str, spec.choices))
            elif spec.subset_of:
                allowed = "subset of " + ", ".join(spec.subset_of)
            elif spec.lo is not None:
                allowed = f"{'(' if spec.lo_open else '['}{spec.lo}, {spec.hi}]"
            else:
                allowed = spec.kind.__name__
            rows.append(f"| `{section}.{k}` | `{toml_value(spec.default)}` | {allowed} | {spec.doc} |")
    for k, doc in FLUID_KEYS.items():
        need = "optional" if k in ("level", "soliton") else "required"
        rows.append(f"| `fluid[].{k}` | {need} | | {doc} |")
    return "\n".join(rows)
