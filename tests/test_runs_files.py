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
