"""The frozen configuration tree: TOML loading, ``extends``, ``--set``, writing.

Every key has exactly one documented default, in :data:`distsph.schema.SCHEMA`.
A case file (TOML, data only: nothing in it is executed) names only what
differs from the defaults; ``extends = "other.toml"`` (a path relative to the
file) takes another case as the base, and ``--set section.key=value``
overrides come last. Unknown keys and out-of-range values raise
:class:`ConfigError` (from :func:`distsph.schema.validate`), whose message
names the key and the allowed range; the CLI turns it into exit status 2
before anything is written.

Units are SI throughout (m, s, kg). The derived quantities (``dx``, ``h``,
``c_s``, the slab width) are computed by :class:`Config` properties from
SCHEME.md's formulas, never stored twice.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

from .schema import SCHEMA, ConfigError, deepcopy, describe_schema, toml_value, validate

__all__ = ["Config", "ConfigError", "Section", "config_from_dict", "describe_schema", "dumps_toml", "load_case",
           "validate"]


class Section:
    """An immutable attribute view of one configuration table."""

    def __init__(self, name: str, values: dict):
        object.__setattr__(self, "_name", name)
        object.__setattr__(self, "_values", dict(values))

    def __getattr__(self, key):
        try:
            return self._values[key]
        except KeyError as exc:
            raise AttributeError(f"{self._name}.{key}") from exc

    def __setattr__(self, key, value):
        raise AttributeError("configuration is frozen")

    def as_dict(self) -> dict:
        return dict(self._values)


class Config:
    """The resolved, validated, frozen case. Sections are attributes."""

    def __init__(self, tree: dict, case_tree: dict | None = None):
        self._tree = tree
        self._case_tree = tree if case_tree is None else case_tree  # before domain.fit_length (_fitted)
        for name in SCHEMA:
            object.__setattr__(self, name, Section(name, tree[name]))
        self.fluid = tuple(Section("fluid", b) for b in tree["fluid"])

    def as_dict(self) -> dict:
        return {k: (dict(v) if isinstance(v, dict) else [dict(b) for b in v]) for k, v in self._tree.items()}

    # Derived quantities (SCHEME.md, notation) -------------------------------------
    @property
    def dim(self) -> int:
        """Spatial dimension: 3 (quasi-2D slab) or 2 (x-z plane)."""
        return self.domain.dimension

    @property
    def dx(self) -> float:
        """Lattice spacing [m]: N particles in the support, (4 pi delta^3 / (3 N))^(1/3) in 3D,
        (pi delta^2 / N)^(1/2) in 2D (N = 20 in 2D gives a dx 1.3 % coarser than N = 70 in 3D; 20.5 matches)."""
        d, n = self.resolution.delta, self.resolution.neighbours
        if self.dim == 2:
            return math.sqrt(math.pi * d**2 / n)
        return (4.0 * math.pi * d**3 / (3.0 * n)) ** (1.0 / 3.0)

    @property
    def cell_volume(self) -> float:
        """Lattice cell volume dx^3 [m^3] in 3D, area dx^2 [m^2] in 2D (mass = rho * this)."""
        return self.dx**self.dim

    @property
    def h(self) -> float:
        """Smoothing length h = delta / support [m]."""
        return self.resolution.delta / self.resolution.support

    @property
    def sound_speed(self) -> float:
        """c_s = sqrt(g H) / M [m/s], unless ``physics.sound_speed`` sets it."""
        if self.physics.sound_speed > 0:
            return self.physics.sound_speed
        return math.sqrt(self.physics.gravity * self.physics.depth) / self.physics.mach

    @property
    def still_water_dt(self) -> float:
        """The step of fluid at rest, cfl h / c_s [s] (SCHEME.md's cost model; ``time.dt_min_ratio``'s unit)."""
        return self.time.cfl * self.h / self.sound_speed

    @property
    def closing_eta2(self) -> float:
        """eta^2 of the step's closing term, ``time.closing_softening`` h^2 [m^2] (timestep.py)."""
        return self.time.closing_softening * self.h**2

    @property
    def sample_cell(self) -> float:
        """Width of the surface sampling cells [m]: ``output.sample_cell``, or delta where it is 0 (sampling.py)."""
        return self.output.sample_cell or self.resolution.delta

    @property
    def wall_contact(self) -> float:
        """Contact distance d_c [m] of the penalty spring (walls.py): ``walls.contact`` dx with the penalty
        walls, ``walls.mirror_contact`` dx (the backstop; 0: none) with mirrored walls."""
        mirrored = self.physics.wall_model == "mirror"
        return (self.walls.mirror_contact if mirrored else self.walls.contact) * self.dx

    def advisories(self) -> list[str]:
        """Settings that run but are measured to go wrong, each with what was seen (logged at start-up)."""
        phys = self.physics
        notes = []
        if phys.density_diffusion == "molteni" and phys.walls and phys.wall_model == "penalty":
            notes.append('physics.density_diffusion = "molteni" with penalty walls drains the density beside '
                         "the walls (no gradient correction, no images): it pressed two particles together and "
                         "collapsed the step of the 2D solitary wave at t = 3 to 4 s (docs/tradeoffs.md); "
                         'prefer physics.wall_model = "mirror" or density_diffusion = "renormalized"')
        if phys.walls and phys.wall_model == "mirror" and self.wall_contact == 0.0:
            notes.append('physics.wall_model = "mirror" with walls.mirror_contact = 0 (no backstop) lets a particle '
                         "where the free surface meets a wall be drawn onto its own mirror image (nothing pushes "
                         "it back at contact): it collapsed the step of the 2D dam break at the right-hand wall, "
                         'at delta = 20 mm with physics.density_diffusion = "off" (t = 0.29 s) and at 15 mm with '
                         "the renormalised diffusion (t = 0.92 s; docs/tradeoffs.md); keep the default 0.15")
        notes += self._unused_keys()
        # penalty walls ran at h/dx 0.84 and collapsed at 1.19; 1.03 was not measured
        if phys.walls and phys.wall_model == "penalty" and self.h / self.dx > 1.1:
            notes.append(f"h/dx = {self.h / self.dx:.2f} (resolution.neighbours = {self.resolution.neighbours}) with "
                         'physics.wall_model = "penalty": a wall cuts the wider support and a particle pair closes '
                         "in the layer beside it; the 2D solitary wave collapsed its step at h/dx = 1.19 "
                         "(t = 0.26 s) and 1.46 (t = 0.12 s), docs/results/wide_kernel/; "
                         'use physics.wall_model = "mirror" with a wide kernel')
        out = self.output
        if not out.hdf5 and (out.sample_interval > 0 or out.gauges):
            notes.append("output.hdf5 = false: the surface samples and wave gauges are written only to run.h5, so "
                         "this run keeps none (distsph analyze needs them); set output.sample_interval = 0 and "
                         "output.gauges = [] to say so, or output.hdf5 = true")
        for key, what in (("interval", "snapshots only at t = 0 and at its end"),
                          ("sample_interval", "surface samples only at t = 0"),
                          ("checkpoint_interval", "no interval checkpoint (only output.checkpoint_wall's "
                           "and the one at its end)")):
            every = getattr(out, key)
            if every > self.time.end:
                notes.append(f"output.{key} = {every:g} s is longer than time.end = {self.time.end:g} s: the run "
                             f"writes {what}")
        from .case_notes import lattice_notes  # it reads the config: imported here, not at the top
        return notes + lattice_notes(self)

    def _unused_keys(self) -> list[str]:
        """A key set off its default that this case does not read, or a term set to zero (not run)."""
        phys, notes = self.physics, []

        def changed(section: str, key: str) -> bool:
            return getattr(getattr(self, section), key) != SCHEMA[section][key].default

        unused = [("physics", "alpha", phys.viscosity == "off", 'physics.viscosity is "off"'),
                  ("physics", "xi", phys.density_diffusion == "off", 'physics.density_diffusion is "off"'),
                  ("physics", "mach", phys.sound_speed > 0, "physics.sound_speed > 0 sets c_s"),
                  ("walls", "contact", phys.wall_model == "mirror",
                   'with physics.wall_model = "mirror" the backstop is walls.mirror_contact'),
                  ("walls", "stiffness", not phys.walls or self.wall_contact == 0, "no penalty spring acts"),
                  ("walls", "damping", not phys.walls or self.wall_contact == 0, "no penalty spring acts")]
        notes += [f"{section}.{key} = {getattr(getattr(self, section), key):g} has no effect: {why}"
                  for section, key, idle, why in unused if idle and changed(section, key)]
        if phys.density_diffusion != "off" and phys.xi == 0:
            notes.append(f'physics.xi = 0: the density diffusion term is zero, so it is not run (as with '
                         f'physics.density_diffusion = "off"; the case says "{phys.density_diffusion}")')
        if self.output.gauges and self.output.sample_interval == 0:
            notes.append("output.gauges are read on the sample clock, which output.sample_interval = 0 turns off: "
                         "this run records no gauge")
        return notes

    @property
    def asked_fluid(self) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """Each fluid block's (x, z) ranges [m] as the case asks, before domain.fit_length moved an end to the
        fitted L (a config read back from a fitted run's config.toml knows only the fitted ones)."""
        return [(tuple(b["x"]), tuple(b["z"])) for b in self._case_tree["fluid"]]

    @property
    def width(self) -> float:
        """Spanwise (periodic) width W_y = n_y dx [m]; 0 in 2D."""
        return 0.0 if self.dim == 2 else self.domain.n_y * self.dx

    def to_toml(self) -> str:
        return dumps_toml(self.as_dict())

    def with_fit_length(self) -> "Config":
        """This case with ``domain.fit_length = true`` (a ConfigError where the fitted length does not hold it)."""
        tree = deepcopy(self._case_tree)
        tree.setdefault("domain", {})["fit_length"] = True
        return config_from_dict(tree)

    def at_delta(self, delta: float) -> "Config":
        """This case at another ``resolution.delta`` [m] (distsph info's same fill), fitted anew where
        ``domain.fit_length`` asks: from the length the case gave, as a run at that delta would be. A config
        read back from a fitted run's config.toml only knows the fitted length, and fits from that."""
        tree = deepcopy(self._case_tree)
        tree["resolution"]["delta"] = delta
        return config_from_dict(tree)


# Loading ------------------------------------------------------------------------


def load_case(path: str | Path, overrides: list[str] | None = None) -> Config:
    """Read a case file (following ``extends``), apply ``key=value`` overrides, validate."""
    raw = _read_with_extends(Path(path), seen=())
    for item in overrides or []:
        _apply_override(raw, item)
    return _filled(_fitted(validate(raw)))


def load_case_text(text: str, overrides: list[str] | None = None, where: str = "case") -> Config:
    """A resolved case held as text (a checkpoint's ``config_toml``: no ``extends``), with overrides."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where}: not valid TOML: {exc}") from None
    for item in overrides or []:
        _apply_override(raw, item)
    return _filled(_fitted(validate(raw)))


def config_from_dict(raw: dict) -> Config:
    """Validate an in-memory tree (tests, studies)."""
    return _filled(_fitted(validate(deepcopy(raw))))


def _filled(cfg: Config) -> Config:
    """The Config, once every fluid block holds a lattice point (geometry.check_fills: an empty block divided
    by zero in the start-up notes, or ran into a non-finite first step)."""
    from .geometry import check_fills  # geometry reads the config: imported here, not at the top
    check_fills(cfg)
    return cfg


def _fitted(tree: dict) -> Config:
    """The Config, with ``domain.fit_length``: L and the block ends at L moved to the length that fits.

    The lattice keeps the columns whose centres (i + 1/2) dx lie in a block, so the last one sits 0 to
    1 dx from the wall x = L; at 0.90 dx instead of 0.43 dx the dam-break wave came out 2.8 % lower
    (docs/results/wide_kernel/ section 24). Fitting moves the wall by under dx/2 and keeps every particle;
    a fitted tree fits again unchanged (the run's written config.toml, a restart).
    """
    cfg = Config(tree)
    if not cfg.domain.fit_length:
        return cfg
    from .geometry import fitted_length  # geometry reads the config: imported here, not at the top
    old = cfg.domain.length
    new = fitted_length(old, cfg.dx)
    fitted = deepcopy(tree)
    fitted["domain"]["length"] = new
    for block in fitted["fluid"]:
        if abs(block["x"][1] - old) <= 1e-9 * old:
            block["x"] = [block["x"][0], new]
    try:
        return Config(validate(fitted), case_tree=tree)
    except ConfigError as exc:
        raise ConfigError(f"domain.fit_length: the fitted domain.length = {new:.7g} m (from {old:g} m) "
                          f"does not hold the case: {exc}") from None


def _read_with_extends(path: Path, seen: tuple) -> dict:
    if not path.is_file():
        raise ConfigError(f"case file not found: {path}")
    if path.resolve() in seen:
        raise ConfigError(f"extends: cycle through {path}")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    base_name = data.pop("extends", None)
    if base_name is None:
        return data
    if not isinstance(base_name, str):
        raise ConfigError(f"{path}: extends must be a file name (string), got {base_name!r}")
    base_path = path.parent / base_name
    if not base_path.is_file():  # named with the file that extends it (relative to that file's folder)
        what = "a folder" if base_path.is_dir() else "not found"
        raise ConfigError(f"{path}: extends = {base_name!r}, and {base_path} is {what} (a case file's path, "
                          "relative to the folder of the file that extends it)")
    base = _read_with_extends(base_path, seen + (path.resolve(),))
    return _merge(base, data)


def _merge(base: dict, top: dict) -> dict:
    out = deepcopy(base)
    for key, value in top.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = deepcopy(value)
    return out


BLOCK_SECTIONS = ("fluid",)
"""The case's arrays of tables (``[[fluid]]``), whose blocks ``--set`` numbers from 0; every other list is a value."""


def _apply_override(raw: dict, item: str) -> None:
    """Apply one ``--set a.b=value``; the value is read as TOML, else as the string it spells, without the
    spaces around it (a string with them is quoted: ``--set 'case.name=" abc"'``)."""
    if "=" not in item:
        raise ConfigError(f"--set {item!r}: expected key=value")
    key, text = item.split("=", 1)
    if "[" in key:  # fluid[1].z: a block is numbered as a key part
        raise ConfigError(f"--set {key.strip()}: name a block's key as fluid.N.key, N counted from 0 "
                          f"(e.g. fluid.1.z=[0.0, 0.17])")
    parts = key.strip().split(".")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError as exc:
        if text.strip()[:1] in ('"', "'", "[", "{"):  # meant as TOML: as a string, runs/"abc was a folder
            why = str(exc).split(" (at ")[0]  # its line and column count the 'v = ' put before the value
            raise ConfigError(f"--set {key.strip()}: {text.strip()!r} is not a TOML value ({why}); a string that "
                              f"starts so is quoted whole, in the shell's quotes too: --set '{key.strip()}=\"...\"'"
                              ) from None
        value = text.strip()  # a bare word: the string it spells (case.name=abc; " abc" of case.name= abc too)
    node = raw
    for depth, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ConfigError(f"--set {key.strip()}: no block {part} (have {len(node)})")
            node = node[int(part)]
        else:
            node = node.setdefault(part, {})
        blocks = depth == 0 and part in BLOCK_SECTIONS and isinstance(node, list)
        if not (isinstance(node, dict) or blocks):  # time.end.x: a key below a value
            above = ".".join(parts[:depth + 1])
            raise ConfigError(f"--set {key.strip()}: {above} is a value ({node!r}), not a section with keys")
    last = parts[-1]
    if isinstance(node, list):
        head, name = ".".join(parts[:-1]), "KEY" if last.isdigit() else last
        raise ConfigError(f"--set {key.strip()}: name a key inside the block, {head}.N.{name} (N counted from 0, "
                          f"have {len(node)})")
    node[last] = value


# Writing ------------------------------------------------------------------------


def dumps_toml(tree: dict) -> str:
    """Serialise the resolved tree (tables, arrays of tables, scalars, flat lists)."""
    lines = []
    for section, body in tree.items():
        if isinstance(body, list):
            for block in body:
                lines.append(f"\n[[{section}]]")
                lines += [f"{k} = {toml_value(v)}" for k, v in block.items()]
        else:
            lines.append(f"\n[{section}]")
            lines += [f"{k} = {toml_value(v)}" for k, v in body.items()]
    return "\n".join(lines).lstrip() + "\n"
