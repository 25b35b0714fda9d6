"""Statistics against hand-computed values, and the aggregate tables on a synthetic results store."""

import dataclasses

import numpy as np
import pandas as pd
import pytest
from harness_helpers import fake_trial

from harness.analysis import paper
from harness.analysis.stats import (
    bootstrap_ci,
    difference_ci,
    first_crossing,
    format_ci,
    iqm,
    mean_and_band,
    smooth,
    summarize,
)
from harness.analysis.tables import episodes_to_threshold, final_table, headline_table, write_tables
from harness.finals import per_seed_final, tail_mean
from harness.store import write_json, write_table


def test_point_estimates_by_hand():
    assert iqm(np.array([1.0, 2.0, 3.0, 4.0])) == pytest.approx(2.5)
    assert iqm(np.array([0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 100.0])) == pytest.approx(1.0)
    assert tail_mean(np.arange(20.0), 0.1) == pytest.approx(18.5)  # last 2 of 20
    assert tail_mean(np.arange(5.0), 0.1) == 4.0  # at least one element
    np.testing.assert_allclose(smooth(np.array([1.0, 2.0, 3.0, 4.0]), 2), [1.0, 1.5, 2.5, 3.5])
    assert first_crossing(np.array([10, 20, 30]), np.array([0.1, 0.85, 0.9]), 0.8) == 20
    assert np.isnan(first_crossing(np.array([10, 20]), np.array([0.1, 0.2]), 0.8))
    s = summarize(np.array([0.2, 0.4, 0.6]))
    assert s["n"] == 3 and s["mean"] == pytest.approx(0.4) and s["std"] == pytest.approx(0.2)


def test_bootstrap_intervals_are_seeded_and_sensible():
    values = np.array([0.1, 0.5, 0.9, 0.4, 0.6])
    low, high = bootstrap_ci(values, seed=3)
    assert (low, high) == bootstrap_ci(values, seed=3)
    assert low < values.mean() < high and values.min() <= low and high <= values.max()
    assert bootstrap_ci(np.full(4, 0.7)) == (pytest.approx(0.7), pytest.approx(0.7))
    d = difference_ci(np.array([0.9, 1.0, 0.95]), np.array([0.7, 0.8, 0.75]), relative=False)
    assert d["estimate"] == pytest.approx(0.2) and d["ci_low"] > 0
    r = difference_ci(np.array([0.9, 1.0, 0.95]), np.array([0.7, 0.8, 0.75]), relative=True)
    assert r["estimate"] == pytest.approx(0.2 / 0.75)
    middle, low_band, high_band = mean_and_band(np.array([[0.0, 1.0], [2.0, 3.0]]))
    np.testing.assert_allclose(middle, [1.0, 2.0])
    assert np.all(low_band <= middle) and np.all(middle <= high_band)


def test_one_seed_has_no_interval():
    assert np.isnan(bootstrap_ci(np.array([0.7]))).all()
    d = difference_ci(np.array([0.9]), np.array([0.7, 0.8]), relative=False)
    assert d["estimate"] == pytest.approx(0.15) and np.isnan([d["ci_low"], d["ci_high"]]).all()
    assert np.isnan(mean_and_band(np.array([[0.0, 1.0]]))[1]).all()
    assert format_ci(0.8, np.nan, np.nan, 100, ".1f", "%") == "80.0% [n/a]"
    assert format_ci(-0.034, -0.05, 0.01, 100, "+.1f", " cm") == "-3.4 cm [-5.0, +1.0]"


def _synthetic_store(root, profile="unit", algos=("cd_maddpg", "ddpg_single")):
    """Two algorithms x 2 seeds, 10 episodes each, with values chosen so the tables can be checked by hand."""
    for algo, offset in zip(algos, (0.5, 0.0)):
        for seed in (0, 1):
            folder = root / profile / algo / f"seed_{seed}"
            success = np.zeros(10)
            success[-2:] = 1.0 if (algo == "cd_maddpg" or seed == 0) else 0.0  # last 10% = last episode
            distance = np.linspace(0.2, 0.02 + 0.02 * seed + (0.0 if algo == "cd_maddpg" else 0.02), 10)
            write_table(
                folder / "episodes.parquet",
                pd.DataFrame(
                    {
                        "episode": np.arange(1, 11),
                        "success": success,
                        "return": np.arange(10) + offset,
                        "min_horizontal_distance_m": distance,
                        "final_horizontal_distance_m": distance,
                        "final_angle_deg": 5.0,
                        "final_height_m": 0.01,
                        "env_steps": np.arange(1, 11) * 10,
                        "wall_time_s": 1.0,
                    }
                ),
            )
            write_table(
                folder / "evals.parquet",
                pd.DataFrame(
                    {
                        "episode": [0, 10],
                        "success_rate": [0.0, 0.9 if algo == "cd_maddpg" else 0.6 + 0.1 * seed],
                        "return": [0.0, 1.0],
                        "min_horizontal_distance_m": [0.3, 0.02],
                        "final_horizontal_distance_m": [0.3, 0.03],
                        "final_angle_deg": [20.0, 4.0],
                        "final_height_m": [0.1, 0.01],
                    }
                ),
            )
            meta = {
                "algo": algo,
                "seed": seed,
                "wall_time_s": 10.0 + seed,
                "env_time_s": 1.0,
                "update_time_s": 8.0,
                "env_steps": 100,
                "cpu": "unit CPU",
                "cpu_kind": "unit CPU (AVX2)",
                "torch_threads": 1,
                "config": {"env": dataclasses.asdict(paper.TASK)},
                "profile": "unit",
            }
            fake_trial(folder, meta)
    return root


def test_aggregate_tables_match_hand_computed_values(tmp_path):
    from harness.store import load_tables

    root = _synthetic_store(tmp_path)
    finals = per_seed_final(load_tables(root, "unit", "episodes"), load_tables(root, "unit", "evals"))
    table = final_table(finals).set_index(["algo", "source", "metric"])
    assert table.loc[("cd_maddpg", "train_last_10pct", "success"), "mean"] == 1.0
    assert table.loc[("ddpg_single", "train_last_10pct", "success"), "mean"] == 0.5
    assert table.loc[("ddpg_single", "final_eval", "success"), "mean"] == pytest.approx(0.65)
    assert table.loc[("cd_maddpg", "train_last_10pct", "min_horizontal_distance_m"), "mean"] == pytest.approx(0.03)
    assert table.loc[("ddpg_single", "train_last_10pct", "min_horizontal_distance_m"), "mean"] == pytest.approx(0.05)
    from harness.analysis.comparisons import HEADLINE, evaluate
    from harness.analysis.results import Results

    head = headline_table(evaluate(Results.open(root, "unit"), HEADLINE)).set_index(["source", "metric"])
    assert head.loc[("train_last_10pct", "success"), "improvement_abs"] == pytest.approx(0.5)
    assert head.loc[("train_last_10pct", "success"), "improvement_rel"] == pytest.approx(1.0)
    assert head.loc[("train_last_10pct", "min_horizontal_distance_m"), "improvement_abs"] == pytest.approx(0.02)
    assert head.loc[("train_last_10pct", "min_horizontal_distance_m"), "improvement_rel"] == pytest.approx(0.4)
    assert head.loc[("final_eval", "success"), "improvement_abs"] == pytest.approx(0.25)
    to80 = episodes_to_threshold(load_tables(root, "unit", "episodes")).set_index("algo")
    assert to80.loc["cd_maddpg", "n_reached"] == 0  # 2 successes in a 10-episode window is 20%
    paths = write_tables(root, "unit", tmp_path / "tables")
    assert {p.name for p in paths} >= {"unit_final.csv", "unit_final.md", "unit_headline.md", "unit_to80.csv", "unit_runtime.md"}
    runtime = pd.read_csv(tmp_path / "tables" / "unit_runtime.csv").set_index("algo")
    assert runtime.loc["cd_maddpg", "median_trial_wall_s"] == 10.5 and runtime.loc["cd_maddpg", "total_wall_s"] == 21.0
    assert runtime.loc["cd_maddpg", "median_update_share"] == pytest.approx((8.0 / 10 + 8.0 / 11) / 2, abs=1e-6)
    assert "CD-MADDPG" in (tmp_path / "tables" / "unit_final.md").read_text()
    first = (tmp_path / "tables" / "unit_headline.csv").read_bytes()
    write_tables(root, "unit", tmp_path / "tables")
    assert (tmp_path / "tables" / "unit_headline.csv").read_bytes() == first  # byte-stable for the same inputs


def test_late_evaluations_average_the_last_tenth_of_evaluations():
    """``eval_last_10pct`` is the mean of the last 10% of evaluations; ``final_eval`` is the last one alone."""
    success = np.r_[np.zeros(16), 0.8, 0.6, 1.0, 0.2]  # 20 evaluations: the last 2 average to 0.6
    evals = pd.DataFrame(
        {
            "algo": "maddpg",
            "seed": 0,
            "episode": np.arange(20) * 50,
            "success_rate": success,
            **{
                m: 0.0
                for m in (
                    "return",
                    "min_horizontal_distance_m",
                    "final_horizontal_distance_m",
                    "final_angle_deg",
                    "final_height_m",
                )
            },
        }
    )
    episodes = pd.DataFrame(
        {
            "algo": "maddpg",
            "seed": 0,
            "episode": [1],
            **{
                m: [0.0]
                for m in (
                    "success",
                    "return",
                    "min_horizontal_distance_m",
                    "final_horizontal_distance_m",
                    "final_angle_deg",
                    "final_height_m",
                )
            },
        }
    )
    finals = per_seed_final(episodes, evals.sample(frac=1.0, random_state=0)).set_index(["source", "metric"])["value"]
    assert finals[("final_eval", "success")] == pytest.approx(0.2)
    assert finals[("eval_last_10pct", "success")] == pytest.approx(0.6)


def test_check_fails_on_a_degraded_result_and_passes_otherwise(tmp_path, capsys):
    import json

    from harness.analysis.check import run_check

    root = _synthetic_store(tmp_path)
    baseline = tmp_path / "baseline.json"
    assert run_check(root, "unit", baseline) == 2  # no baseline yet
    assert run_check(root, "unit", baseline, write=True) == 0
    assert run_check(root, "unit", baseline) == 0
    degraded = tmp_path / "degraded.json"
    written = json.loads(baseline.read_text())
    strict = {a: {"success": v, "tolerance": 0.1, "seeds": 1} for a, v in (("cd_maddpg", 0.9), ("ddpg_single", 0.95))}
    write_json(degraded, {"config_hash": written["config_hash"], "cpus": {"unit CPU (AVX2)": {"algorithms": strict}}})
    assert run_check(root, "unit", degraded) == 1
    assert "REGRESSION DDPG-Single: final evaluation success 0.65 < baseline 0.95" in capsys.readouterr().err
    # a CPU kind without an entry of its own is held to the loosest floor among the known kinds
    loose = {
        "cd_maddpg": {"success": 0.9, "tolerance": 0.5, "seeds": 1},
        "ddpg_single": {"success": 0.7, "tolerance": 0.1, "seeds": 1},
    }
    write_json(
        degraded,
        {
            "config_hash": written["config_hash"],
            "cpus": {"other CPU": {"algorithms": strict}, "third CPU": {"algorithms": loose}},
        },
    )
    assert run_check(root, "unit", degraded) == 0
    assert "no baseline for CPU 'unit CPU (AVX2)'" in capsys.readouterr().out


def test_figures_are_written_headless(tmp_path):
    from harness.analysis.figures import write_figures

    root = _synthetic_store(tmp_path)
    paths = write_figures(root, "unit", tmp_path / "figs")
    names = {p.name for p in paths}
    assert {"unit_fig5_success_rate.png", "unit_fig7_min_distance.pdf"} <= names
    assert all(p.stat().st_size > 5_000 for p in paths)


def test_scene_figures_are_rendered_headless(tmp_path):
    from harness.run.scenes import write_scene_figures

    paths = write_scene_figures(tmp_path)
    assert {p.name for p in paths} == {"fig3_scene_front.png", "fig3_scene_front.pdf", "fig4_scene_top.png", "fig4_scene_top.pdf"}
    assert all(p.stat().st_size > 5_000 for p in paths)


def test_results_of_an_outside_learner_appear_under_its_own_name(tmp_path):
    """Trials in the store's format from an algorithm the cast does not know: every table and figure shows it."""
    from harness.analysis.figures import write_figures

    root = _synthetic_store(tmp_path, algos=("cd_maddpg", "my_sac"))
    paths = write_tables(root, "unit", tmp_path / "tables")
    final = (tmp_path / "tables" / "unit_final.md").read_text()
    assert "my_sac" in final and any(p.name == "unit_claims.md" for p in paths)
    assert write_figures(root, "unit", tmp_path / "figures")


def test_the_detectable_difference_follows_the_normal_approximation_and_shrinks_with_seeds():
    from scipy import stats as scipy_stats

    from harness.analysis.stats import detectable_difference

    z = scipy_stats.norm.ppf(0.975) + scipy_stats.norm.ppf(0.8)  # about 2.80
    values = np.array([0.0, 1.0, 0.0, 1.0])
    assert detectable_difference(values) == pytest.approx(z * values.std(ddof=1) / 2)
    more = np.tile(values, 4)  # four times the seeds, about the same spread: less than half the detectable difference
    assert detectable_difference(more) == pytest.approx(z * more.std(ddof=1) / 4)
    assert detectable_difference(more) < detectable_difference(values) / 2
    other = np.array([0.5, 0.7, 0.6])
    assert detectable_difference(values, other) == pytest.approx(z * np.sqrt(values.var(ddof=1) / 4 + other.var(ddof=1) / 3))
    assert np.isnan(detectable_difference(np.array([1.0]))) and detectable_difference(np.zeros(5)) == 0.0


def test_permutation_p_value_is_scipys_exact_test_and_a_hand_worked_case():
    from scipy import stats as scipy_stats

    from harness.analysis.stats import permutation_p_value

    # 1,2 against 3,4: the 6 splits give differences -2, -1, 0, 0, 1, 2; the observed -2 is the most extreme of one
    # side: two-sided p = 2 x 1/6
    assert permutation_p_value([1, 2], [3, 4]) == pytest.approx(1 / 3)
    assert permutation_p_value([0.5] * 4, [0.5] * 3) == 1.0
    rng = np.random.default_rng(3)
    a, b = rng.random(10), rng.random(10) + 0.4
    exact = scipy_stats.permutation_test(
        (a, b), lambda x, y, axis: x.mean(axis=axis) - y.mean(axis=axis), n_resamples=np.inf, vectorized=True
    ).pvalue
    assert permutation_p_value(a, b) == pytest.approx(exact, rel=1e-12) and exact < 0.05
    for seed, (n, m) in enumerate([(5, 5), (10, 10), (3, 7), (6, 4)]):  # scipy's exact path, on uneven and tied data
        rng = np.random.default_rng(seed)
        a, b = rng.integers(0, 4, n) / 4, rng.integers(0, 4, m) / 4 + 0.1 * seed
        exact = scipy_stats.permutation_test(
            (a, b), lambda x, y, axis: x.mean(axis=axis) - y.mean(axis=axis), n_resamples=np.inf, vectorized=True
        ).pvalue
        assert permutation_p_value(a, b) == pytest.approx(exact, rel=1e-12), (n, m)
    assert np.isnan(permutation_p_value([], [1.0]))


def test_welch_interval_is_scipys_and_a_hand_worked_case():
    from scipy import stats as scipy_stats

    from harness.analysis.stats import welch_interval

    # means 2 and 5, variances 1 and 1, n 3 and 3: se sqrt(2/3), Welch df 4, t(0.975, 4) = 2.7764
    low, high = welch_interval([1, 2, 3], [4, 5, 6])
    half = scipy_stats.t.ppf(0.975, 4) * np.sqrt(2 / 3)
    assert (low, high) == pytest.approx((-3 - half, -3 + half)) and half == pytest.approx(2.2669, abs=1e-4)
    rng = np.random.default_rng(4)
    a, b = rng.random(10), 2 * rng.random(7)
    expected = scipy_stats.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    assert welch_interval(a, b) == pytest.approx((expected.low, expected.high))
    assert all(np.isnan(welch_interval([1.0, 1.0], [0.0, 0.0]))) and all(np.isnan(welch_interval([1.0], [0.0, 1.0])))


def test_smallest_detectable_uses_t_quantiles_and_has_none_without_spread():
    from scipy import stats as scipy_stats

    from harness.analysis.stats import smallest_detectable

    # one group, sd 1, 10 seeds: (t(0.975, 9) + t(0.8, 9)) x sqrt(1/10) = (2.2622 + 0.8834) x 0.3162
    assert smallest_detectable([(1.0, 10)]) == pytest.approx(0.99472, abs=1e-4)
    # two equal groups, sd 1, 10 and 10: Welch df 18
    two = (scipy_stats.t.ppf(0.975, 18) + scipy_stats.t.ppf(0.8, 18)) * np.sqrt(0.2)
    assert smallest_detectable([(1.0, 10), (1.0, 10)]) == pytest.approx(two)
    # many seeds: the normal approximation
    normal = (scipy_stats.norm.ppf(0.975) + scipy_stats.norm.ppf(0.8)) * np.sqrt(1e-6)
    assert smallest_detectable([(1.0, 10**6)]) == pytest.approx(normal, rel=1e-4)
    assert np.isnan(smallest_detectable([(0.0, 10), (1.0, 10)])) and np.isnan(smallest_detectable([(1.0, 1)]))


def test_holm_adjusts_step_down_and_keeps_the_order():
    from harness.analysis.stats import holm

    # sorted 0.01, 0.03, 0.04 -> x3, x2, x1 = 0.03, 0.06, 0.04 -> monotone: 0.03, 0.06, 0.06
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])
    adjusted = holm([0.02, float("nan")])
    assert adjusted[0] == pytest.approx(0.02) and np.isnan(adjusted[1])


def test_probability_of_improvement_counts_pairs_and_half_ties():
    from scipy import stats as scipy_stats

    from harness.analysis.stats import improvement_ci, probability_of_improvement

    # (1,1) tie, (1,3) no, (2,1) yes, (2,3) no: (0.5 + 1) / 4
    assert probability_of_improvement([1, 2], [1, 3]) == pytest.approx(0.375)
    rng = np.random.default_rng(5)
    x, y = rng.integers(0, 5, 10).astype(float), rng.integers(0, 5, 8).astype(float)
    u = scipy_stats.mannwhitneyu(x, y).statistic
    assert probability_of_improvement(x, y) == pytest.approx(u / (x.size * y.size))
    low, high = improvement_ci(x, y)
    assert 0 <= low <= probability_of_improvement(x, y) <= high <= 1
    assert improvement_ci([1.0, 1.0], [0.0, 0.0]) == (1.0, 1.0)
