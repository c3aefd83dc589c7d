"""Mirrored ghost walls (physics.wall_model = "mirror"): reflections, full support, still water."""

import numpy as np
import pytest

from distsph.decomp.distributor import Distributor
from distsph.mirror import reflections
from distsph.solver import ParticleLost, Solver

from helpers import tank
from stillwater_probe import still_water_figures


def test_reflections_of_the_channel():
    refl = reflections(("x_min", "x_max", "z_min"), (2.0, 0.01, 0.5), 0.02)
    assert len(refl) == 6  # identity, three walls, two bottom corners (x_min with x_max never)
    signs = {r["sign"] for r in refl}
    assert signs == {(1, 1, 1), (-1, 1, 1), (1, 1, -1), (-1, 1, -1)}
    far = [r for r in refl if r["offset"][0] == 4.0]  # x' = 2 L - x
    assert len(far) == 2 and all(r["lo"][0] == pytest.approx(1.98) for r in far)
    corner = [r for r in refl if r["sign"] == (-1, 1, -1) and r["offset"][0] == 0.0][0]
    assert corner["hi"][0] == pytest.approx(0.02) and corner["hi"][2] == pytest.approx(0.02)


def _closed_box(model, **numerics):
    """Water filling a box of 20 x 15 lattice cells walled on all four x-z sides: no free surface."""
    dx = tank().dx
    length, height = 20 * dx, 15 * dx
    return tank(domain={"length": length, "height": height, "n_y": 1},
                physics={"walls": ["x_min", "x_max", "z_min", "z_max"], "wall_model": model},
                numerics={"precision": "float64", **numerics}, fluid=[{"x": [0.0, length], "z": [0.0, height]}])


@pytest.mark.parametrize("model", ["penalty", "mirror"])
def test_mirror_gives_full_support_and_exact_gradient_at_the_walls(wp, model):
    """det(M) > 0.7 at every particle with mirrored walls (none falls back), and G is exact for the
    hydrostatic density (the ghosts extend it across every wall; a slope along a wall normal other
    than the hydrostatic one is mirrored evenly, by design); the penalty walls cut the support."""
    cfg = _closed_box(model, det_threshold=0.7)
    s = Solver(cfg, Distributor(), "cpu")
    s.populate()
    st, n = s.state, s.state.n_own
    x = st["x"].numpy()[:n]
    kappa = cfg.physics.rho0 * cfg.physics.gravity / cfg.sound_speed**2
    slope = np.array([0.0, 0.0, -kappa])  # kg/m^4
    st["drho"].assign(x @ slope + 0.3)
    grid = s.prepare()
    s.n_fallback.zero_()
    s.gradient_pass(grid)
    fallback = int(s.n_fallback.numpy()[0])
    grad = st["grad"].numpy()[:n]
    if model == "mirror":
        assert fallback == 0
        np.testing.assert_allclose(grad, np.tile(slope, (n, 1)), atol=1e-9 * np.abs(slope).max())
    else:
        assert fallback > 0.2 * n  # the wall layers of a 20 x 15 box


def test_mirrored_still_water_stays_at_rest(wp):
    fig = still_water_figures(tank(time={"end": 1.5}, physics={"wall_model": "mirror"}))  # as the penalty test
    assert fig["p_err_interior"] < 0.08  # measured 0.056 over 1.5 s (penalty 0.027)
    assert abs(fig["p_err_bottom_layer"]) < 0.05  # measured +0.041 (penalty +0.051)
    assert fig["vmax_over_c0"] < 0.10
    assert fig["ke_second"] <= 1.05 * fig["ke_first"]
    assert fig["count_change"] == 0 and fig["mass_change"] < 1e-12
    assert np.isnan(fig["bottom_force_over_weight"])  # not measured with mirrored walls


def _driven_onto_the_bottom(contact: float, steps: int = 100) -> float:
    """A mid-tank bottom particle put 0.1 dx above a mirrored bottom moving down at 0.3 m/s; its lowest z [dx]."""
    s = Solver(tank(physics={"wall_model": "mirror"}, walls={"mirror_contact": contact}), Distributor(), "cpu")
    s.populate()
    s.step()
    x, v, gid = (s.state[k].numpy() for k in ("x", "v", "gid"))
    i = int(np.argmin(np.abs(x[: s.state.n_own, 0] - 0.15) + x[: s.state.n_own, 2]))
    x[i, 2], v[i, 2], g = 0.1 * s.cfg.dx, -0.3, gid[i]
    s.state["x"].assign(x)
    s.state["v"].assign(v)
    lowest = np.inf
    for _ in range(steps):
        s.step()
        j = int(np.flatnonzero(s.state["gid"].numpy()[: s.state.n_own] == g)[0])
        lowest = min(lowest, float(s.state["x"].numpy()[j, 2]) / s.cfg.dx)
    return lowest


def test_the_backstop_keeps_a_particle_off_a_mirrored_wall(wp):
    """walls.mirror_contact: without it the particle reaches its own image and the step collapses (measured:
    step 67); with the default 0.15 dx it turns back above 0.05 dx (measured lowest 0.096 dx)."""
    assert _driven_onto_the_bottom(0.15) > 0.05
    with pytest.raises(ParticleLost, match="its own mirror image across the wall z = 0 m"):
        _driven_onto_the_bottom(0.0)
