"""The robustness tables (harness.analysis.robustness): each contrast on other finals and with one seed left out."""

import numpy as np
import pytest
from harness_helpers import made_up_results

from harness.analysis import robustness
from harness.analysis.comparisons import Comparison

# a beats b by 10 points on nine seeds; a's seed 9 carries more of the gap than any other
A = [0.8, 0.82, 0.78, 0.8, 0.81, 0.79, 0.8, 0.8, 0.8, 1.0]
B = [0.7, 0.72, 0.68, 0.7, 0.71, 0.69, 0.7, 0.7, 0.7, 0.7]


def _plan(a=A, b=B, eval_tail_repeats=True):
    results = made_up_results({"a": a, "b": b}, eval_tail_repeats=eval_tail_repeats)
    contrasts = (
        Comparison("X", "a", "final_eval", "success", True, "b", paper=0.19),
        Comparison("D", "a", "train_last_10pct", "min_horizontal_distance_m", False, "b"),
    )
    return robustness.Plan("unit", results, contrasts, {"X": "primary", "D": "primary"}, 0.05, {"a": "A", "b": "B"})


def test_leaving_one_seed_out_takes_that_seeds_value_out_of_its_arm_only():
    plan = _plan()
    without = robustness._WithoutOne(plan.results, "a", 9)
    assert list(without.scores("a", "final_eval", "success")) == A[:9]
    assert list(without.scores("b", "final_eval", "success")) == B


def test_every_success_contrast_is_read_on_each_final_and_a_distance_contrast_on_its_own_once():
    table = robustness.robustness_table(_plan())
    assert list(table.loc[table["id"] == "X", "source"]) == list(robustness.SOURCES)
    assert list(table.loc[table["id"] == "D", "source"]) == ["train_last_10pct"]
    registered = table[table["registered"]].set_index("id")
    assert set(registered.index) == {"X", "D"} and registered.loc["X", "source"] == "final_eval"
    x = registered.loc["X"]
    assert x["estimate"] == pytest.approx(np.mean(A) - np.mean(B)) and x["direction"] == "better"
    assert x["loo_largest_change_without"] == "A seed 9"  # the seed farthest from its arm's mean
    assert x["loo_largest_change"] == pytest.approx(np.mean(A) - np.mean(A[:9]))


def test_a_verdict_that_one_seed_carries_is_named(tmp_path, monkeypatch):
    a = [0.8] * 9 + [0.3]  # without seed 9 the gap grows; with it the interval reaches 0
    b = [0.7, 0.72, 0.68, 0.7, 0.71, 0.69, 0.7, 0.7, 0.7, 0.7]
    plan = _plan(a, b, eval_tail_repeats=False)  # the evaluation before the last is 0: the mean of the last 4 differs
    table = robustness.robustness_table(plan)
    registered = table[table["registered"] & (table["id"] == "X")].iloc[0]
    assert "without A seed 9" in registered["loo_flips"]
    table.to_csv(tmp_path / "unit_robustness.csv", index=False)
    monkeypatch.setattr(robustness, "READINGS", ("unit",))
    found = robustness.fragilities(tmp_path)
    assert found[("unit", "X")].rests_on_one_seed and not found[("unit", "X")].depends_on_the_final
    assert "rests on one seed (" in robustness.fragility_section(tmp_path)


def test_the_committed_robustness_tables_regenerate_byte_for_byte(tmp_path):
    import filecmp
    import shutil
    from pathlib import Path

    from harness.store import TABLES_DIR

    root = Path(__file__).resolve().parents[1]
    tables = tmp_path / "tables"
    shutil.copytree(TABLES_DIR, tables)
    written = robustness.write_robustness(root / "results" / "runs", tables)
    assert {p.name for p in written} == {f"{r}_robustness.{ext}" for r in robustness.READINGS for ext in ("csv", "md")}
    assert [p.name for p in written if not filecmp.cmp(p, TABLES_DIR / p.name, shallow=False)] == []
