"""Study specs: loading, validation and the points of a sweep (the package docstring describes the spec)."""

from __future__ import annotations

import itertools
import math
import sys
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..analysis.wave import PAPER_STRETCH, default_stretch
from ..config import ConfigError, load_case
from ..decomp.balance import rank_count_problem
from ..schema import Key, check_value, toml_value



PACKAGE_ROOT = Path(__file__).resolve().parents[2]
"""The checkout (or site-packages folder) that holds the distsph package."""

METRICS = {
    "still_water": ("p_err_max", "p_err_rms", "vmax_over_c0", "energy_drift", "mass_drift", "density_drift"),
    "solitary": ("sigma_II", "rms_c1", "n_speeds", "n_speeds_fast", "mean_A_over_H"),
}
"""The metric columns of each metric kind; the first is the default Pareto error."""

ERRORS = {
    "still_water": METRICS["still_water"],
    "solitary": ("sigma_II", "rms_c1", "n_speeds_fast"),
}
"""The columns that may be the Pareto error: those where a smaller magnitude is better (pareto_front minimises
|error|). Not n_speeds (more measured speeds are better) nor mean_A_over_H (a wave height, not an error)."""

SPEC_KEYS = {
    "name": Key("", str, "study name: a folder name, without '/' or '\\', not '.' or '..' (default: the spec "
                "file's stem)"),
    "description": Key("", str, "free text"),
    "case": Key("", str, "case TOML, relative to the spec file (required)"),
    "ranks": Key(1, int, "MPI ranks per run", 1, 4096),
    "device": Key("auto", str, "device of every run (distsph run --device)", choices=("auto", "cpu", "cuda")),
    "out": Key("", str, "study folder, relative to the working directory (default studies/<name>)"),
    "metric": Key("", str, "what is measured (required)", choices=tuple(METRICS)),
    "mode": Key("grid", str, "grid: all combinations; axis: one axis at a time about the first values",
                choices=("grid", "axis")),
    "cost": Key("particle_steps", str, "Pareto abscissa", choices=("particle_steps", "wall_time")),
    "error": Key("", str, "Pareto ordinate: a metric column where smaller |value| is better (ERRORS; default: "
                 "the metric's first)"),
    "timeout_s": Key(0.0, float, "SIGTERM a run after this wall time [s]; soft: a run in its loop ends after its "
                     "step in progress (the first compiles the kernels) and checkpoints; 0: no limit", 0.0, 1e7),
    "stretch": Key([], list, "solitary metric only: where the speeds are measured, [FAR, NEAR] metres from the "
                   "right-hand end x = L (distsph analyze --stretch; [] or absent: the paper's 9 to 4 m, or its "
                   "proportions 0.9 L to 0.4 L in a tank shorter than its 10 m channel)"),
}
TABLE_KEYS = ("axes", "set")
COST_COLUMNS = {"particle_steps": "particle_steps", "wall_time": "run_wall_s"}


# --------------------------------------------------------------------------- the spec


@dataclass(frozen=True)
class Point:
    """One run of the study: its number and the axis values it takes."""

    index: int
    values: dict

    @property
    def name(self) -> str:
        return f"point_{self.index}"


@dataclass(frozen=True)
class StudySpec:
    """A validated study spec (paths resolved)."""

    path: Path
    name: str
    case: Path
    ranks: int
    device: str
    out: Path
    metric: str
    mode: str
    cost: str
    error: str
    timeout_s: float
    axes: dict
    common: tuple
    stretch: tuple | None = None
    points: tuple = field(default=())

    def overrides(self, point: Point) -> list[str]:
        """The ``--set`` items of one point: the common ones, then its axis values."""
        return list(self.common) + [f"{k}={toml_value(v)}" for k, v in point.values.items()]


def load_spec(path, out=None) -> StudySpec:
    """Read and check a study spec; ``out`` replaces its ``out`` key. Raises ConfigError."""
    path = Path(path)
    raw = _read_toml(path)
    where = f"study spec {path}"
    unknown = sorted(set(raw) - set(SPEC_KEYS) - set(TABLE_KEYS))
    if unknown:
        raise ConfigError(f"{where}: unknown key '{unknown[0]}' "
                          f"(allowed: {', '.join(list(SPEC_KEYS) + list(TABLE_KEYS))})")
    missing = [k for k in ("case", "metric") if not raw.get(k)]  # before their values are checked
    if missing:
        raise ConfigError(f"{where}: {' and '.join(repr(k) for k in missing)} "
                          f"{'is' if len(missing) == 1 else 'are'} required (metric: one of {', '.join(METRICS)})")
    v = {k: _spec_value(where, k, spec, raw.get(k, spec.default)) for k, spec in SPEC_KEYS.items()}
    axes, common = _axes(where, raw.get("axes")), _common(where, raw.get("set", {}))
    _check_tables(where, axes, common)
    name = _check_name(where, v["name"] or path.stem, bool(v["name"]))
    spec = StudySpec(path=path, name=name, case=(path.parent / v["case"]).resolve(), ranks=v["ranks"],
                     device=v["device"], out=Path(out or v["out"] or Path("studies") / name),
                     metric=v["metric"], mode=v["mode"], cost=v["cost"],
                     error=_error_column(where, v["metric"], v["error"]), timeout_s=v["timeout_s"],
                     axes=axes, common=tuple(f"{k}={toml_value(x)}" for k, x in common.items()),
                     stretch=_stretch(where, v["metric"], v["stretch"]))
    spec = _with_points(spec)
    _check_launcher(where, spec.ranks)
    return spec


def _check_name(where: str, name: str, given: bool) -> str:
    """The study's name as one folder name: the default out is studies/NAME, which '/', '\\', '.' or '..' would
    put elsewhere ("../../x" left studies/), as case.name is checked for runs/NAME."""
    if name in (".", "..") or "/" in name or "\\" in name:
        said = f"'name' = {name!r}" if given else f"'name' (the spec file's stem, {name!r})"
        raise ConfigError(f"{where}: {said}: must be a folder name, without '/' or '\\' and not '.' or '..' "
                          "(the study goes to studies/NAME unless 'out' says otherwise)")
    return name


def _stretch(where: str, metric: str, value: list) -> tuple[float, float] | None:
    """[FAR, NEAR] as two finite numbers with 0 <= NEAR < FAR [m], each point's tank checked later; [] is None
    (analyze's default: wave.default_stretch of each point's tank). Only the solitary metric measures in it:
    given to another, it would be ignored without a word."""
    if value == []:
        return None
    ok = (len(value) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
          and all(math.isfinite(v) for v in value) and 0.0 <= value[1] < value[0])
    if not ok:
        raise ConfigError(f"{where}: 'stretch' = {value!r}: need [FAR, NEAR], two numbers with 0 <= NEAR < FAR "
                          f"(metres from the right-hand end; the paper's {list(PAPER_STRETCH)})")
    if metric != "solitary":
        raise ConfigError(f"{where}: 'stretch' = {value!r} is for metric = 'solitary' only (the {metric!r} "
                          "metric does not use it): remove it")
    return float(value[0]), float(value[1])


def _read_toml(path: Path) -> dict:
    if not path.is_file():
        raise ConfigError(f"study spec not found: {path}")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None


def _spec_value(where: str, key: str, spec: Key, value):
    try:
        return check_value(key, spec, value)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _flatten(table: dict, prefix: str = "", where: str = "study spec") -> dict:
    """Nested tables to dotted keys: {"time": {"end": 1}} -> {"time.end": 1}; a key given both ways (a quoted
    "time.end" beside [set.time] end) is a ConfigError, not one of them silently dropped."""
    out = {}
    for key, value in table.items():
        items = _flatten(value, f"{prefix}{key}.", where) if isinstance(value, dict) else {f"{prefix}{key}": value}
        for name, item in items.items():
            if name in out:
                raise ConfigError(f"{where}: '{name}' is given twice (as a quoted dotted key and in a nested "
                                  "table): keep one")
            out[name] = item
    return out


def _axes(where: str, table) -> dict:
    """[axes]: dotted case key -> non-empty list of distinct values."""
    if not isinstance(table, dict) or not table:
        raise ConfigError(f"{where}: '[axes]' is required: case key -> list of values")
    axes = _flatten(table, where=where)
    for key, values in axes.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{where}: axes '{key}' must be a non-empty list of values, got {values!r}")
        if any(values.count(x) > 1 for x in values):
            raise ConfigError(f"{where}: axes '{key}' = {values!r}: values must be distinct")
    return axes


def _common(where: str, table) -> dict:
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: 'set' must be a table of case key = value")
    return _flatten(table, where=where)


def _check_tables(where: str, axes: dict, common: dict) -> None:
    for key in list(axes) + list(common):
        if key == "numerics.device":
            raise ConfigError(f"{where}: '{key}': use the spec's 'device' key")
        if key in axes and key in common:
            raise ConfigError(f"{where}: '{key}' is both in [axes] and in [set]")
    for key, value in list(axes.items()) + list(common.items()):
        for item in value if key in axes else [value]:
            try:
                toml_value(item)
            except TypeError:
                raise ConfigError(f"{where}: '{key}' = {item!r}: not a plain TOML value") from None


def _error_column(where: str, metric: str, error: str) -> str:
    """The Pareto error column: one of ERRORS[metric], where a smaller |value| is better (the front minimises
    it, so a column where higher is better would mark the worst points)."""
    columns = ERRORS[metric]
    if error and error not in columns:
        why = (": a column where a higher value is not worse, and the Pareto front minimises |error|"
               if error in METRICS[metric] else "")
        raise ConfigError(f"{where}: 'error' = {error!r} is not allowed for metric {metric!r}{why} "
                          f"(choose from {', '.join(map(repr, columns))})")
    return error or columns[0]


def _check_launcher(where: str, ranks: int) -> None:
    if ranks > 1 and not mpiexec().exists():
        raise ConfigError(f"{where}: 'ranks' = {ranks} needs {mpiexec()}, which does not exist")


def mpiexec() -> Path:
    """The launcher next to sys.executable (the MPI that mpi4py uses)."""
    return Path(sys.executable).parent / "mpiexec"


def launcher() -> list[str]:
    """``mpiexec`` next to sys.executable (the project's MPICH wheel), else the machine's Open MPI ``mpirun``
    (as root, more ranks than cores: the GPU machine's mpi4py is linked to it)."""
    exe = mpiexec()
    return [str(exe)] if exe.exists() else ["mpirun", "--allow-run-as-root", "--oversubscribe"]


def make_points(axes: dict, mode: str) -> list[Point]:
    """grid: every combination (first axis slowest); axis: the first values, then one axis at a time."""
    keys, lists = list(axes), list(axes.values())
    if mode == "grid":
        combos = list(itertools.product(*lists))
    else:
        base = [values[0] for values in lists]
        combos = [tuple(base)] + [tuple(base[:i] + [x] + base[i + 1:])
                                  for i, values in enumerate(lists) for x in values[1:]]
    return [Point(i, dict(zip(keys, c))) for i, c in enumerate(combos)]


def _with_points(spec: StudySpec) -> StudySpec:
    """Load the case of every point with its overrides (the check of every axis key and value)."""
    points = make_points(spec.axes, spec.mode)
    seen = {}
    for point in points:
        try:
            cfg = load_case(spec.case, spec.overrides(point) + [f'numerics.device="{spec.device}"'])
        except ConfigError as exc:
            raise ConfigError(f"study spec {spec.path}: {point.name} ({_settings_text(point)}): {exc}") from None
        _check_outputs(spec, point, cfg)
        if problem := rank_count_problem(cfg, spec.ranks):
            raise ConfigError(f"study spec {spec.path}: {point.name} ({_settings_text(point)}): 'ranks' = "
                              f"{spec.ranks}: {problem}")
        if (twin := seen.setdefault(repr(cfg.as_dict()), point)) is not point:
            raise ConfigError(f"study spec {spec.path}: {point.name} ({_settings_text(point)}) is the same run as "
                              f"{twin.name} ({_settings_text(twin)}): give each point other settings")
    return replace(spec, points=tuple(points))


def check_device(spec: StudySpec) -> None:
    """device = "cuda" where this machine has no CUDA device: every point would fail (exit 2) one by one
    (checked before running, not for --report-only, which tabulates a GPU study anywhere)."""
    from ..runtime import init_warp

    if spec.device == "cuda" and not init_warp().get_cuda_device_count():
        raise ConfigError(f"study spec {spec.path}: 'device' = 'cuda': this machine has no CUDA device "
                          "(allowed: 'auto', 'cpu', or 'cuda' where a GPU is)")


def _settings_text(point: Point) -> str:
    return ", ".join(f"{k}={toml_value(v)}" for k, v in point.values.items())


def _check_outputs(spec: StudySpec, point: Point, cfg) -> None:
    """The metric needs the HDF5 file and its snapshots (still water) or surface samples (solitary)."""
    where = f"study spec {spec.path}: {point.name}"
    if not cfg.output.hdf5:
        raise ConfigError(f"{where}: 'output.hdf5' must be true: the metrics read run.h5")
    if spec.metric == "still_water" and not 0 < cfg.output.interval <= cfg.time.end / 4:
        raise ConfigError(f"{where}: 'output.interval' = {cfg.output.interval!r} must be in "
                          f"(0, time.end/4 = {cfg.time.end / 4:g}] for the still-water metric")
    if spec.metric == "still_water":
        _check_still_water(where, spec.case, cfg)
    if spec.metric == "solitary" and cfg.output.sample_interval <= 0:
        raise ConfigError(f"{where}: 'output.sample_interval' must be > 0 for the solitary metric")
    length = cfg.domain.length
    if spec.metric == "solitary" and spec.stretch is not None and spec.stretch[0] > length:
        raise ConfigError(f"{where}: 'stretch' = [{spec.stretch[0]:g}, {spec.stretch[1]:g}] reaches past the "
                          f"tank's left wall (L = {length:g} m): FAR must be <= L (this tank's default, the paper's "
                          "9 and 4 m of its 10 m channel or their proportions in a shorter tank: stretch = "
                          "[{:.4g}, {:.4g}])".format(*default_stretch(length)))


def _check_still_water(where: str, case: Path, cfg) -> None:
    """What metrics.still_water_metrics raises on that the case already tells: one still-water level for
    p_ref = rho0 g (level - z), g > 0 (p_ref and c0 = sqrt(g H) would be 0), and a lattice point inside the
    interior filter (more than delta from x = 0, x = L, z = 0 and the level); else every point ran to no metric."""
    from ..geometry import block_lattices

    lats = block_lattices(cfg)
    levels = [lat.level for lat in lats]
    if max(levels) - min(levels) > 1e-12:
        filled = ", ".join(f"{h:.6g}" for h in levels)
        raise ConfigError(f"{where}: the still-water metric needs one still-water level, the fluid blocks of "
                          f"{case} fill {filled} m (it measures a tank at rest: one block, or blocks that fill one "
                          "level)")
    if not cfg.physics.gravity > 0:
        raise ConfigError(f"{where}: 'physics.gravity' = {cfg.physics.gravity!r}: the still-water metric needs "
                          "gravity > 0 (its reference pressure is rho0 g (level - z))")
    delta, level, length = cfg.resolution.delta, levels[0], cfg.domain.length
    if not any(_inside(lat.i0, lat.i1, lat.dx, delta, length - delta)
               and _inside(lat.k0, lat.k1, lat.dx, delta, level - delta) for lat in lats):
        raise ConfigError(f"{where}: no particle starts more than resolution.delta = {delta:g} m from the walls "
                          f"x = 0, x = L = {length:g} m, z = 0 and the level {level:.6g} m: the still-water "
                          "metric measures the pressure there (make the block deeper and wider than 2 delta plus "
                          "a layer, or use a smaller resolution.delta)")


def _inside(i0: int, i1: int, dx: float, lo: float, hi: float) -> bool:
    """Whether a lattice centre (i + 1/2) dx, i0 <= i < i1, lies strictly between lo and hi [m]."""
    centres = (np.arange(i0, i1) + 0.5) * dx
    return bool(np.any((centres > lo) & (centres < hi)))
