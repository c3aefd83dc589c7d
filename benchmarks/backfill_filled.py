"""Give summaries written before 2026-12-18 the column their lattice filled, from their runs line.

    python benchmarks/backfill_filled.py SUMMARY.json [...] [--runs FILE ...] [--dry-run]

``distsph analyze`` records, since 2026-12-18, the height and width the
lattice filled of the tallest block (``column_filled``, ``column_width_filled``);
the report places a run in a dam break only where its summary has them
(analysis/acceptance.py). An older summary lacks them. This script finds the
summary's run by name in the runs files (``benchmarks/*.runs`` by default),
loads that line's case with its overrides, and adds the two values as
distsph.geometry computes them, with ``column_filled_source`` saying so.

It writes nothing where the answer is unsure, and says why:
- no runs line has the summary's name, or two lines of that name differ;
- the line's delta, filled depth or asked column height is not the summary's
  (within 1e-9 m): the case changed since, or the run was made otherwise;
- the summary has no column (a set soliton on still water).
Geometry only: it measures nothing and runs no solver.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT))

from solitary_batch import parse_spec, read_specs  # noqa: E402

from distsph.config import load_case  # noqa: E402
from distsph.geometry import filled_levels, tallest_block  # noqa: E402

TOL = 1e-9  # [m] agreement of the line's delta, filled depth and asked column with the summary's


def specs_by_name(run_files: list) -> dict:
    """{name: {spec, ...}} over the runs files."""
    out = {}
    for path in run_files:
        for spec in read_specs(Path(path)):
            out.setdefault(parse_spec(spec)[0], set()).add(spec)
    return out


def filled_column(summary: dict, specs: dict) -> tuple[dict | None, str]:
    """({column_filled, column_width_filled, column_filled_source} or None, what was found)."""
    lines = specs.get(summary["name"], set())
    if len(lines) != 1:
        return None, "no runs line of that name" if not lines else f"{len(lines)} different runs lines of that name"
    (spec,) = lines
    _, case, sets = parse_spec(spec)
    cfg = load_case(ROOT / case, sets)
    levels = filled_levels(cfg)
    if abs(cfg.resolution.delta - summary["delta"]) > TOL:
        return None, f"its line's delta {cfg.resolution.delta} is not the summary's {summary['delta']}"
    if summary.get("depth_filled") is None or abs(min(levels) - summary["depth_filled"]) > TOL:
        return None, f"its line fills depth {min(levels)}, the summary {summary.get('depth_filled')}"
    asked, level, width = tallest_block(cfg)
    if abs(asked - summary["column_height"]) > TOL:
        return None, f"its line's column is {asked} m, the summary's {summary['column_height']} m"
    return {"column_filled": level, "column_width_filled": width,
            "column_filled_source": f"added by benchmarks/backfill_filled.py from its runs line ({case}, "
                                    f"delta {cfg.resolution.delta}), whose filled depth matches depth_filled"}, spec


def amend_summaries(paths: list, skip, find, describe, dry_run: bool) -> None:
    """Add ``find``'s fields to each summary file, saying what was done; shared by the backfill scripts.

    ``skip(summary)``: why the summary is left as it is, or None; ``find(summary)``:
    (fields or None, why); ``describe(fields, why)``: the line said when they are added.
    The file keeps its indent and final newline.
    """
    for path in paths:
        raw = path.read_text()
        summary = json.loads(raw)
        reason = skip(summary)
        if reason is None:
            added, why = find(summary)
            if added is None:
                reason = f"left ({summary['name']}: {why})"
        if reason:
            print(f"{path}: {reason}")
            continue
        print(f"{path}: {describe(added, why)}")
        if not dry_run:
            path.write_text(json.dumps({**summary, **added}, indent=2) + ("\n" if raw.endswith("\n") else ""))


def _column_skip(summary: dict) -> str | None:
    if summary.get("model", "SPH") == "SGN" or summary.get("column_filled") is not None:
        return "has its column already (or is an SGN reference): left"
    if summary.get("column_height") is None:
        return "no column above the still water (a set soliton): left"
    return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("summaries", nargs="+", type=Path)
    ap.add_argument("--runs", nargs="+", type=Path, default=sorted((ROOT / "benchmarks").glob("*.runs")))
    ap.add_argument("--dry-run", action="store_true", help="say what would be added, write nothing")
    args = ap.parse_args(argv)
    specs = specs_by_name(args.runs)
    amend_summaries(args.summaries, _column_skip, lambda summary: filled_column(summary, specs),
                    lambda added, _: f"column {added['column_filled']:.5f} m by {added['column_width_filled']:.5f} m",
                    args.dry_run)
    return 0


if __name__ == "__main__":
    sys.exit(main())
