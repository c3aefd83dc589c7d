"""The one-rank step replayed as a captured graph equals the eager launches.

On CPU Warp replays a recorded capture, on CUDA a CUDA graph: the same
``Solver._advance`` is captured either way, so these tests run the graph path
in CI. The GPU check (benchmarks/gpu_check.py) covers the CUDA graph.
"""

import numpy as np
import pytest

from distsph.decomp.distributor import Distributor
from distsph.solver import Solver

from helpers import dam_break


def _run(steps, graph, **over):
    cfg = dam_break(numerics={"precision": "float64", "graph": graph, "reorder_every": 7}, **over)
    s = Solver(cfg, Distributor(), "cpu")
    s.populate()
    dts = [s.step() for _ in range(steps)]
    return s, np.array(dts), s.state.owned_numpy(("gid", "x", "v", "drho"))


@pytest.mark.parametrize("domain", [{"length": 0.8, "height": 0.35, "n_y": 1},
                                    {"length": 0.8, "height": 0.35, "n_y": 5}])
def test_graph_replay_equals_eager(wp, domain):
    sg, dt_g, g = _run(25, True, domain=domain)
    se, dt_e, e = _run(25, False, domain=domain)
    assert sg.use_graph and not se.use_graph
    np.testing.assert_array_equal(dt_g, dt_e)
    for name in ("gid", "x", "v", "drho"):
        np.testing.assert_array_equal(g[name], e[name])
    assert sg.time == pytest.approx(se.time, rel=0, abs=0)


def test_graph_captured_once_and_again_when_arrays_move(wp):
    s, _, _ = _run(25, True)  # reorders at steps 0, 7, 14, 21: in place, no recapture
    assert s.captures == 1
    host = s.state.owned_numpy(("x", "v", "drho", "mass", "gid"))
    s.load({k: v[:-40] for k, v in host.items()})  # fewer particles: the captured step is stale
    s.step()
    assert s.captures == 2 and s.state.n_own == len(host["x"]) - 40
    s.step()
    assert s.captures == 2
