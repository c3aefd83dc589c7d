"""The renormalised density gradient is exact for linear fields (SCHEME.md)."""

import numpy as np
import pytest

from distsph.decomp.distributor import Distributor
from distsph.solver import Solver

from helpers import tank


@pytest.mark.parametrize("precision,tol", [("float32", 1e-5), ("float64", 1e-10)])
def test_linear_density_gradient_exact_inside_and_at_free_surface(wp, precision, tol):
    cfg = tank(domain={"length": 0.2, "n_y": 2}, physics={"walls": []}, numerics={"precision": precision},
               fluid=[{"x": [0.04, 0.16], "z": [0.02, 0.12]}])
    s = Solver(cfg, Distributor(), "cpu")
    s.populate()
    st = s.state
    n = st.n_own
    rng = np.random.default_rng(3)
    x = st["x"].numpy()[:n] + rng.uniform(-0.2, 0.2, size=(n, 3)) * cfg.dx
    slope = np.array([30.0, 0.0, -80.0])  # kg/m^4
    drho = (x - x.mean(axis=0)) @ slope
    st["x"].assign(np.concatenate([x, st["x"].numpy()[n:]]))
    st["drho"].assign(np.concatenate([drho, st["drho"].numpy()[n:]]).astype(st["drho"].dtype._type_))
    grid = s.prepare()
    s.n_fallback.zero_()
    s.gradient_pass(grid)
    grad = st["grad"].numpy()[:n]
    assert int(s.n_fallback.numpy()[0]) == 0  # corners (det 0.03) stay above the threshold
    err = np.linalg.norm(grad - slope, axis=1) / np.linalg.norm(slope)
    top = x[:, 2] > x[:, 2].max() - 0.5 * cfg.dx
    inner = np.all(np.abs(x - x.mean(axis=0)) < 0.02, axis=1)
    assert top.sum() > 10 and inner.sum() > 10
    assert err[top].max() < tol, f"free surface: {err[top].max():.2e}"
    assert err[inner].max() < tol, f"interior: {err[inner].max():.2e}"
    assert err.max() < 10 * tol


@pytest.mark.parametrize("precision,tol", [("float32", 1e-5), ("float64", 1e-10)])
def test_linear_density_gradient_exact_in_2d(wp, precision, tol):
    """The 2D mode (x-z plane): the 2x2 renormalisation, padded with M_yy = 1, is exact too."""
    cfg = tank(domain={"length": 0.2, "n_y": 1, "dimension": 2}, physics={"walls": [], "periodic": []},
               resolution={"neighbours": 20}, numerics={"precision": precision},
               fluid=[{"x": [0.04, 0.16], "z": [0.02, 0.12]}])
    s = Solver(cfg, Distributor(), "cpu")
    s.populate()
    st, n = s.state, s.state.n_own
    rng = np.random.default_rng(5)
    x = st["x"].numpy()[:n] + rng.uniform(-0.2, 0.2, size=(n, 3)) * cfg.dx * np.array([1.0, 0.0, 1.0])
    slope = np.array([30.0, 0.0, -80.0])  # kg/m^4
    drho = (x - x.mean(axis=0)) @ slope
    st["x"].assign(x)
    st["drho"].assign(drho.astype(st["drho"].dtype._type_))
    grid = s.prepare()
    s.n_fallback.zero_()
    s.gradient_pass(grid)
    grad = st["grad"].numpy()[:n]
    assert st.n_total == n and int(s.n_fallback.numpy()[0]) == 0  # no extra slots, no fallback
    err = np.linalg.norm(grad - slope, axis=1) / np.linalg.norm(slope)
    assert err.max() < 10 * tol, f"{err.max():.2e}"
    assert np.all(grad[:, 1] == 0.0)


def test_the_fallback_count_is_one_evaluations(wp):
    """An isolated particle falls back to L = I in both evaluations of a step; the diagnostic counts the
    particles (one), not the evaluations (it read 2 for one particle)."""
    cfg = tank(fluid=[{"x": [0.5, 0.51], "z": [0.5, 0.51]}],
               domain={"length": 1.0, "height": 1.0}, physics={"walls": [], "gravity": 0.0, "sound_speed": 10.0})
    s = Solver(cfg, Distributor(), "cpu")
    s.populate()
    assert s.n_global == 1
    s.step()
    assert s.diagnostics()["fallback"] == 1
