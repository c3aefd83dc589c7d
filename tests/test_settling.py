"""An SPH run's settling beside its SGN reference's (distsph/analysis/settling.py)."""

import numpy as np
import pytest

from distsph.analysis.settling import pair_with_sgn

T = [3.96, 4.62, 5.28]


def _summary(name, model, depth, column, devs, times=T):
    return {"name": name, "model": model, "depth_used_m": depth, "column_height": column,
            "n_speeds": len(times), "speeds": {"t_s": list(times), "c_minus_cs_over_cs": list(devs)}}


def test_a_run_is_paired_with_the_sgn_reference_of_its_own_lattice():
    """The reference filling the same depth is taken; one 3.5e-4 off (another lattice) is not."""
    sph = _summary("q10", "SPH", 0.103046, 0.17, [-0.0050, -0.0039, -0.0029])
    same = _summary("sgn_l396", "SGN", 0.103046, 0.1704, [-0.0053, -0.0038, -0.0027])
    other = _summary("sgn_l278", "SGN", 0.103010, 0.1698, [-0.0050, -0.0039, -0.0029])
    pair_with_sgn([other, sph, same])
    paired = sph["vs_sgn"]
    diff = np.array([0.0003, -0.0001, -0.0002])
    assert paired["reference"] == "sgn_l396"
    assert paired["per_sample"] == pytest.approx(diff.tolist(), abs=1e-12)
    assert paired["rms"] == pytest.approx(float(np.sqrt(np.mean(diff**2))))
    assert paired["mean"] == pytest.approx(float(diff.mean()))
    assert "vs_sgn" not in same and "vs_sgn" not in other


def test_no_reference_of_the_same_experiment_leaves_the_run_unpaired():
    """Another column, other sample times or no SGN record at all: vs_sgn is None."""
    sph = _summary("q10", "SPH", 0.103046, 0.17, [-0.005, -0.004, -0.003])
    taller = _summary("sgn_h24", "SGN", 0.103046, 0.2418, [0.0, 0.0, 0.0])
    later = _summary("sgn_late", "SGN", 0.103046, 0.1704, [0.0, 0.0, 0.0], times=[4.62, 5.28, 5.94])
    pair_with_sgn([sph, taller, later])
    assert sph["vs_sgn"] is None
    alone = _summary("q05", "SPH", 0.103046, 0.17, [-0.005])
    alone["vs_sgn"] = {"reference": "from an earlier analysis", "rms": 0.001}
    pair_with_sgn([alone])
    assert alone["vs_sgn"] is None


def test_a_sample_without_a_law_speed_is_none_not_nan():
    """An amplitude past the Euler law's range has no deviation (None): the RMS is None, not NaN."""
    sph = _summary("big", "SPH", 0.103046, 0.24, [None, -0.004, -0.003])
    ref = _summary("sgn", "SGN", 0.103046, 0.2418, [0.0, 0.0, 0.0])
    pair_with_sgn([sph, ref])
    assert sph["vs_sgn"]["per_sample"][0] is None and sph["vs_sgn"]["rms"] is None
    assert sph["vs_sgn"]["per_sample"][1:] == pytest.approx([-0.004, -0.003])


def test_a_lattice_that_fills_another_column_pairs_by_its_filled_column():
    """At dx 7.93 mm the 0.17 m column fills 0.1665 m by 0.1268 m, 2 % under the nominal H' (outside
    COLUMN_TOL): the run pairs with its lattice's reference by the filled column, and with no other."""
    sph = _summary("m20", "SPH", 0.103046, 0.17, [0.001, 0.002, 0.003])
    sph["column_filled"], sph["column_width_filled"] = 0.16646, 0.12683
    lattice = _summary("sgn_l793", "SGN", 0.103046, 0.16646, [0.0, 0.001, 0.001])
    lattice["column_filled"], lattice["column_width_filled"] = 0.16646, 0.12683
    finer = _summary("sgn_l396", "SGN", 0.103046, 0.17042, [0.0, 0.0, 0.0])  # the 3.96 mm lattice's column
    pair_with_sgn([finer, sph, lattice])
    assert sph["vs_sgn"]["reference"] == "sgn_l793"
    assert sph["vs_sgn"]["per_sample"] == pytest.approx([0.001, 0.001, 0.002], abs=1e-12)
    wider = dict(lattice, name="sgn_wider", column_width_filled=0.1308)  # same height, 3 % wider
    pair_with_sgn([sph, wider, finer])
    assert sph["vs_sgn"] is None


def test_a_run_sampled_once_more_than_its_reference_pairs_on_the_shared_times():
    """q07h24_2d's crest stays in the stretch to 7.26 s, its reference's to 6.60 s: 7 samples against 6.
    The pair is made on the 6; records sampled at other times, or sharing under MIN_SHARED times, do not pair."""
    sph = _summary("q07", "SPH", 0.103046, 0.24, [-0.010, -0.004, -0.003, -0.002], times=T + [5.94])
    ref = _summary("sgn", "SGN", 0.103046, 0.2418, [-0.012, -0.003, -0.001])
    pair_with_sgn([sph, ref])
    assert sph["vs_sgn"]["t_s"] == T
    assert sph["vs_sgn"]["per_sample"] == pytest.approx([0.002, -0.001, -0.002], abs=1e-12)
    shifted = _summary("sgn", "SGN", 0.103046, 0.2418, [0.0, 0.0, 0.0], times=[4.62, 5.28, 5.94, 6.60])
    pair_with_sgn([sph, shifted])  # 3 of the run's 4 times in a record of 4: under MIN_SHARED
    assert sph["vs_sgn"] is None


def test_records_offset_by_a_sample_pair_on_the_times_they_share():
    """The long channel: the SGN crest, 3 % faster, is in the stretch a sample earlier (7.26 to 10.56 s)
    than the SPH crest (7.92 to 11.22 s). They pair on the 5 shared times; sharing 2 they do not."""
    t_sph = [7.92, 8.58, 9.24, 9.90, 10.56, 11.22]
    sph = _summary("r10", "SPH", 0.103016, 0.2404, [-0.0035, -0.0037, -0.0024, -0.0038, -0.0039, -0.0039], times=t_sph)
    ref = _summary("sgn", "SGN", 0.103016, 0.2404, [0.0006, 0.0007, 0.0005, 0.0005, 0.0005, 0.0004],
                   times=[7.26] + t_sph[:5])
    pair_with_sgn([sph, ref])
    assert sph["vs_sgn"]["t_s"] == t_sph[:5]
    assert sph["vs_sgn"]["per_sample"] == pytest.approx([-0.0042, -0.0042, -0.0029, -0.0043, -0.0043], abs=1e-12)
    early = dict(ref, speeds={"t_s": [5.94, 6.60, 7.26, 7.92, 8.58], "c_minus_cs_over_cs": [0.0] * 5})
    pair_with_sgn([sph, early])
    assert sph["vs_sgn"] is None
