"""Check the solitary study's tables against the summaries they are copied from.

``docs/solitary_study.md`` ("## The runs") gathers every run of issue 5 in one
table, and ``README.md`` the wide kernel's runs in the paper's stretch in
another (under "The wide kernel in 2D"), each number said to come from a
``summary_*.json`` under ``docs/results/``. Copied by hand over many sessions,
a number can drift from its source. This script reads each table, finds every
committed summary of each row's run (by name, the ``run`` column), and checks
each numeric cell against it at the precision the cell shows (0.0026 holds
0.00255 to 0.00265); a column of another header is not checked:

    column [m]          column_height (as asked)
    dx [mm]             dx x 1000
    particles           n_particles
    wall [s]            wall_time_s
    mean A/H            mean_A_over_H
    sigma_II            sigma_II
    RMS vs c1           rms_c1
    half gap            mean_abs_c1_minus_c2_over_c0 / 2
    own error [%]       vs_sgn.rms x 100, as recorded or as the report pairs the run
                        with the committed SGN references (settling.pair_with_sgn;
                        summaries older than the pairing carry none)
    back-wall gap [dx]  back_wall_gap_dx (fields.back_wall_gap for older ones)

A row passes when one summary of its run holds every cell. The card column is
not checked (older summaries name the device, not the card).

    python benchmarks/study_table.py             # prints the rows; exit 1 on a mismatch
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from distsph.analysis.summaries import load_summary  # noqa: E402
from distsph.analysis.settling import own_error, pair_with_sgn  # noqa: E402

SECTION = "## The runs"
TABLES = (("docs/solitary_study.md", SECTION), ("README.md", "- The wide kernel in 2D ("))  # (file, line the table follows)


def _half(s):
    v = s.get("mean_abs_c1_minus_c2_over_c0")
    return None if v is None else 0.5 * v


CELLS = {
    "column [m]": lambda s: s.get("column_height"),
    "dx [mm]": lambda s: None if s.get("dx") is None else 1000.0 * s["dx"],
    "particles": lambda s: s.get("n_particles"),
    "wall [s]": lambda s: s.get("wall_time_s"),
    "mean A/H": lambda s: s.get("mean_A_over_H"),
    "sigma_II": lambda s: s.get("sigma_II"),
    "RMS vs c1": lambda s: s.get("rms_c1"),
    "half gap": _half,
    "back-wall gap [dx]": lambda s: s.get("back_wall_gap_dx"),
}
OWN = "own error [%]"


def read_table(doc: Path, marker: str = SECTION) -> tuple[list, list]:
    """(header, rows) of the first Markdown table (indented or not) after the first line that starts with
    ``marker``; each row a list of cell strings."""
    lines = doc.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip().startswith(marker))
    table = []
    for line in lines[start + 1:]:
        if line.strip().startswith("|"):
            table.append([c.strip() for c in line.strip().strip("|").split("|")])
        elif table:
            break
    return table[0], [r for r in table[2:] if len(r) == len(table[0])]


def run_name(header: list, row: list) -> str:
    """The row's run: the first word of its ``run`` cell (bold marks and notes after it dropped)."""
    return row[header.index("run")].replace("*", "").split()[0]


def agrees(cell: str, value) -> bool | None:
    """Whether ``value`` rounds to the number ``cell`` shows (None: the cell holds no number; an empty
    cell holds none and passes)."""
    text = cell.replace(",", "").replace("*", "").strip()
    if not text:
        return None
    try:
        shown = float(text)
    except ValueError:
        return None
    if value is None:
        return False
    decimals = len(text.split(".")[1]) if "." in text else 0
    return abs(value - shown) <= 0.5 * 10.0 ** -decimals * (1 + 1e-9) + 1e-15


def load_all(results: Path) -> dict:
    """{run name: [summary, ...]} of every committed summary, each with ``own`` the candidate own errors [%]."""
    files = sorted(results.rglob("summary_*.json"))
    summaries = [load_summary(f) for f in files]
    references = [s for s in summaries if s.get("model") == "SGN"]
    by_name = {}
    for s in summaries:
        paired = dict(s)
        pair_with_sgn([paired] + references)
        own = [v for v in (own_error(s), own_error(paired)) if v is not None]
        by_name.setdefault(s["name"], []).append(dict(s, own=[100.0 * v for v in own]))
    return by_name


def check_row(header: list, row: list, candidates: list) -> tuple[str | None, list]:
    """(the summary file that holds every cell, []) or (None, [(column, cell, values found), ...])."""
    best = None
    for s in candidates:
        wrong = []
        for column, cell in zip(header, row):
            if column in CELLS and agrees(cell, CELLS[column](s)) is False:
                wrong.append((column, cell, CELLS[column](s)))
            elif column == OWN and agrees(cell, 0.0) is not None and not any(agrees(cell, v) for v in s["own"]):
                wrong.append((column, cell, s["own"] or None))
        if not wrong:
            return s["summary_file"], []
        if best is None or len(wrong) < len(best):
            best = wrong
    return None, best or [("run", row[header.index("run")], "no summary of this name")]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=ROOT, help="checkout whose TABLES and docs/results are read")
    args = ap.parse_args(argv)
    if not (args.root / "docs" / "results").is_dir():
        ap.error(f"--root {args.root}: no docs/results in it (give a distsph checkout)")
    by_name = load_all(args.root / "docs" / "results")
    bad = total = 0
    print("| table | run | summary that holds every cell | mismatches |\n| --- | --- | --- | --- |")
    for doc, marker in TABLES:
        header, rows = read_table(args.root / doc, marker)
        for row in rows:
            name = run_name(header, row)
            where, wrong = check_row(header, row, by_name.get(name, []))
            bad += bool(wrong)
            total += 1
            shown = Path(where).relative_to(args.root) if where and Path(where).is_relative_to(args.root) else where
            print(f"| {doc} | {name} | {shown or '-'} | {'; '.join(f'{c} {v!r}: found {f}' for c, v, f in wrong)} |")
    print(f"\n{total - bad} of {total} rows hold in a summary")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
