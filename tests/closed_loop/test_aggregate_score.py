"""The suite's single score: the mean SoC-corrected gap with its one-sided interval from the baselines' estimates and
its standard error across cases; a mistuned ECMS ranks below the adaptive one."""

import numpy as np
import pytest

from dp_hev.closed_loop.suite import aggregate_score, format_aggregate, format_leaderboard, score, write_score_outputs
from dp_hev.controllers import AdaptiveEcms, MistunedEcms


def _row(case, gap, upper, violations=()):
    return {"case": case, "soc_corrected_gap_pct": gap, "soc_corrected_gap_upper_pct": upper,
            "violations": list(violations)}


def test_aggregate_by_hand():
    rows = [_row("a", 1.0, 1.5), _row("b", 3.0, 3.1, ["final_soc"]), {"case": "c", "error": "raised"},
            _row("d", -1.0, 0.2)]
    agg = aggregate_score(rows)
    assert agg["cases"] == 4 and agg["cases_failed"] == ["c"] and agg["cases_with_violations"] == ["b"]
    assert agg["mean_soc_corrected_gap_pct"] == pytest.approx(1.0)
    assert agg["mean_soc_corrected_gap_upper_pct"] == pytest.approx((1.5 + 3.1 + 0.2) / 3)
    assert agg["standard_error_across_cases_pct"] == pytest.approx(np.std([1.0, 3.0, -1.0], ddof=1) / np.sqrt(3))
    assert agg["worst_case"] == "b" and agg["worst_soc_corrected_gap_pct"] == 3.0
    line = format_aggregate(agg)
    assert "+1.00 %" in line and "FAILED: c" in line and "violations in b" in line and "\n" not in line
    one = aggregate_score([_row("a", 0.5, 0.7)])
    assert one["standard_error_across_cases_pct"] is None and "standard error" not in format_aggregate(one)
    none = aggregate_score([{"case": "x", "error": "nan"}])
    assert none["mean_soc_corrected_gap_pct"] is None and "all 1 cases failed" in format_aggregate(none)


@pytest.mark.slow
def test_a_mistuned_ecms_ranks_below_the_adaptive_one_and_the_outputs_show_the_score(tmp_path):
    good = score(AdaptiveEcms, "quick")             # the shipped baselines of record: nothing solved
    bad = score(MistunedEcms, "quick")
    g, b = good["aggregate"], bad["aggregate"]
    assert g["cases"] == b["cases"] == 2 and not g["cases_failed"] and not b["cases_failed"]
    assert b["mean_soc_corrected_gap_pct"] > g["mean_soc_corrected_gap_upper_pct"] + 1.0
    for agg in (g, b):
        assert agg["mean_soc_corrected_gap_pct"] <= agg["mean_soc_corrected_gap_upper_pct"]
    assert format_aggregate(g) in format_leaderboard(good, "AdaptiveEcms")
    files = write_score_outputs(good, tmp_path, "AdaptiveEcms")
    import json
    doc = json.loads((tmp_path / "results.json").read_text())["aggregate"]
    assert doc["mean_soc_corrected_gap_pct"] == pytest.approx(g["mean_soc_corrected_gap_pct"])
    assert (tmp_path / "gaps.png").stat().st_size > 10_000 and files["figure"].endswith("gaps.png")
