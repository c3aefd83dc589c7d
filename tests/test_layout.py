"""The slab layout's geometry (distsph/decomp/layout.py), without MPI."""

import doctest

import numpy as np
import pytest

from distsph.decomp import layout
from distsph.decomp.balance import most_slabs, too_many_slabs
from distsph.decomp.layout import SlabLayout


def _relation(lay: SlabLayout, delta: float) -> set[tuple[int, int]]:
    return {(r, s) for r in range(lay.n_ranks) for s in lay.halo_neighbours(r, delta)}


@pytest.mark.parametrize("lay, delta", [
    (SlabLayout((0.12000000000000002, 0.14), 0.8), 0.02),  # the two naive tests round apart here
    (SlabLayout.uniform(40, 0.8), 0.02),
    (SlabLayout.uniform(50, 1.0), 0.02),
    (SlabLayout.uniform(45, 0.9), 0.02),
])
def test_halo_neighbours_is_symmetric_where_rounding_splits_the_naive_test(lay, delta):
    """Each rank posts a receive for every rank it names: a one-sided pair hangs the exchange."""
    pairs = _relation(lay, delta)
    assert pairs == {(s, r) for r, s in pairs}


def test_halo_neighbours_names_the_slabs_within_delta():
    lay = SlabLayout((0.4, 0.407, 0.5, 0.9), 1.0)  # slab 1 is narrower than delta: slab 2 reaches slab 0
    assert [lay.halo_neighbours(r, 0.02) for r in range(5)] == [[1, 2], [0, 2], [0, 1, 3], [2, 4], [3]]
    gap = SlabLayout((0.4, 0.4), 1.0)  # an empty middle slab: its outer neighbours still see each other
    assert [gap.halo_neighbours(r, 0.02) for r in range(3)] == [[1, 2], [0, 2], [0, 1]]


def test_halo_neighbours_is_symmetric_over_random_layouts():
    """Cuts on decimal fractions (as uniform and rebalanced layouts give), some repeated (empty slabs)."""
    rng = np.random.default_rng(7)
    for _ in range(500):
        n, length = int(rng.integers(2, 60)), float(rng.choice([0.8, 0.9, 1.0, 2.002627, 10.13026]))
        cuts = np.sort(rng.integers(0, 200, n - 1)) * length / 200
        delta = float(rng.choice([0.005, 0.01, 0.02, 0.0375])) * length
        pairs = _relation(SlabLayout(tuple(float(c) for c in cuts), length), delta)
        assert pairs == {(s, r) for r, s in pairs}


def test_the_module_examples_hold():
    assert doctest.testmod(layout).failed == 0


@pytest.mark.parametrize("span, width", [(0.352, 0.1), (0.3, 0.1), (1.0, 0.25), (10.13, 0.005), (0.05, 0.1)])
def test_the_most_slabs_is_where_one_more_does_not_fit(span, width):
    most = most_slabs(span, width)
    assert too_many_slabs(most, span, width) is None  # one rank always fits: it has no cut
    assert too_many_slabs(most + 1, span, width) is not None


def test_the_halo_reaches_a_hair_past_delta():
    """A slab exactly delta wide: its outer neighbours are delta apart, which r^2 < delta^2 in float32 can
    count as a pair; the exchange names them neighbours (halo.exchange.HALO_MARGIN), the bare layout not."""
    from types import SimpleNamespace

    from distsph.halo.exchange import HALO_MARGIN, HaloExchange

    lay = SlabLayout((0.25, 0.5), 1.0)
    assert lay.halo_neighbours(0, 0.25) == [1]
    halo = HaloExchange(SimpleNamespace(rank=0, size=3), lay, 0.25)
    assert halo.neighbours == [1, 2] and halo.delta == pytest.approx(0.25 * (1 + HALO_MARGIN), rel=1e-15)
