"""The comparison registry's evaluator (harness.analysis.comparisons) on hand-made per-seed values."""

import numpy as np
import pytest
from harness_helpers import made_up_results

from harness.analysis import words
from harness.analysis.comparisons import Comparison, evaluate
from harness.analysis.stats import difference_ci, permutation_p_value, welch_interval

A, B = [0.9, 0.8, 1.0, 0.7], [0.5, 0.6, 0.4, 0.6]


def test_one_arm_against_the_papers_value_and_two_arms_oriented_so_that_positive_is_better():
    results = made_up_results({"a": A, "b": B})
    table = evaluate(
        results,
        [
            Comparison("one", "a", "final_eval", "success", True, paper=0.96),
            Comparison("success", "a", "final_eval", "success", True, "b", paper=0.19),
            Comparison("distance", "a", "train_last_10pct", "min_horizontal_distance_m", False, "b"),
            Comparison("relative", "b", "final_eval", "success", True, "a", relative=True, rule="none"),
        ],
    ).set_index("id")
    assert table.loc["one", "estimate"] == pytest.approx(0.85) and table.loc["one", "verdict"] == words.CONSISTENT
    assert table.loc["one", "ci_high"] < 0.96 <= table.loc["one", "welch_high"]  # the wider t interval reaches 96%
    assert table.loc["success", "estimate"] == pytest.approx(0.325) and table.loc["success", "verdict"] == words.CONSISTENT
    assert table.loc["distance", "estimate"] == pytest.approx(-0.325)  # a is farther: worse
    assert table.loc["relative", "estimate"] == pytest.approx(-0.325 / 0.85) and table.loc["relative", "verdict"] == ""
    expected = difference_ci(np.array(A), np.array(B), relative=False)
    assert (table.loc["success", "ci_low"], table.loc["success", "ci_high"]) == (expected["ci_low"], expected["ci_high"])
    assert table.loc["success", "p_permutation"] == permutation_p_value(A, B) == table.loc["distance", "p_permutation"]
    assert (table.loc["success", "welch_low"], table.loc["success", "welch_high"]) == welch_interval(A, B)
    assert table.loc["distance", "welch_low"] == pytest.approx(-welch_interval(A, B)[1])
    assert table.loc["success", "detectable_t"] > table.loc["success", "detectable"] > 0  # t quantiles are wider


def test_what_a_comparison_cannot_say_is_said_and_what_says_nothing_is_left_out():
    few = made_up_results({"a": A[:2], "b": B[:2]})
    row = evaluate(few, [Comparison("x", "a", "final_eval", "success", True, "b", paper=0.19)]).iloc[0]
    assert row["verdict"] == "not testable" and row["reason"].startswith("fewer than 3 seeds")
    zero = made_up_results({"a": A, "b": [0.0] * 4})
    row = evaluate(zero, [Comparison("x", "a", "final_eval", "success", True, "b", True, 0.19)]).iloc[0]
    assert not row["defined"] and row["verdict"] == "not testable" and "rate is 0" in row["reason"]
    eased = made_up_results({"a": A, "b": B}, success_horizontal_m=0.1)
    row = evaluate(eased, [Comparison("x", "a", "final_eval", "success", True, "b", paper=0.19)]).iloc[0]
    assert row["verdict"] == "not the paper's task"
    left_out = [
        Comparison("missing arm", "a", "final_eval", "success", True, "c"),
        Comparison("tail repeats final", "a", "eval_last_10pct", "success", True, "b"),
    ]
    assert evaluate(made_up_results({"a": A, "b": B}), left_out).empty
    assert list(evaluate(made_up_results({"a": A, "b": B}, eval_tail_repeats=False), left_out)["id"]) == ["tail repeats final"]


def test_a_comparison_that_cannot_be_read_is_refused_when_written():
    with pytest.raises(ValueError, match="rule 'vote'"):
        Comparison("x", "a", "final_eval", "success", True, "b", rule="vote")
    with pytest.raises(ValueError, match="needs an arm"):
        Comparison("x", "a", "final_eval", "success", True, relative=True)
