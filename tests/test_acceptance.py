"""The report's three checks per resolution series (distsph/analysis/acceptance.py), on made-up summaries."""

import pytest

from distsph.analysis import acceptance, wave


def _run(name, delta, sigma, rms_c1, gap, h=0.17, mach=0.025):
    return {"name": name, "delta": delta, "sigma_II": sigma, "rms_c1": rms_c1, "column_height": h,
            "mean_abs_c1_minus_c2_over_c0": gap, "scheme": {"physics.mach": mach}}


def test_a_converging_series_that_separates_the_theories_passes_all_three():
    runs = [_run("fine", 0.0087, 0.0010, 0.011, 0.0092), _run("coarse", 0.0173, 0.0030, 0.011, 0.0092),
            _run("mid", 0.0122, 0.0020, 0.011, 0.0092)]
    (row,) = acceptance.checks(runs)
    assert row["runs"] == ["coarse", "mid", "fine"] and row["sigma_II"] == [0.0030, 0.0020, 0.0010]
    assert (row["nearer_c1"], row["falls"], row["separates"]) == ([], True, True)
    assert row["half_gap"] == 0.0046


def test_each_check_fails_on_its_own():
    flat = [_run("a", 0.0173, 0.0026, 0.011, 0.0092), _run("b", 0.0122, 0.0032, 0.011, 0.0092),
            _run("c", 0.0087, 0.0026, 0.011, 0.0092)]
    (row,) = acceptance.checks(flat)
    assert (row["nearer_c1"], row["falls"], row["separates"]) == ([], False, True)  # sigma_II 0.0026, 0.0032, 0.0026
    (row,) = acceptance.checks([_run("a", 0.02, 0.040, 0.030, 0.05), _run("b", 0.01, 0.02, 0.03, 0.01)])
    assert (row["nearer_c1"], row["falls"], row["separates"]) == (["a"], True, False)


def test_series_are_fig5s_and_one_delta_cannot_fall():
    runs = [_run("h17", 0.0173, 0.0026, 0.011, 0.0092), _run("h24", 0.0173, 0.0045, 0.047, 0.044, h=0.24),
            _run("h24m", 0.0087, 0.003, 0.047, 0.044, h=0.24, mach=0.05),
            {**_run("sgn", None, 0.0018, 0.009, 0.008), "model": "SGN"}]
    rows = {r["series"]: r for r in acceptance.checks(runs)}
    assert set(rows) == {"H' = 0.17 m", "H' = 0.24 m, mach 0.025", "H' = 0.24 m, mach 0.05"}
    assert all(r["falls"] is None for r in rows.values())
    twice = acceptance.checks([_run("a", 0.0173, 0.003, 0.01, 0.01), _run("b", 0.0173, 0.002, 0.01, 0.01)])
    assert twice[0]["falls"] is None  # the same delta twice: no order to judge


def test_the_report_section_names_what_failed():
    runs = [_run("a", 0.0173, 0.0026, 0.011, 0.0092), _run("b", 0.0087, 0.0030, 0.002, 0.0092)]
    text = "\n".join(acceptance.markdown_lines(runs))
    assert "## Do the speeds separate c1 from c2?" in text
    assert "| all runs | a, b | 0.0026, 0.003 | **no**: b | **no** | yes (0.003 against 0.0046) |" in text
    assert acceptance.markdown_lines([]) == []


def test_a_series_whose_lattices_fill_other_depths_is_named():
    runs = [{**_run("a", 0.0173, 0.0026, 0.011, 0.0092), "depth_filled": 0.103046},
            {**_run("b", 0.0130, 0.0032, 0.011, 0.0092), "depth_filled": 0.10404},
            {**_run("c", 0.0087, 0.0026, 0.011, 0.0092), "depth_filled": 0.103046}]
    (row,) = acceptance.checks(runs)
    assert row["filled"]["depth_filled"] == [0.103046, 0.10404, 0.103046] and row["agree"]["depth_filled"] is False
    text = "\n".join(acceptance.markdown_lines(runs))
    assert "fill different still-water depths (a 0.1030 m, b 0.1040 m, c 0.1030 m)" in text
    same = [{**r, "depth_filled": 0.103046 * (1 + 5e-4 * i)} for i, r in enumerate(runs)]
    (row,) = acceptance.checks(same)
    assert row["agree"]["depth_filled"] is True and "still-water depths" not in "\n".join(acceptance.markdown_lines(same))
    (row,) = acceptance.checks([_run("old", 0.0173, 0.003, 0.01, 0.01), runs[1]])
    assert row["agree"]["depth_filled"] is None  # one recorded depth: nothing to compare


def test_a_series_whose_lattices_fill_other_columns_is_named():
    # section 17: at dx 2.78 mm the 0.17 m column fills 0.1698 m, at 3.96 and 1.98 mm 0.1704 m, one depth
    runs = [{**_run(n, d, s, 0.011, 0.0092), "depth_filled": 0.1030, "column_filled": c}
            for n, d, s, c in (("a", 0.0173, 0.0026, 0.17044), ("b", 0.0122, 0.0027, 0.16981),
                               ("c", 0.0087, 0.0026, 0.17044))]
    (row,) = acceptance.checks(runs)
    assert row["agree"] == {"depth_filled": True, "column_filled": False, "column_width_filled": None,
                            "back_wall_gap_dx": None}
    text = "\n".join(acceptance.markdown_lines(runs))
    assert "fill different column heights (a 0.1704 m, b 0.1698 m, c 0.1704 m), so" in text
    assert "still-water depths" not in text
    both = [{**r, "depth_filled": 0.1030 + 0.001 * (r["name"] == "b")} for r in runs]
    assert "still-water depths (a 0.1030 m, b 0.1040 m, c 0.1030 m) and column heights" in \
        "\n".join(acceptance.markdown_lines(both))
    wide = [{**r, "column_width_filled": 0.1308 + 0.001 * (r["name"] == "c")} for r in runs]
    assert "column heights (a 0.1704 m, b 0.1698 m, c 0.1704 m) and column widths (a 0.1308 m, b 0.1308 m, " \
        "c 0.1318 m), so" in "\n".join(acceptance.markdown_lines(wide))
    same = [{**r, "column_filled": 0.17044} for r in runs]
    assert acceptance.checks(same)[0]["agree"]["column_filled"] is True
    assert "column heights" not in "\n".join(acceptance.markdown_lines(same))


def test_a_series_of_two_dam_breaks_is_judged_again_on_each():
    # section 17's smaller column: 3.96 and 1.98 mm fill 0.1704 m, 2.78 mm 0.1698 m (sigma_II as measured)
    runs = [{**_run(n, d, s, 0.011, 0.0092), "depth_filled": 0.10305, "column_filled": c,
             "column_width_filled": 0.1308}
            for n, d, s, c in (("q10", 0.0173, 0.002624, 0.17044), ("q07", 0.0122, 0.002736, 0.16981),
                               ("q05", 0.0087, 0.002552, 0.17044))]
    (row,) = acceptance.checks(runs)
    assert row["falls"] is False
    assert row["experiments"] == [{"runs": ["q10", "q05"], "sigma_II": [0.002624, 0.002552], "falls": True}]
    text = "\n".join(acceptance.markdown_lines(runs))
    assert "Of one dam break, q10, q05 (sigma_II 0.002624, 0.002552): (2) yes." in text
    rising = [{**r, "sigma_II": 0.003} if r["name"] == "q05" else r for r in runs]
    assert acceptance.checks(rising)[0]["experiments"][0]["falls"] is False
    # one dam break: no split; a run that lacks an extent cannot be placed in one
    same = [{**r, "column_filled": 0.17044} for r in runs]
    assert acceptance.checks(same)[0]["experiments"] == []
    unknown = [{**r, "column_width_filled": None} if r["name"] == "q05" else r for r in runs]
    assert acceptance.checks(unknown)[0]["experiments"] == []
    assert "In no dam break, since its summary lacks a filled extent (written before 2026-12-18): q05." \
        in "\n".join(acceptance.markdown_lines(unknown))
    assert "In no dam break" not in text


def test_a_series_whose_columns_sit_at_other_gaps_from_the_back_wall_is_two_dam_breaks():
    # series C's larger column: r10h24_2d_long 0.20 dx, r05h24_2d_long 0.90 dx (section 24: 0.52 -> 0.90 dx
    # made the wave 1.4 % lower and sigma_II 20 % smaller); series B's q10h17_2d 0.43, q05h17_2d 0.37 dx
    fill = {"depth_filled": 0.1030, "column_filled": 0.2404, "column_width_filled": 0.1297}
    runs = [{**_run("coarse", 0.0167, 0.00115, 0.040, 0.039), **fill, "back_wall_gap_dx": 0.20},
            {**_run("fine", 0.0083, 0.00070, 0.037, 0.037), **fill, "back_wall_gap_dx": 0.90}]
    (row,) = acceptance.checks(runs)
    assert row["falls"] is True and row["agree"]["back_wall_gap_dx"] is False and row["experiments"] == []
    assert acceptance.other_dam_breaks(runs) == {"coarse"}
    text = "\n".join(acceptance.markdown_lines(runs))
    assert ("the lattices leave different gaps between their last lattice column and the wall x = L "
            "(coarse 0.20 dx, fine 0.90 dx), so") in text
    assert "still-water depths" not in text and "domain.length that fits" in text
    near = [dict(runs[0], back_wall_gap_dx=0.43), dict(runs[1], back_wall_gap_dx=0.37)]
    (row,) = acceptance.checks(near)
    assert row["agree"]["back_wall_gap_dx"] is True and acceptance.other_dam_breaks(near) == set()
    assert "wall x = L" not in "\n".join(acceptance.markdown_lines(near))
    unknown = [dict(runs[0], back_wall_gap_dx=None), runs[1], {**runs[1], "name": "finer", "delta": 0.0042}]
    (row,) = acceptance.checks(unknown)  # a gap not recorded is not a difference; the recorded ones agree
    assert row["agree"]["back_wall_gap_dx"] is True and acceptance.other_dam_breaks(unknown) == set()


def test_beyond_the_checks_the_finest_run_is_asked_whether_it_tells_c2_from_its_own_law():
    # section 26's larger column: fr05h24_2d_long 0.39 % of c0 from the Euler law, which lies 0.33 % from c2
    law = {"soliton_law": "Euler", "mean_abs_cs_minus_c2_over_c0": 0.0033}
    runs = [{**_run("coarse", 0.0167, 0.00168, 0.039, 0.038), **law, "rms_soliton": 0.0047},
            {**_run("fine", 0.0083, 0.00074, 0.038, 0.037), **law, "rms_soliton": 0.0039}]
    (row,) = acceptance.checks(runs)
    assert (row["falls"], row["separates"], row["tells_law"]) == (True, True, False)
    assert row["law"] == ("Euler", 0.0039, 0.00165)
    text = "\n".join(acceptance.markdown_lines(runs))
    assert ("all runs, beyond the three checks: at the smallest delta, the RMS against the exact Euler "
            "solitary-wave law is 0.0039 against half the law's mean distance from c2, 0.0016: the speeds tell c2 "
            "from the Euler law: **no**.") in text
    on_the_law = [runs[0], dict(runs[1], rms_soliton=0.0005)]
    assert acceptance.checks(on_the_law)[0]["tells_law"] is True
    older = [runs[0], {k: v for k, v in runs[1].items() if k != "mean_abs_cs_minus_c2_over_c0"}]
    (row,) = acceptance.checks(older)  # the finest summary lacks the distance: nothing asked, nothing said
    assert (row["law"], row["tells_law"]) == (None, None)
    assert acceptance.checks([runs[0], dict(runs[1], rms_soliton=float("nan"))])[0]["law"] is None  # no speeds
    assert "beyond the three checks" not in "\n".join(acceptance.markdown_lines(older))


def _speeds(run, t, c_over_c2, depth=0.103, A_over_H=0.25):
    """``run`` with a speed record: samples at times ``t`` [s], each c = c2 (1 + c_over_c2[k])."""
    c0 = (9.81 * depth) ** 0.5
    c2 = float(wave.c2(A_over_H, c0))
    return {**run, "depth_used_m": depth, "c0_m_s": c0,
            "speeds": {"t_s": list(t), "A_m": [A_over_H * depth] * len(t), "c_m_s": [c2 * (1 + e) for e in c_over_c2]}}


def test_a_record_cut_short_is_judged_again_over_the_samples_every_run_shares():
    # q03h17_2d's record ended at 8.05 s, before the stretch's seventh speed (7.92 s): six samples
    # against seven; its sigma_II over six is larger than the coarser runs' over seven, but not over six
    t7 = [3.96, 4.62, 5.28, 5.94, 6.60, 7.26, 7.92]
    coarse = _speeds(_run("coarse", 0.0173, 0.0026, 0.011, 0.0092), t7, [-0.004, -0.003, 0, 0, 0, 0, 0])
    fine = _speeds(_run("fine", 0.0087, 0.0020, 0.011, 0.0092), t7[:6], [-0.002, -0.002, 0, 0, 0, 0])
    (row,) = acceptance.checks([coarse, fine])
    sh = row["shared"]
    assert sh["t"] == t7[:6] and sh["falls"] is True
    c0, c2 = coarse["c0_m_s"], coarse["speeds"]["c_m_s"][-1]  # the last sample lies on c2
    want = [(sum(e * e for e in es) / 6) ** 0.5 * c2 / c0 for es in ([0.004, 0.003], [0.002, 0.002])]
    assert abs(sh["sigma_II"][0] - want[0]) < 1e-12 and abs(sh["sigma_II"][1] - want[1]) < 1e-12
    text = "\n".join(acceptance.markdown_lines([coarse, fine]))
    assert "over the 6 they all share (t = 3.96, 4.62, 5.28, 5.94, 6.60, 7.26 s)" in text and "(2) yes." in text
    worse = _speeds(fine, t7[:6], [-0.005, -0.004, 0, 0, 0, 0])
    assert acceptance.checks([coarse, worse])[0]["shared"]["falls"] is False
    # the same times (to float64 rounding): nothing to add; a run without speeds: nothing to compare
    same = _speeds(fine, [v + 1e-9 for v in t7], [0] * 7)
    assert acceptance.checks([coarse, same])[0]["shared"] is None
    assert acceptance.checks([coarse, _run("bare", 0.0087, 0.002, 0.011, 0.0092)])[0]["shared"] is None
    assert "sample times" not in "\n".join(acceptance.markdown_lines([coarse, same]))
    apart = _speeds(fine, [8.5, 9.0], [0, 0])
    assert acceptance.checks([coarse, apart])[0]["shared"] == {"t": [], "sigma_II": None, "falls": None}
    assert "share no sample time" in "\n".join(acceptance.markdown_lines([coarse, apart]))


def test_beyond_the_checks_the_schemes_own_error_is_asked_to_fall():
    # series B's smaller column: sigma_II 0.00262, 0.00255, 0.00269 while the own error falls 0.062, 0.032, 0.025 %
    own = {"coarse": 0.00062, "mid": 0.00032, "fine": 0.00025}
    runs = [{**_run(n, d, s, 0.011, 0.0094), "vs_sgn": {"rms": own[n]}}
            for n, d, s in (("coarse", 0.0173, 0.00262), ("mid", 0.0087, 0.00255), ("fine", 0.0058, 0.00269))]
    (row,) = acceptance.checks(runs)
    assert (row["falls"], row["own"], row["own_falls"]) == (False, [0.00062, 0.00032, 0.00025], True)
    text = "\n".join(acceptance.markdown_lines(runs))
    assert ("all runs, beyond the three checks: the scheme's own error (the speeds' settling less their SGN "
            "reference's, RMS) is 0.062, 0.032, 0.025 % from the largest delta to the smallest: falls with "
            "delta: yes.") in text
    rising = [dict(r, vs_sgn={"rms": v}) for r, v in zip(runs, (0.0077, 0.0180, 0.0196))]  # series B, larger
    assert acceptance.checks(rising)[0]["own_falls"] is False
    unpaired = [runs[0], dict(runs[1], vs_sgn=None), runs[2]]
    (row,) = acceptance.checks(unpaired)
    assert (row["own"][1], row["own_falls"]) == (None, None)
    assert "own error" not in "\n".join(acceptance.markdown_lines(unpaired))


def test_beyond_the_checks_the_speeds_of_successive_lattices_are_asked_to_converge():
    # series B-fit: sigma_II rises at the third lattice while the lattices' speeds draw together
    t = [3.96, 4.62, 5.28]
    coarse = _speeds(_run("coarse", 0.0173, 0.00271, 0.011, 0.0094), t, [-0.0051, -0.0027, -0.0023])
    mid = _speeds(_run("mid", 0.0087, 0.00259, 0.011, 0.0094), t, [-0.0047, -0.0029, -0.0021])
    fine = _speeds(_run("fine", 0.0058, 0.00266, 0.011, 0.0094), t + [5.94], [-0.0046, -0.0030, -0.0022, 0.0])
    (row,) = acceptance.checks([fine, coarse, mid])
    assert row["falls"] is False and row["steps_fall"] is True
    c = lambda e: 1 + e  # noqa: E731  (c / c2)
    rms = lambda a, b: (sum(((c(y) - c(x)) / c(y)) ** 2 for x, y in zip(a, b)) / len(a)) ** 0.5  # noqa: E731
    expect = [rms([-0.0051, -0.0027, -0.0023], [-0.0047, -0.0029, -0.0021]),
              rms([-0.0047, -0.0029, -0.0021], [-0.0046, -0.0030, -0.0022])]  # fine's 5.94 s sample is not shared
    assert row["steps"] == [pytest.approx(expect[0], rel=1e-9), pytest.approx(expect[1], rel=1e-9)]
    text = "\n".join(acceptance.markdown_lines([coarse, mid, fine]))
    assert (f"all runs, beyond the three checks: the per-sample speeds of successive lattices, at the times each "
            f"pair shares, differ by (RMS, %) coarse to mid {100 * expect[0]:.2g}, mid to fine "
            f"{100 * expect[1]:.2g}: falls with delta: yes.") in text
    apart = _speeds(fine, [8.5, 9.0], [-0.001, 0.0])  # the pair shares no sample: not judged
    (row,) = acceptance.checks([coarse, mid, apart])
    assert row["steps"][1] is None and row["steps_fall"] is None
    assert "mid to fine -" in "\n".join(acceptance.markdown_lines([coarse, mid, apart]))
    drifting = _speeds(fine, t, [-0.0020, -0.0060, 0.0010])
    assert acceptance.checks([coarse, mid, drifting])[0]["steps_fall"] is False
    bare = [_run("a", 0.0173, 0.0026, 0.011, 0.0092), _run("b", 0.0087, 0.0025, 0.011, 0.0092)]
    assert acceptance.checks(bare)[0]["steps"] == [None]
    assert "successive lattices" not in "\n".join(acceptance.markdown_lines(bare))


def test_numbers_set_side_by_side_read_differently_where_they_differ():
    """Check 3 once read "no (0.021 against 0.021)": the digits grow until neighbours that differ do."""
    assert acceptance._distinct([0.020613, 0.020560]) == ["0.02061", "0.02056"]
    assert acceptance._distinct([0.0058, 0.0157, None]) == ["0.0058", "0.016", "-"]
    assert acceptance._distinct([0.0026, 0.0026]) == ["0.0026", "0.0026"]  # equal values stay short
