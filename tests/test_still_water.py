"""Still water (1.5 s: the start-up sloshing settles by about 0.7 s): the issue's hydrostatic
criteria, measured over the second half of the run."""

import logging

import numpy as np
import pytest

from helpers import tank
from stillwater_probe import still_water_figures

log = logging.getLogger(__name__)


@pytest.fixture(scope="module")
def figures(wp):
    cfg = tank(time={"end": 1.5})
    fig = still_water_figures(cfg)
    log.warning("still water figures: %s", fig)
    return fig


def test_interior_pressure_is_hydrostatic(figures):
    assert figures["p_err_interior"] < 0.05


def test_bottom_wall_carries_the_weight(figures):
    assert abs(figures["bottom_force_over_weight"] - 1.0) < 0.02


def test_water_stays_at_rest(figures):
    assert figures["vmax_over_c0"] < 0.10
    assert figures["ke_second"] <= 1.05 * figures["ke_first"]


def test_surface_flat_and_nothing_lost(figures):
    assert figures["surface_range_over_dx"] < 1.0
    assert figures["count_change"] == 0
    assert figures["mass_change"] < 1e-12
    assert figures["density_drift"] < 1e-3


def test_bottom_layer_pressure_is_reported(figures):
    # The penalty wall truncates the kernel at the bottom: SCHEME.md's reference
    # check saw +9 %. Report it and keep it bounded.
    assert np.isfinite(figures["p_err_bottom_layer"])
    assert abs(figures["p_err_bottom_layer"]) < 0.25
