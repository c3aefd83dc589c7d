"""A solitary wave set on still water (``[[fluid]] soliton = [x0, A]``, geometry.py)."""

import time

import numpy as np
import pytest

from distsph.config import ConfigError
from distsph.decomp.distributor import Distributor
from distsph.geometry import build_particles, count_particles
from distsph.solver import Solver
from helpers import tank

H, A = 0.103, 0.0237
PLANE = {"domain": {"length": 2.0, "height": 0.3, "n_y": 1, "dimension": 2}, "physics": {"periodic": []}}


def _wave(delta=0.02, a=A, x0=1.5, **over):
    return tank(**PLANE, resolution={"delta": delta, "neighbours": 20},
                fluid=[{"x": [0.0, 2.0], "z": [0.0, H], "soliton": [x0, a]}], **over)


def test_the_wave_adds_its_volume_and_moves_with_the_sgn_velocity():
    cfg, still = _wave(delta=0.01), tank(**PLANE, resolution={"delta": 0.01, "neighbours": 20},
                                         fluid=[{"x": [0.0, 2.0], "z": [0.0, H]}])
    kappa = np.sqrt(3 * A / (4 * H**2 * (H + A)))
    extra = (count_particles(cfg) - count_particles(still)) * cfg.dx**2
    volume = A / kappa * (np.tanh(kappa * 1.5) + np.tanh(kappa * 0.5))  # A sech^2 over the tank [m^2]
    assert extra == pytest.approx(volume, rel=0.01)
    p = build_particles(cfg)
    assert p["x"].shape[0] == count_particles(cfg)
    assert np.array_equal(np.sort(p["gid"]), np.arange(count_particles(cfg)))
    c = np.sqrt(9.81 * (H + A))
    assert p["v"][:, 0].min() == pytest.approx(-c * A / (H + A), rel=0.01)
    crest = np.abs(p["x"][:, 0] - 1.5) < cfg.dx
    assert np.max(np.abs(p["v"][crest, 2])) < 0.01 * c * A / H  # no vertical motion under the crest
    front, back = p["x"][:, 0] < 1.4, p["x"][:, 0] > 1.6
    assert np.all(p["v"][front & (p["x"][:, 2] > 0.05), 2] > 0)  # the front rises ...
    assert np.all(p["v"][back & (p["x"][:, 2] > 0.05), 2] < 0)   # ... the back falls


@pytest.mark.parametrize("soliton,word", [([2.5, A], "must lie in the block"), ([1.0, 0.07], "out of range"),
                                          ([1.0], "must be \\[x0, A\\]")])
def test_bad_solitons_are_refused(soliton, word):
    with pytest.raises(ConfigError, match=word):
        tank(**PLANE, fluid=[{"x": [0.0, 2.0], "z": [0.0, H], "soliton": soliton}])


def test_the_sph_wave_travels_at_about_the_sgn_speed(wp):
    """20 mm, 0.5 s: the hump above H moves at sqrt(g (H + A)) (measured 1.2 % faster, 1.128 m/s)."""
    s = Solver(_wave(time={"end": 0.5}), Distributor(), "cpu")
    s.populate()

    def crest():
        x = s.state.owned_numpy(("x",))["x"]
        top = x[:, 2] > H
        return float(np.average(x[top, 0], weights=x[top, 2] - H))

    x_start, t0 = crest(), time.perf_counter()
    while s.time < 0.5:
        s.step()
    speed = (x_start - crest()) / s.time
    assert speed == pytest.approx(np.sqrt(9.81 * (H + A)), rel=0.03), (speed, time.perf_counter() - t0)
