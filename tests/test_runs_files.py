"""The GPU study's run lists (benchmarks/*.runs) name real cases with valid overrides.

Each line is NAME=CASE@KEY=VALUE@... (benchmarks/solitary_batch.py). A typo in a line costs a lent
machine's start and its device time before the run refuses it; here the whole list is loaded and
validated the way ``distsph run CASE --set KEY=VALUE`` does, on CPU, without running anything.
"""

import importlib.util

import pytest

from conftest import ROOT
from distsph.config import load_case

RUNS_FILES = sorted((ROOT / "benchmarks").glob("*.runs"))


def _batch():
    """benchmarks/solitary_batch.py, the script that reads these files (benchmarks/ is no package)."""
    spec = importlib.util.spec_from_file_location("solitary_batch", ROOT / "benchmarks" / "solitary_batch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("path", RUNS_FILES, ids=lambda p: p.name)
def test_every_run_line_loads_and_validates(path):
    batch = _batch()
    specs = [batch.parse_spec(line) for line in batch.read_specs(path)]
    assert specs, f"{path.name} lists no runs"
    names = [name for name, _, _ in specs]
    assert len(set(names)) == len(names), f"{path.name}: a run name repeats"
    for name, case, sets in specs:
        cfg = load_case(ROOT / case, sets)
        assert cfg.dx > 0, name
    line = batch.read_specs(path)[0]
    name, cmd = batch.run_cmd(ROOT / "runs", line, "cpu", resume=False)
    assert cmd[cmd.index("run") + 1] == specs[0][1] and cmd.count("--set") == len(specs[0][2])


def test_the_larger_columns_long_channel_fills_the_same_depth_and_column_width():
    """cases/solitary_f_2d_soft_long.toml at dx 3.96, 2.78 and 1.98 mm: H = 0.103 m and the 0.1308 m column
    (33 cells of 3.96 mm) in every lattice; only the 0.24 m column height is rounded to a different layer."""
    from distsph.geometry import fill_report, width_report

    got = []
    for delta in ("0.0173205", "0.01216567", "0.00866025"):
        cfg = load_case(ROOT / "cases" / "solitary_f_2d_soft_long.toml", [f"resolution.delta={delta}"])
        (_, depth), (_, column) = fill_report(cfg)
        got.append((depth, width_report(cfg)[1][1], column))
    assert [g[0] for g in got] == pytest.approx([0.103] * 3, rel=6e-4)
    assert [g[1] for g in got] == pytest.approx([got[0][1]] * 3, rel=4e-4)
    assert [g[2] for g in got] == pytest.approx([0.2418, 0.2394, 0.2398], abs=1e-4)  # the runs file's comment
