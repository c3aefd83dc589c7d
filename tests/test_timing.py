"""The step's phase timer (distsph/timing.py): it charges every phase and changes nothing it times."""

import time

import numpy as np

from distsph.decomp.distributor import Distributor
from distsph.solver import Solver
from distsph.timing import PHASES

from helpers import dam_break


def _run(timed: bool, steps: int = 12):
    cfg = dam_break(numerics={"precision": "float64", "graph": False, "reorder_every": 5})
    s = Solver(cfg, Distributor(), "cpu")
    s.populate()
    s.timer.enabled = timed
    t0 = time.perf_counter()
    dts = [s.step() for _ in range(steps)]
    return s, time.perf_counter() - t0, np.array(dts), s.state.owned_numpy(("gid", "x", "v", "drho"))


def test_phase_timer_charges_phases_and_leaves_the_step_alone(wp):
    on, wall, dt_on, x_on = _run(True)
    off, _, dt_off, x_off = _run(False)
    np.testing.assert_array_equal(dt_on, dt_off)
    for name in x_on:
        np.testing.assert_array_equal(x_on[name], x_off[name])
    assert set(on.timer.totals) == set(PHASES)
    # one rank: no halo traffic, but every other phase runs each step
    assert all(on.timer.totals[p] > 0.0 for p in ("migrate", "cells", "forces", "integrate", "reduce"))
    assert on.timer.totals["forces"] > on.timer.totals["integrate"]
    assert sum(on.timer.totals.values()) < wall
    assert all(v == 0.0 for v in off.timer.totals.values())
    on.timer.reset()
    assert all(v == 0.0 for v in on.timer.totals.values())
