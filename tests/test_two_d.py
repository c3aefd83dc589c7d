"""The true 2D mode (``domain.dimension = 2``): an x-z plane with the 2D kernel, beside the quasi-2D slab.

Masses are per metre of width (rho dx^2), y is 0 for every particle and no
periodic images exist. With N = 20 neighbours the 2D lattice spacing is about the
slab's at N = 70 (7.9 against 7.8 mm at delta = 20 mm; the dam-break test
sets delta so they are equal), so the two describe the same flow at the same
resolution: the surface profiles of a dam break must
agree, and the 2D run costs a fraction of the slab's (no images, 20 neighbours
instead of 70).
"""

import time

import numpy as np
import pytest

from distsph.config import ConfigError
from distsph.decomp.distributor import Distributor
from distsph.solver import Solver
from helpers import dam_break, tank

# delta such that the 2D lattice (N = 20) equals the slab's (delta = 20 mm, N = 70): same particles, same
# initial geometry; h differs by 1.3 %.
DX_SLAB = (4 * np.pi * 0.02**3 / (3 * 70)) ** (1 / 3)
PLANE = {"domain": {"length": 0.8, "height": 0.35, "n_y": 1, "dimension": 2}, "physics": {"periodic": []},
         "resolution": {"delta": DX_SLAB / np.sqrt(np.pi / 20), "neighbours": 20}}


def _run(cfg, t_end):
    s = Solver(cfg, Distributor(), "cpu")
    s.populate()
    start = time.perf_counter()
    while s.time < t_end:
        s.step()
    return s, time.perf_counter() - start


@pytest.mark.parametrize("bad,key", [({"physics": {"periodic": ["y"]}}, "physics.periodic"),
                                     ({"domain": {"n_y": 2}}, "domain.n_y")])
def test_2d_case_refuses_a_y_axis(bad, key):
    over = {k: dict(v) for k, v in PLANE.items()}
    for section, values in bad.items():
        over[section] = {**over[section], **values}
    with pytest.raises(ConfigError, match=key):
        dam_break(**over)


def test_2d_still_water_carries_its_weight(wp):
    cfg = tank(domain={"length": 0.3, "height": 0.3, "n_y": 1, "dimension": 2}, physics={"periodic": []},
               resolution={"neighbours": 20}, time={"end": 0.5})
    s, _ = _run(cfg, 0.5)
    d = s.diagnostics()
    assert d["count"] == 494 and d["fallback"] == 0
    assert d["bottom_force"] == pytest.approx(d["mass"] * 9.81, rel=0.02)  # N per metre of width
    assert d["vmax"] < 0.1 * np.sqrt(9.81 * 0.103)
    host = s.state.owned_numpy(("x", "v"))
    assert np.all(host["x"][:, 1] == 0.0) and np.all(host["v"][:, 1] == 0.0)


def _moments(s):
    """(kinetic energy per metre of width [J/m], mass-weighted mean x [m], mean z [m]) of a run."""
    host = s.state.owned_numpy(("x", "mass"))
    d = s.diagnostics()
    width = s.cfg.width if s.cfg.dim == 3 else 1.0
    m = host["mass"]
    return d["kinetic"] / width, float(m @ host["x"][:, 0] / m.sum()), float(m @ host["x"][:, 2] / m.sum())


def test_2d_dam_break_matches_the_quasi_2d_slab(wp):
    t_end = 0.2
    slab, wall_slab = _run(dam_break(), t_end)
    plane, wall_plane = _run(dam_break(**PLANE), t_end)
    assert plane.cfg.dx == pytest.approx(slab.cfg.dx, rel=1e-12) and plane.n_global == slab.n_global
    (ke_s, xm_s, zm_s), (ke_p, xm_p, zm_p) = _moments(slab), _moments(plane)
    (_, xm_0, zm_0) = _moments(_run(dam_break(**PLANE), 0.0)[0])
    assert ke_p == pytest.approx(ke_s, rel=0.02)  # measured 0.2 %
    assert xm_0 - xm_p == pytest.approx(xm_0 - xm_s, rel=0.02)  # the collapse moves the mass towards -x
    assert zm_0 - zm_p == pytest.approx(zm_0 - zm_s, rel=0.02)  # ... and down
    assert wall_plane < 0.6 * wall_slab, (wall_plane, wall_slab)
