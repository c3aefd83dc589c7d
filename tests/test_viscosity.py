"""The artificial viscosity (viscosity.py): central, dissipative, blind to separating pairs, off by default."""

import numpy as np
import pytest

from distsph.decomp.distributor import Distributor
from distsph.solver import Solver

from helpers import tank


def _block(viscosity: str, **physics):
    """A free block of water in float64, no walls, no gravity, without or with the viscosity."""
    return tank(domain={"length": 0.2, "n_y": 2},
                physics={"walls": [], "gravity": 0.0, "sound_speed": 10.0, "viscosity": viscosity, **physics},
                numerics={"precision": "float64"}, fluid=[{"x": [0.05, 0.15], "z": [0.05, 0.15]}])


def _viscous_acc(field, alpha: float = 0.1):
    """(x, m, v, a_visc) on the owned particles: the acceleration with the viscosity minus that without."""
    acc = []
    for mode in ("off", "artificial"):
        s = Solver(_block(mode, alpha=alpha), Distributor(), "cpu")
        s.populate()
        st = s.state
        n = st.n_own
        x = st["x"].numpy()[:n].copy()
        v = field(x - x.mean(axis=0)) * np.array([1.0, 0.0, 1.0])  # in the x-z plane (y is periodic)
        st["v"].assign(np.concatenate([v, st["v"].numpy()[n:]]))
        s.evaluate()
        acc.append(st["acc"].numpy()[:n].copy())
    return x, st["mass"].numpy()[:n], v, acc[1] - acc[0]


def test_viscosity_is_central_and_dissipative(wp):
    rng = np.random.default_rng(3)
    x, m, v, a = _viscous_acc(lambda r: rng.normal(0.0, 0.05, size=r.shape))
    scale = np.sum(m * np.linalg.norm(a, axis=1))
    assert scale > 0.0
    assert np.abs((m[:, None] * a).sum(axis=0)).max() < 1e-12 * scale       # linear momentum
    torque = np.cross(x - x.mean(axis=0), m[:, None] * a).sum(axis=0)[1]     # about y (periodic in y)
    assert abs(torque) < 1e-12 * scale * 0.1                                # angular momentum (block 0.1 m)
    assert np.sum(m * np.einsum("ij,ij->i", v, a)) < 0.0                     # it takes kinetic energy


@pytest.mark.parametrize("field,name", [
    (lambda r: 0.5 * r, "expansion"),
    (lambda r: np.stack([-r[:, 2], 0.0 * r[:, 1], r[:, 0]], axis=1), "rotation"),
])
def test_viscosity_leaves_separating_and_rigid_motion(wp, field, name):
    _, _, _, a = _viscous_acc(field)
    assert np.abs(a).max() < 1e-12, name


def test_viscosity_resists_compression_and_scales_with_alpha(wp):
    x, m, _, a = _viscous_acc(lambda r: -0.5 * r, alpha=0.1)
    r = x - x.mean(axis=0)
    assert np.sum(m * np.einsum("ij,ij->i", r, a)) > 0.0  # outwards, against the closing speed
    _, _, _, a2 = _viscous_acc(lambda r: -0.5 * r, alpha=0.2)
    np.testing.assert_allclose(a2, 2.0 * a, rtol=1e-9, atol=1e-12)


def test_viscosity_stops_a_head_on_pair(wp):
    """Two particles closing head-on at 1 m/s: the viscous push at contact is finite and opposes the approach."""
    cfg = _block("artificial", alpha=0.1)
    s = Solver(cfg, Distributor(), "cpu")
    s.populate()
    st = s.state
    n = st.n_own
    x = st["x"].numpy()[:n].copy()
    i = int(np.argmin(np.linalg.norm(x - x.mean(axis=0), axis=1)))
    d = x - x[i]
    d[i] = 1e9
    j = int(np.argmin(np.linalg.norm(d, axis=1)))
    x[j] = x[i] + 0.05 * cfg.dx * (x[j] - x[i]) / np.linalg.norm(x[j] - x[i])  # 0.05 dx apart
    v = np.zeros_like(x)
    e = (x[j] - x[i]) / np.linalg.norm(x[j] - x[i])
    v[i], v[j] = 0.5 * e, -0.5 * e
    st["x"].assign(np.concatenate([x, st["x"].numpy()[n:]]))
    st["v"].assign(np.concatenate([v, st["v"].numpy()[n:]]))
    s.evaluate()
    acc = st["acc"].numpy()[:n]
    rel = np.dot(acc[j] - acc[i], e)  # > 0: j is pushed away from i
    assert rel > 100.0 * cfg.physics.gravity, rel


def test_viscosity_off_is_the_default_and_ignores_alpha(wp):
    """The paper's scheme is inviscid: no viscosity unless a case names it, whatever alpha says."""
    assert tank().physics.viscosity == "off"
    acc = []
    for alpha in (0.01, 0.5):
        s = Solver(_block("off", alpha=alpha), Distributor(), "cpu")
        s.populate()
        st = s.state
        n = st.n_own
        v = np.random.default_rng(5).normal(0.0, 0.05, size=(n, 3)) * np.array([1.0, 0.0, 1.0])
        st["v"].assign(np.concatenate([v, st["v"].numpy()[n:]]))
        s.evaluate()
        acc.append(st["acc"].numpy()[:n].copy())
    np.testing.assert_array_equal(acc[0], acc[1])
