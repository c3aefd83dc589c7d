"""benchmarks/study_table.py: every number of docs/solitary_study.md's table, and of README.md's wide-kernel
table, is that of a committed summary."""

import importlib.util

import pytest

from conftest import ROOT


@pytest.fixture(scope="module")
def table():
    spec = importlib.util.spec_from_file_location("study_table", ROOT / "benchmarks" / "study_table.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    header, rows = module.read_table(ROOT / "docs" / "solitary_study.md")
    return module, header, rows, module.load_all(ROOT / "docs" / "results")


def test_every_row_of_the_study_table_holds_in_one_summary(table):
    module, header, rows, by_name = table
    assert len(rows) >= 35 and header[1] == "run"
    for row in rows:
        name = module.run_name(header, row)
        where, wrong = module.check_row(header, row, by_name.get(name, []))
        assert wrong == [] and where.endswith(f"summary_{name}.json"), (name, wrong)


def test_every_row_of_the_readme_wide_kernel_table_holds_in_one_summary(table):
    module, _, _, by_name = table
    (doc, marker), = [t for t in module.TABLES if t[0] == "README.md"]
    header, rows = module.read_table(ROOT / doc, marker)
    assert len(rows) >= 13 and header[0] == "run" and "wall [s]" in header
    for row in rows:
        where, wrong = module.check_row(header, row, by_name.get(module.run_name(header, row), []))
        assert wrong == [], (row[0], wrong)
    # the H100 run of q10h24_2d took 117.465 s (mach_dx396_h24): 118, as the table once said, is named
    row = next(r for r in rows if r[0] == "q10h24_2d" and r[header.index("card")] == "H100")
    wall = header.index("wall [s]")
    where, wrong = module.check_row(header, row[:wall] + ["118"] + row[wall + 1:], by_name["q10h24_2d"])
    assert where is None and [w[:2] for w in wrong] == [("wall [s]", "118")]


def test_a_number_off_by_more_than_its_last_digit_is_named(table):
    module, header, rows, by_name = table
    row = next(r for r in rows if r[1].startswith("q03h17_2d"))
    col = header.index("sigma_II")
    assert row[col] == "0.00269"
    for shown, holds in (("0.0027", True), ("0.00270", False), ("0.0026", False)):
        changed = row[:col] + [shown] + row[col + 1:]
        where, wrong = module.check_row(header, changed, by_name["q03h17_2d"])
        assert (wrong == []) is holds, shown
        if not holds:
            assert where is None and wrong[0][:2] == ("sigma_II", shown)
    own = header.index("own error [%]")  # q03h17_2d's: 0.0247 %, paired with sgn_h17_l396
    assert module.check_row(header, row[:own] + ["0.031"] + row[own + 1:], by_name["q03h17_2d"])[1][0][0] == \
        "own error [%]"
    assert module.check_row(header, row, [])[1] == [("run", row[1], "no summary of this name")]
    assert (module.agrees("1,220", 1220.18), module.agrees("1,220", 1221.0), module.agrees("", 3.0)) == \
        (True, False, None)


def test_the_wide_kernel_pages_list_of_sections_is_its_headings():
    """docs/results/wide_kernel/README.md lists its numbered sections at the top: the list is the headings."""
    lines = (ROOT / "docs" / "results" / "wide_kernel" / "README.md").read_text().splitlines()
    headings = [line[3:] for line in lines if line.startswith("## ") and line[3:4].isdigit()]
    start = next(i for i, line in enumerate(lines) if line.startswith("Sections (each a dated measurement"))
    listed = [line for line in lines[start + 2:start + 2 + len(headings) + 1] if line]
    assert listed == headings and len(headings) >= 29
    assert [int(h.split(".")[0]) for h in headings] == list(range(1, len(headings) + 1))
