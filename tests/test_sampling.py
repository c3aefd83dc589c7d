"""The surface sampler (sampling.py): its cell width, and the heights it reads off a still tank."""

import numpy as np
import pytest

from distsph.decomp.distributor import Distributor
from distsph.sampling import SurfaceSampler
from distsph.solver import Solver

from helpers import tank


@pytest.mark.parametrize("cell_dx", [0.0, 1.0, 2.5])
def test_sample_cell_sets_the_grid_and_heights_are_the_top_layer(wp, cell_dx):
    cfg = tank(output={"sample_cell": cell_dx * tank().dx})
    cell = cfg.sample_cell
    assert cell == (cell_dx * cfg.dx if cell_dx else cfg.resolution.delta)
    s = Solver(cfg, Distributor(), "cpu")
    s.populate()
    sampler = SurfaceSampler(cfg.domain.length, cell, cfg.dx, [0.1], "cpu")
    assert sampler.nc == int(np.ceil(cfg.domain.length / cell - 1e-9))
    np.testing.assert_allclose(np.diff(sampler.x), cell)
    height, gauges = sampler.sample(s.state, Distributor())
    top = s.state["x"].numpy()[: s.state.n_own, 2].max()
    filled = sampler.x < cfg.domain.length - cell  # a cell past the last lattice column may be empty
    np.testing.assert_allclose(height[filled], top + cfg.dx)
    assert gauges[0] == height[int(0.1 / cell)]
