"""The fields of a run's JSON summary that measuring a run (:mod:`report`) and re-measuring an earlier
summary (:mod:`summaries`) both build, and the checks both make of the column and the stretch.

- :func:`speed_fields`: sigma_II, the RMS against c1 and the run's own solitary-wave law, amplitude and speed
  ranges and the per-sample deviations, from a speed series (wave.SpeedSeries);
- :func:`law_fields`: the part of them that comes from the law alone (also filled into older summaries);
- :func:`stretch_interval`: the stretch (metres from x = L) as an x interval, checked against the tank;
- :func:`check_column_side`: a dam-break column in the left-hand half refused by name;
- :func:`back_wall_gap`, :func:`clean` (JSON types), :func:`unique_name` (one name per run in a series).

Units SI; NaN becomes None in the JSON (:func:`clean`).
"""

from __future__ import annotations

import logging
import math

import numpy as np

from ..geometry import end_gap
from . import wave
from .messages import fast_count

log = logging.getLogger(__name__)


def check_column_side(name: str, span, length: float) -> None:
    """A ConfigError unless the dam-break column's x range ``span`` [m] (None: no column) stands in the
    right-hand half of the ``length`` [m] tank.

    Every measure here follows a wave travelling towards -x from a column at x = L (cases/solitary_base.toml):
    the still level leaves out the cells beside x = L, the stretch is counted from x = L and speeds towards
    -x are the positive ones. A column at x = 0 sends its wave towards +x, which would be measured as noise
    with a warning, so it is refused by name, with the mirrored case that analyze can measure.
    """
    if span is None or sum(span) >= length:  # its middle in the right-hand half
        return
    from ..schema import ConfigError

    raise ConfigError(f"analyze {name}: its dam-break column (the tallest [[fluid]] block, x = [{span[0]:g}, "
                      f"{span[1]:g}] m) stands in the left-hand half of the {length:g} m tank; analyze measures "
                      "a wave that runs towards x = 0 from a column at the right-hand end x = L, as in "
                      "cases/solitary_base.toml: mirror the case (each block's x = [a, b] becomes "
                      "[L - b, L - a], each gauge x becomes L - x) and run it again")


def stretch_interval(length: float, stretch) -> tuple[float, float]:
    """The stretch (far, near) [m from x = L] as an x interval [m], checked against the tank; None: the
    paper's in a tank at least its 10 m channel's length, else its proportions (wave.default_stretch), said
    in the log."""
    if stretch is None:
        stretch = wave.default_stretch(length)
        if stretch != wave.PAPER_STRETCH:
            log.info("the %g m tank is shorter than the paper's %g m channel: measuring its stretch (%g to %g m "
                     "from x = L) in proportion, %.4g to %.4g m (--stretch sets another)", length,
                     wave.PAPER_CHANNEL, *wave.PAPER_STRETCH, *stretch)
    far, near = (float(v) for v in stretch)
    if not 0.0 <= near < far <= length:
        from ..schema import ConfigError

        raise ConfigError(f"--stretch {far:g} {near:g} (FAR NEAR, metres from the right-hand end): need "
                          f"0 <= NEAR < FAR <= L = {length:g} m, this run's tank length (this tank's default, "
                          "the paper's 9 and 4 m of its 10 m channel or their proportions in a shorter tank: "
                          "--stretch {:.4g} {:.4g})".format(*wave.default_stretch(length)))
    return (length - far, length - near)


def back_wall_gap(s: dict) -> float | None:
    """How far [dx] the run's last lattice column sits from the wall x = L (None without length and dx).

    Computed from the summary's ``length`` and ``dx`` (geometry.end_gap), so older summaries have it too:
    the column's, where it stands at the right-hand end, as in every solitary case (solitary_base.toml).
    One dam break keeps it (acceptance.GAP_TOL; docs/results/wide_kernel/ section 24).
    """
    length, dx = s.get("length"), s.get("dx")
    return None if not length or not dx else float(end_gap(length, dx))


def speed_fields(s, depth: float, c0: float, model: str | None) -> dict:
    """The summary's fields that come from a speed series ``s`` (wave.SpeedSeries).

    ``depth`` [m], ``c0`` [m/s]; ``model`` (SPH, SGN) picks the solitary-wave law
    of ``rms_soliton`` (wave.soliton_law).
    """
    a_h = s.A / depth
    law, per_sample = law_fields(s.c, s.A, depth, c0, model)
    return {"n_speeds": int(s.t.size), "n_speeds_reversed": s.reversed, "n_speeds_fast": fast_count(s, c0),
            "resample": s.resample,
            "sigma_II": wave.sigma_II(s.c, s.A, depth, c0), "rms_c1": wave.rms_c1(s.c, s.A, depth, c0), **law,
            "mean_A_over_H": _mean(a_h), "A_over_H_range": _range(a_h),
            "speed_range_m_s": _range(s.c), "c_over_c0_range": _range(s.c / c0),
            "mean_abs_c1_minus_c2_over_c0": _mean(np.abs(wave.c1(a_h, c0) - wave.c2(a_h, c0)) / c0),
            "speeds": {"t_s": s.t.tolist(), "c_m_s": s.c.tolist(), "A_m": s.A.tolist(),
                       "c_minus_c2_over_c2": wave.deviation_from_c2(s.c, s.A, depth, c0).tolist(),
                       "c_minus_cs_over_cs": per_sample}}


def law_fields(c, A, depth: float, c0: float, model: str | None) -> tuple[dict, list]:
    """({soliton_law, rms_soliton, mean_abs_cs_minus_c2_over_c0}, per-sample (c - c_s)/c_s) against
    ``model``'s own solitary-wave law c_s; the mean is the law's own distance from c2 over the amplitudes."""
    name, law = wave.soliton_law(model)
    a_h = np.asarray(A, dtype=float) / depth
    return ({"soliton_law": name, "rms_soliton": wave.rms_soliton(c, A, depth, c0, model),
             "mean_abs_cs_minus_c2_over_c0": _mean(np.abs(law(a_h, c0) - wave.c2(a_h, c0)) / c0)},
            wave.deviation_from_soliton(c, A, depth, c0, model).tolist())


def _mean(v) -> float:
    return float(np.mean(v)) if np.size(v) else float("nan")


def _range(v) -> list:
    return [float(np.min(v)), float(np.max(v))] if np.size(v) else [None, None]


def clean(value):
    """NaN/inf to None, numpy scalars and tuples to plain JSON types."""
    if isinstance(value, dict):
        return {k: clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean(v) for v in value]
    if isinstance(value, (np.generic,)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def unique_name(name: str, taken: list) -> str:
    """``name``, or ``name_2``, ``name_3``... where it is ``taken`` already (two runs of one name in a series)."""
    n, candidate = 2, name
    while candidate in taken:
        candidate, n = f"{name}_{n}", n + 1
    return candidate
