"""The backfill scripts of benchmarks/: an old summary gains its lattice's column (backfill_filled.py) or its
scheme (backfill_scheme.py) only when the run's line or config is surely it."""

import importlib.util
import json

from conftest import ROOT


def _script(name):
    """benchmarks/NAME.py as a module."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _old(tmp_path, name, **fields):
    """A summary as written before 2026-12-18: no column_filled."""
    s = {"name": name, "model": "SPH", "delta": 0.00866025, "depth_filled": 0.10304646169230991,
         "column_height": 0.17, **fields}
    path = tmp_path / f"summary_{name}.json"
    path.write_text(json.dumps(s, indent=2) + "\n")
    return path


def test_the_run_of_its_runs_line_gets_the_filled_column_and_a_doubtful_one_is_left(tmp_path, capsys):
    bf = _script("backfill_filled")
    good = _old(tmp_path, "q05h17_2d")  # cases/solitary_e_2d_wide.toml at its delta: 86 layers, 0.1704 m
    deeper = _old(tmp_path, "q05h17_2d_x", depth_filled=0.1040)
    unknown = _old(tmp_path, "nowhere")
    (tmp_path / "x.runs").write_text(
        "q05h17_2d=cases/solitary_e_2d_wide.toml@physics.mach=0.025\n"
        "q05h17_2d_x=cases/solitary_e_2d_wide.toml@physics.mach=0.025\n")
    assert bf.main([str(good), str(deeper), str(unknown), "--runs", str(tmp_path / "x.runs")]) == 0
    s = json.loads(good.read_text())
    assert abs(s["column_filled"] - 0.170423) < 1e-6 and abs(s["column_width_filled"] - 0.130790) < 1e-6
    assert "backfill_filled.py" in s["column_filled_source"]
    assert all("column_filled" not in json.loads(p.read_text()) for p in (deeper, unknown))
    out = capsys.readouterr().out
    assert "q05h17_2d_x: its line fills depth" in out and "nowhere: no runs line of that name" in out


def test_an_old_summary_gets_the_scheme_of_its_own_config_and_a_mismatched_one_is_left(tmp_path, capsys):
    from distsph.analysis.report import scheme_of
    from distsph.config import dumps_toml, load_case
    bf = _script("backfill_scheme")
    full = load_case(ROOT / "cases" / "solitary_f.toml", ["domain.n_y=1"]).as_dict()
    old = {k: (dict(v) if isinstance(v, dict) else v) for k, v in full.items()}
    del old["physics"]["viscosity"]  # a config written before the key existed
    configs = tmp_path / "configs"
    configs.mkdir()
    for name in ("f5", "f5_other"):
        (configs / f"{name}.toml").write_text(dumps_toml(old))
    good = _old(tmp_path, "f5", delta=0.005, column_height=0.24)
    other = _old(tmp_path, "f5_other", delta=0.0075, column_height=0.24)
    lost = _old(tmp_path, "f5_lost", delta=0.005, column_height=0.24)
    assert bf.main([str(good), str(other), str(lost), "--configs", str(configs)]) == 0
    s = json.loads(good.read_text())
    assert s["scheme"] == scheme_of(full) and s["scheme"]["physics.viscosity"] == "off"
    assert "lacks: physics.viscosity" in s["scheme_source"]
    assert all("scheme" not in json.loads(p.read_text()) for p in (other, lost))
    out = capsys.readouterr().out
    assert "f5_other: its config's delta 0.005 is not the summary's 0.0075" in out and "f5_lost: no " in out
