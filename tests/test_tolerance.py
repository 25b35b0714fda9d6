"""The tolerance study: one rollout per target answers every success threshold, consistently with evaluation."""

import numpy as np

from envs import EnvConfig, ScriptedIKPolicy, UR5SuctionEnv
from harness.config import load_run_config
from harness.run.agents import ReferenceAgent
from harness.run.rollout import evaluate_per_target, evaluation_targets, summarize_evaluation
from harness.run.tolerance import GRID, NEVER_SUCCEEDS, rollout_metrics, success_under, tolerance_rows


def test_success_needs_one_step_meeting_every_threshold():
    nan = np.nan
    metrics = np.array(
        [
            [[0.03, 0.01, 5.0], [0.02, 0.03, 5.0], [0.02, 0.01, 12.0]],  # never all three at once
            [[0.05, 0.05, 50.0], [0.01, 0.00, 10.0], [nan, nan, nan]],  # the second step meets them (inclusive)
        ]
    )
    assert success_under(metrics, 0.025, 0.0, 0.02, 10.0).tolist() == [False, True]
    assert success_under(metrics, 0.03, 0.0, 0.02, 10.0).tolist() == [True, True]
    assert success_under(metrics, 0.025, 0.0, 0.02, 9.9).tolist() == [False, False]


def test_scripted_rollouts_agree_with_evaluation_and_rates_grow_with_the_thresholds():
    config = load_run_config("quick")
    env = UR5SuctionEnv(config.env)
    agent = ReferenceAgent(ScriptedIKPolicy(env.config).act)
    targets = evaluation_targets(env, 6, seed=3)
    evaluated = summarize_evaluation(evaluate_per_target(env, agent, False, targets, seed=11))["success_rate"]
    rollout_env = UR5SuctionEnv(config.env.replace(**NEVER_SUCCEEDS))
    assert rollout_env.region == env.region  # the same targets are drawn
    metrics = rollout_metrics(rollout_env, agent, False, targets, seed=11)
    assert metrics.shape == (6, EnvConfig().max_episode_steps, 3)
    base = success_under(
        metrics,
        config.env.success_horizontal_m,
        config.env.success_height_min_m,
        config.env.success_height_max_m,
        config.env.success_angle_deg,
    )
    assert base.mean() == evaluated == 1.0
    rows = tolerance_rows(metrics, config)
    for criterion in GRID:
        rates = [r["success_rate"] for r in rows if r["criterion"] == criterion]
        assert rates == sorted(rates)
    assert not success_under(metrics, 0.025, 0.0, 0.005, 10.0).any()  # it approaches from above and holds 1 cm
