"""The exact Euler solitary wave's speed (distsph/analysis/euler_soliton.py); its use: test_analysis.py."""

import math

import numpy as np
import pytest

from distsph.analysis import euler_soliton, wave


def _grimshaw(a):
    """Grimshaw's third-order Froude number sqrt(1 + a - a^2/20 - 3 a^3/70)."""
    return math.sqrt(1.0 + a - a * a / 20.0 - 3.0 * a**3 / 70.0)


def test_small_waves_follow_the_third_order_law_with_a_fourth_order_error():
    """|F - F_3| scales as (A/H)^4: halving A/H divides it by about 16."""
    err = {a: euler_soliton.froude(a) - _grimshaw(a) for a in (0.05, 0.1, 0.2)}
    assert abs(err[0.05]) < 3e-7 and abs(err[0.1]) < 3e-6
    for a in (0.05, 0.1):
        assert 12.0 < err[2 * a] / err[a] < 20.0
    assert all(e < 0 for e in err.values())  # the fourth-order term is negative


def test_large_waves_reach_the_familys_largest_froude_number():
    """F rises with A/H to 1.294 near A/H = 0.79 (Longuet-Higgins & Fenton 1974), under SGN's sqrt(1 + a).

    It lies above c2 at the amplitudes of the study (to 0.55) and under it at 0.79.
    """
    a = np.array([0.1, 0.25, 0.4, 0.55, 0.7, 0.79])
    F = wave.c_euler(a, 1.0)
    assert np.all(np.diff(F) > 0)
    assert F[-1] == pytest.approx(1.2942, abs=1e-3)
    assert np.all(F < wave.c_sgn(a, 1.0))
    assert np.all(F[:4] > wave.c2(a[:4], 1.0)) and F[-1] < wave.c2(a[-1], 1.0)  # c2 overshoots near the top


def test_out_of_range_amplitudes_are_refused_or_nan():
    with pytest.raises(ValueError, match=r"A/H must lie in \(0, 0.79\]"):
        euler_soliton.froude(0.85)
    with pytest.raises(ValueError, match="A/H must lie"):
        euler_soliton.froude(0.0)
    assert np.isnan(wave.c_euler([0.9], 1.0)).all()

