"""A run's record as the analysis reads it: ``RUN_DIR/run.h5`` and its config (docs/run_layout.md).

:func:`load_run` returns plain numpy arrays and dicts; :func:`run_parameters` the
geometry and sampling [SI] the measurement needs, taken from the ``/surface``
attributes first, then the run's config, then the data. Nothing here measures
the wave: that is :mod:`report` (speeds, shape, summary) and :mod:`wave`.
"""

from __future__ import annotations

import logging
import tomllib
from pathlib import Path

import numpy as np

from . import wave

log = logging.getLogger(__name__)


def load_run(run_dir) -> dict:
    """Read ``RUN_DIR/run.h5`` into plain numpy arrays and dicts (docs/run_layout.md).

    Returns ``name``, ``dir``, ``time`` (nt,) [s], ``x`` (nc,) [m], ``height``
    (nt, nc) [m], ``surface_attrs``, ``meta`` (the /meta attributes; missing
    ones are simply absent), ``config`` (the parsed TOML from /meta/config_toml
    or ``RUN_DIR/config.toml``; {} if neither) and ``gauges`` ({x, height} or
    None).
    """
    import h5py

    from ..schema import ConfigError  # a wrong argument: exit 2 from the CLI

    from ..io.layout import run_dir_problem

    run_dir = Path(run_dir)
    path = run_dir / "run.h5"
    if problem := run_dir_problem(run_dir, ("run.h5",)):
        raise ConfigError(problem)
    with h5py.File(path, "r") as f:
        if "surface" not in f:
            raise ConfigError(f"{path}: no /surface group ({_why_unsampled(run_dir)})")
        surf = f["surface"]
        run = {"name": run_dir.resolve().name, "dir": str(run_dir),
               "time": surf["time"][()].astype(float), "x": surf["x"][()].astype(float),
               "height": surf["height"][()].astype(float), "surface_attrs": _attrs(surf),
               "meta": _attrs(f["meta"]) if "meta" in f else {}, "gauges": None}
        if "gauges" in f and "x" in f["gauges"] and "height" in f["gauges"]:
            run["gauges"] = {"x": f["gauges/x"][()].astype(float),
                             "height": f["gauges/height"][()].astype(float)}
    if run["time"].size == 0 or run["height"].shape != (run["time"].size, run["x"].size):
        why = _why_unsampled(run_dir) if run["time"].size == 0 else "/surface/height is not (time, x) shaped"
        raise ConfigError(f"{path}: no surface samples to analyse ({why})")
    run["config"] = _parse_config(run["meta"].get("config_toml"), run_dir / "config.toml")
    return run


def _why_unsampled(run_dir: Path) -> str:
    """Why a run has no surface samples: its config.toml's output.sample_interval = 0, or it stopped first."""
    from ..io.layout import output_settings

    if output_settings(run_dir).get("sample_interval") == 0:
        return ("its config.toml sets output.sample_interval = 0, sampling off: run the case with "
                "output.sample_interval > 0, the paper's 0.033 s")
    return "the run stopped before its first sample, or its samples were not written"


def _attrs(node) -> dict:
    out = {}
    for key, value in node.attrs.items():
        if isinstance(value, bytes):
            value = value.decode()
        elif isinstance(value, np.generic):
            value = value.item()
        out[key] = value
    return out


def _parse_config(text, fallback: Path) -> dict:
    if not text and fallback.is_file():
        text = fallback.read_text()
    if not text:
        return {}
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        log.warning("config TOML unreadable (%s): ignoring it", exc)
        return {}


def config_value(config: dict, section: str, key: str):
    """``config[section][key]``, None where either is missing (an older or partial record)."""
    value = config.get(section, {})
    return value.get(key) if isinstance(value, dict) else None


def _tallest(config: dict) -> dict | None:
    """The tallest [[fluid]] block of a record's config (by its level, else its top), or None."""
    blocks = [b for b in config.get("fluid", []) if isinstance(b, dict) and "z" in b]
    return max(blocks, key=lambda b: b.get("level") or b["z"][1]) if blocks else None


def _column(config: dict):
    """(height H', width d) [m] of the tallest [[fluid]] block, or (None, None)."""
    tall = _tallest(config)
    if tall is None:
        return None, None
    width = tall["x"][1] - tall["x"][0] if "x" in tall else None
    return float(tall.get("level") or tall["z"][1]), width


def column_x(config: dict) -> tuple[float, float] | None:
    """The x range [m] of the tallest [[fluid]] block, None without one or its x range."""
    tall = _tallest(config)
    return None if tall is None or "x" not in tall else (float(tall["x"][0]), float(tall["x"][1]))


def _filled_column(config: dict):
    """(height, width) [m] of the tallest block as an SPH run's lattice fills it, or (None, None).

    The lattice rounds each block to whole layers and columns of dx (at
    dx 7.93 mm the 0.17 m column fills 0.1665 m by 0.1268 m).
    ``settling.pair_with_sgn`` compares these, not the nominal H'.
    """
    from ..config import config_from_dict
    from ..geometry import tallest_block
    from ..schema import ConfigError
    try:
        cfg = config_from_dict(config)
    except ConfigError as exc:  # a record of an older schema: the nominal column stands in
        log.info("filled column not computed (%s)", exc)
        return None, None
    tall = tallest_block(cfg)
    return (None, None) if tall is None else tall[1:]


def run_parameters(run: dict) -> dict:
    """Geometry and sampling of a run [SI]: /surface attributes first, then config, then the data.

    ``column_width`` [m] is what the still level leaves out beside x = L (wave.still_level): from the
    column's left edge to x = L, or the paper's 0.13 m for a record without a column in its config."""
    a, cfg, x, t = run["surface_attrs"], run["config"], run["x"], run["time"]
    cell = float(x[1] - x[0]) if x.size > 1 else float("nan")
    t_step = float(np.median(np.diff(t))) if t.size > 1 else float("nan")
    p = {"length": a.get("length", config_value(cfg, "domain", "length") or float(x[-1] + cell / 2)),
         "delta": a.get("delta", config_value(cfg, "resolution", "delta") or cell),
         "dx": a.get("dx"),
         "t_s": a.get("sample_interval", config_value(cfg, "output", "sample_interval") or t_step),
         "g": config_value(cfg, "physics", "gravity") or wave.GRAVITY,
         "depth_nominal": a.get("depth_nominal", config_value(cfg, "physics", "depth")),
         "depth_filled": a.get("depth_filled")}
    height, width = _column(cfg)
    below = height is not None and p["depth_nominal"] is not None and height <= p["depth_nominal"]
    p["column_height"] = None if below else height
    p["column_x"] = column_x(cfg) if p["column_height"] else None
    # the still level is measured left of the column's left edge, whatever its width: a column wider than
    # half the tank (a long reservoir) was taken as 0.13 m wide, and the level over the reservoir's water
    p["column_width"] = p["length"] - p["column_x"][0] if p["column_x"] else 0.13
    if not p["column_height"]:
        p["column_filled"], p["column_width_filled"] = None, None
    elif run["meta"].get("model", "SPH") == "SGN":  # its blocks are the filled ones (reference --lattice)
        p["column_filled"], p["column_width_filled"] = height, width
    else:
        p["column_filled"], p["column_width_filled"] = _filled_column(cfg)
    if p["depth_filled"] is not None:
        p["depth"], p["depth_source"] = p["depth_filled"], "depth_filled"
    else:
        p["depth"], p["depth_source"] = p["depth_nominal"], "depth_nominal"
    return p
