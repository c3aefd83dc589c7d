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


def test_unpack_rebuilds_what_the_calls_returned_split_checkpoints_too(tmp_path):
    """``solitary_batch.py unpack``: the folders two calls returned (the second's checkpoint split in pieces, as
    benchmarks/device/solitary.sh splits one past 15 MiB) give back each run's files byte for byte, with only the
    newest checkpoint; --only keeps the other runs out; a member that leaves the folder is refused."""
    import tarfile

    batch = _batch()
    device, calls = tmp_path / "device", [tmp_path / "call1", tmp_path / "call2"]

    def run(name, step, finished, size):
        (device / name / "checkpoints").mkdir(parents=True, exist_ok=True)
        (device / name / "run.h5").write_bytes(bytes([step % 256]) * 100)
        (device / name / "config.toml").write_text(f"# {name}\n")
        (device / f"{name}.log").write_text(f"[0] t = {step} s\n" + ("[0] done: t = 9.0000 s\n" if finished else ""))
        ckpt = device / name / "checkpoints" / f"ckpt_{step:08d}"
        ckpt.mkdir()
        (ckpt / "manifest.h5").write_bytes(bytes(range(256)) * size)

    run("long", 10, False, 3)
    run("short", 10, False, 1)
    batch.pack(device, {"long": {}, "short": {}}, calls[0], ckpt=True)
    for old in (device / "long" / "checkpoints").iterdir():  # the driver keeps only its newest checkpoint
        (old / "manifest.h5").unlink()
        old.rmdir()
    run("long", 20, False, 9)
    run("short", 20, True, 1)
    batch.pack(device, {"long": {}, "short": {}}, calls[1], ckpt=True)
    whole = (calls[1] / "ckpt_long.tar").read_bytes()
    for i, k in enumerate(range(0, len(whole), 1000)):
        (calls[1] / f"ckpt_long.tar.part-a{chr(97 + i)}").write_bytes(whole[k:k + 1000])
    (calls[1] / "ckpt_long.tar").unlink()
    assert len(list(calls[1].glob("ckpt_long.tar.part-*"))) >= 3 and not (calls[1] / "ckpt_short.tar").exists()

    root = tmp_path / "sol"
    newest = batch.unpack(root, calls)
    assert newest == {"long": root / "long" / "checkpoints" / "ckpt_00000020",
                      "short": root / "short" / "checkpoints" / "ckpt_00000010"}
    assert [p.name for p in (root / "long" / "checkpoints").iterdir()] == ["ckpt_00000020"]
    for rel in ("long/run.h5", "long/config.toml", "long.log", "short/run.h5", "short.log",
                "long/checkpoints/ckpt_00000020/manifest.h5"):
        assert (root / rel).read_bytes() == (device / rel).read_bytes(), rel
    assert batch.done(root / "short.log") and not batch.done(root / "long.log")

    only = batch.unpack(tmp_path / "one", calls, only={"long"})
    assert list(only) == ["long"] and sorted(p.name for p in (tmp_path / "one").iterdir()) == ["long", "long.log"]

    bad = tmp_path / "bad"
    bad.mkdir()
    with tarfile.open(bad / "results.tar.gz", "w:gz") as tar:
        tar.add(device / "long.log", arcname="../escaped.log")
    with pytest.raises(ValueError, match="refusing member"):
        batch.unpack(tmp_path / "sol2", [bad])
    assert not (tmp_path / "escaped.log").exists()
