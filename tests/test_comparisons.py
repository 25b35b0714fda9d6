"""The comparison registry's evaluator (harness.analysis.comparisons) on hand-made per-seed values."""

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from harness.analysis.comparisons import Comparison, evaluate
from harness.analysis.results import Arm, Results
from harness.analysis.stats import difference_ci, permutation_p_value, welch_interval
from harness.config import load_run_config

OTHER = {"return": 0.0, "final_horizontal_distance_m": 0.0, "final_angle_deg": 0.0, "final_height_m": 0.0}


def _results(values: dict[str, list[float]], eval_tail_repeats: bool = True, **env) -> Results:
    """Arms whose per-seed success and distance are ``values[arm]`` in training and at the final evaluation; with
    ``eval_tail_repeats`` False, 20 evaluations whose last 10% (two) differ from the final one."""
    config = load_run_config("paper")
    config = dataclasses.replace(config, env=dataclasses.replace(config.env, **env))
    episodes, evals = [], []
    for arm, seeds in values.items():
        for seed, v in enumerate(seeds):
            episodes.append({"algo": arm, "seed": seed, "episode": 1, "success": v, "min_horizontal_distance_m": v, **OTHER})
            marks = [(0, v), (1, v)] if eval_tail_repeats else [(e, 0.0 if e == 18 else v) for e in range(20)]
            for episode, value in marks:
                evals.append({"algo": arm, "seed": seed, "episode": episode, "success_rate": value, **OTHER})
                evals[-1]["min_horizontal_distance_m"] = value
    arms = {arm: Arm("unit", arm) for arm in values}
    configs = {arm: config for arm in values}
    return Results("unit", arms, configs, pd.DataFrame(episodes), pd.DataFrame(evals), pd.DataFrame(), Path("."))


A, B = [0.9, 0.8, 1.0, 0.7], [0.5, 0.6, 0.4, 0.6]


def test_one_arm_against_the_papers_value_and_two_arms_oriented_so_that_positive_is_better():
    results = _results({"a": A, "b": B})
    table = evaluate(
        results,
        [
            Comparison("one", "a", "final_eval", "success", True, paper=0.96),
            Comparison("success", "a", "final_eval", "success", True, "b", paper=0.19),
            Comparison("distance", "a", "train_last_10pct", "min_horizontal_distance_m", False, "b"),
            Comparison("relative", "b", "final_eval", "success", True, "a", relative=True, rule="none"),
        ],
    ).set_index("id")
    assert table.loc["one", "estimate"] == pytest.approx(0.85) and table.loc["one", "verdict"] == "not reproduced"
    assert table.loc["success", "estimate"] == pytest.approx(0.325) and table.loc["success", "verdict"] == "reproduced"
    assert table.loc["distance", "estimate"] == pytest.approx(-0.325)  # a is farther: worse
    assert table.loc["relative", "estimate"] == pytest.approx(-0.325 / 0.85) and table.loc["relative", "verdict"] == ""
    expected = difference_ci(np.array(A), np.array(B), relative=False)
    assert (table.loc["success", "ci_low"], table.loc["success", "ci_high"]) == (expected["ci_low"], expected["ci_high"])
    assert table.loc["success", "p_permutation"] == permutation_p_value(A, B) == table.loc["distance", "p_permutation"]
    assert (table.loc["success", "welch_low"], table.loc["success", "welch_high"]) == welch_interval(A, B)
    assert table.loc["distance", "welch_low"] == pytest.approx(-welch_interval(A, B)[1])
    assert table.loc["success", "detectable_t"] > table.loc["success", "detectable"] > 0  # t quantiles are wider


def test_what_a_comparison_cannot_say_is_said_and_what_says_nothing_is_left_out():
    few = _results({"a": A[:2], "b": B[:2]})
    row = evaluate(few, [Comparison("x", "a", "final_eval", "success", True, "b", paper=0.19)]).iloc[0]
    assert row["verdict"] == "not testable" and row["reason"].startswith("fewer than 3 seeds")
    zero = _results({"a": A, "b": [0.0] * 4})
    row = evaluate(zero, [Comparison("x", "a", "final_eval", "success", True, "b", True, 0.19)]).iloc[0]
    assert not row["defined"] and row["verdict"] == "not testable" and "rate is 0" in row["reason"]
    eased = _results({"a": A, "b": B}, success_horizontal_m=0.1)
    row = evaluate(eased, [Comparison("x", "a", "final_eval", "success", True, "b", paper=0.19)]).iloc[0]
    assert row["verdict"] == "not the paper's task"
    left_out = [
        Comparison("missing arm", "a", "final_eval", "success", True, "c"),
        Comparison("tail repeats final", "a", "eval_last_10pct", "success", True, "b"),
    ]
    assert evaluate(_results({"a": A, "b": B}), left_out).empty
    assert list(evaluate(_results({"a": A, "b": B}, eval_tail_repeats=False), left_out)["id"]) == ["tail repeats final"]


def test_a_comparison_that_cannot_be_read_is_refused_when_written():
    with pytest.raises(ValueError, match="rule 'vote'"):
        Comparison("x", "a", "final_eval", "success", True, "b", rule="vote")
    with pytest.raises(ValueError, match="needs an arm"):
        Comparison("x", "a", "final_eval", "success", True, relative=True)
