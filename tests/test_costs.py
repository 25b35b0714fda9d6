"""harness.costs: the plan every command that trains prints first, from the committed trials' meta.json."""

import json

import pytest
from harness_helpers import fake_trial

from harness.config import load_run_config
from harness.costs import CONFIRM_ABOVE_CORE_HOURS, committed_references, estimate, needs_confirmation, tuning_estimate

KIND = "Test CPU (AVX2)"


def _store(root, config: dict, trials) -> None:
    """Committed trials ``(algo, seed, wall seconds, env steps, kind, stack)`` of ``config``."""
    for algo, seed, wall, steps, kind, stack in trials:
        meta = {"algo": algo, "seed": seed, "profile": config["profile"], "wall_time_s": wall, "env_steps": steps}
        meta |= {"cpu": kind, "cpu_kind": kind, "stack": stack, "config": json.loads(json.dumps(config))}
        fake_trial(root / config["profile"] / algo / f"seed_{seed}", meta)


def test_the_same_configuration_costs_its_median_trial_and_stacked_groups_share_a_core(tmp_path):
    config = load_run_config("quick").to_dict()
    _store(tmp_path, config, [("maddpg", s, w, 90_000, KIND, 1) for s, w in ((0, 3600.0), (1, 7200.0), (2, 5400.0))])
    plan = estimate(config, ["maddpg"] * 6, jobs=2, stack=3, runs_root=tmp_path, kind=KIND)
    assert plan.trials == 6 and plan.episodes == 6 * config["train"]["episodes"]
    assert plan.core_hours == pytest.approx(6 * 1.5)  # the median trial, 1.5 h
    assert plan.wall_hours == pytest.approx(4.5)  # two groups of 3 seeds, one per process: 3 x 1.5 h each
    assert "median of 3 committed trials of this configuration on this CPU kind" in plan.basis[0]
    alone = estimate(config, ["maddpg"] * 6, jobs=1, stack=1, runs_root=tmp_path, kind=KIND)
    assert alone.wall_hours == pytest.approx(9.0) and alone.core_hours == plan.core_hours


def test_another_budget_scales_by_env_steps_and_another_kind_is_said(tmp_path):
    config = load_run_config("quick").to_dict()
    limit = config["train"]["episodes"] * config["env"]["max_episode_steps"]
    _store(tmp_path, config, [("ddpg", 0, 1000.0, limit // 2, "Other CPU (AVX-512)", 1)])
    longer = json.loads(json.dumps(config))
    longer["train"]["episodes"] *= 4
    plan = estimate(longer, ["ddpg", "outside:factory"], jobs=2, stack=1, runs_root=tmp_path, kind=KIND)
    assert plan.core_hours == pytest.approx(4 * 1000.0 / 3600)  # per step x the same half of a 4x longer limit
    assert "sharing its network and update settings on 1 other CPU kinds, none on this one" in plan.basis[0]
    assert "upper bound 2.22" in plan.basis[0] and plan.unknown == ("outside:factory",)


def test_a_damaged_or_planted_meta_is_skipped_not_trusted(tmp_path):
    config = load_run_config("quick").to_dict()
    _store(tmp_path, config, [("ddpg", 0, float("nan"), 1000, KIND, 1), ("ddpg", 1, -5.0, 1000, KIND, 1)])
    _store(tmp_path, config, [("ddpg", 2, True, 1000, KIND, 1)])  # a boolean is not a number of seconds
    assert committed_references(tmp_path) == []


def test_a_plan_over_the_budget_stops_with_the_command_to_go_on_unless_confirmed(tmp_path, monkeypatch):
    monkeypatch.setattr("sys.argv", ["harness", "run", "--profile", "paper"])
    config = load_run_config("quick").to_dict()
    _store(tmp_path, config, [("maddpg", 0, 3600.0 * CONFIRM_ABOVE_CORE_HOURS, 90_000, KIND, 1)])
    small = estimate(config, ["maddpg"], jobs=1, stack=1, runs_root=tmp_path, kind=KIND)
    large = estimate(config, ["maddpg"] * 2, jobs=1, stack=1, runs_root=tmp_path, kind=KIND)
    assert needs_confirmation(small, yes=False) is None  # at the budget: goes on
    said = needs_confirmation(large, yes=False)
    assert (
        said.startswith("stopped before training: about 4.0 core-hours") and "python -m harness run --profile paper --yes" in said
    )
    assert needs_confirmation(large, yes=True) is None


def test_the_tuning_estimate_reads_the_committed_study_table(tmp_path):
    (tmp_path / "trials.csv").write_text("algo,core_hours\nddpg,0.5\nddpg,0.7\nddpg,0.6\n")
    plan = tuning_estimate(tmp_path / "trials.csv", {"ddpg": 4, "maddpg": 1})
    assert plan.core_hours == pytest.approx(2.4) and plan.unknown == ("maddpg",) and plan.trials == 5
