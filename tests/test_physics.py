"""Conservation and short-run behaviour of the scheme."""

import numpy as np
import pytest

from distsph.decomp.distributor import Distributor
from distsph.solver import Solver

from helpers import dam_break, tank


@pytest.mark.parametrize("precision,tol", [("float32", 2e-5), ("float64", 1e-12)])
def test_free_block_conserves_momentum(wp, precision, tol):
    cfg = tank(domain={"length": 0.2, "n_y": 2}, physics={"walls": [], "gravity": 0.0, "sound_speed": 10.0},
               numerics={"precision": precision}, fluid=[{"x": [0.05, 0.15], "z": [0.05, 0.15]}])
    s = Solver(cfg, Distributor(), "cpu")
    s.populate()
    st = s.state
    n = st.n_own
    rng = np.random.default_rng(11)
    v = rng.normal(0.0, 0.05, size=(n, 3))
    st["v"].assign(np.concatenate([v, st["v"].numpy()[n:]]).astype(st["v"].numpy().dtype))
    p0 = s.diagnostics()
    scale = float(np.sum(st["mass"].numpy()[:n] * np.linalg.norm(v, axis=1)))
    for _ in range(100):
        s.step()
    p1 = s.diagnostics()
    drift = np.abs([p1[k] - p0[k] for k in ("px", "py", "pz")]) / scale
    assert drift.max() < tol, drift
    assert p1["count"] == p0["count"] == n


def test_dam_break_front_moves_left(wp):
    cfg = dam_break(time={"end": 0.12})
    s = Solver(cfg, Distributor(), "cpu")
    s.populate()
    x0 = s.state["x"].numpy()[: s.state.n_own].copy()
    gid0 = s.state["gid"].numpy()[: s.state.n_own].copy()
    column = gid0[x0[:, 0] > 0.67]
    while s.time < cfg.time.end:
        s.step()
    st = s.state
    x1 = st["x"].numpy()[: st.n_own]
    gid1 = st["gid"].numpy()[: st.n_own]
    moved = x1[np.isin(gid1, column)]
    start = x0[np.isin(gid0, column)]
    order0, order1 = np.argsort(start[:, 0] * 0 + gid0[np.isin(gid0, column)]), np.argsort(gid1[np.isin(gid1, column)])
    dx_col = moved[order1, 0] - start[order0, 0]
    assert dx_col.mean() < -1e-3, "the column must spread towards -x"
    assert moved[:, 2].max() < 0.24 + cfg.dx, "the column must fall, not rise"
    assert st["x"].numpy()[: st.n_own, 0].min() >= 0.0


def test_each_wall_books_its_own_force(wp):
    """The damper's pull on a particle leaving a wall is that wall's (negative) force: booked by the sign of
    the sum it was the opposite wall's push (x = L's pull in left_force, the bottom's in the top's)."""
    cfg = tank(numerics={"precision": "float64"})
    s = Solver(cfg, Distributor(), "cpu")
    p = s.params
    dx, length = cfg.dx, cfg.domain.length
    x = np.array([[length - 0.4 * dx, 0.0, 0.05], [0.15, 0.0, 0.4 * dx]])  # 0.1 dx inside each contact
    v = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # both leaving their wall at 1 m/s
    lower, upper = (wp.zeros(3, dtype=wp.float64, device="cpu") for _ in range(2))
    wp.launch(s.k_wall, dim=2, inputs=[p, wp.array(x, dtype=wp.vec3d, device="cpu"),
                                       wp.array(v, dtype=wp.vec3d, device="cpu"),
                                       wp.array([1.0, 1.0], dtype=wp.float64, device="cpu"), lower, upper],
              device="cpu")
    each = p.wall_k * (p.wall_dc - 0.4 * dx) - p.wall_c * 1.0  # per wall, N for 1 kg
    assert each < 0  # the damper outpulls the spring
    np.testing.assert_allclose(lower.numpy(), [0.0, 0.0, each], rtol=1e-12)
    np.testing.assert_allclose(upper.numpy(), [each, 0.0, 0.0], rtol=1e-12)
